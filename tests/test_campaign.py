"""The one campaign description (tillvib.Campaign) and the one runner (tillvib.runner):
validated once, hashable, varied by replace; every kind through the same shards,
executors, checkpoint and resume, the engine set up once per campaign; the tails'
threshold crossings counted by the engine, equal to a recorded trace's, with the same
bits interrupted and resumed and on Dask."""

from __future__ import annotations

import concurrent.futures
import dataclasses

import numpy as np
import pytest

import tillvib
import tillvib.campaign
from campaign_checks import assert_identical
from tillvib import Campaign, ParameterError, _core
from tillvib import tails as tails_module
from tillvib.config import parse_campaign
from tillvib.montecarlo import monte_carlo
from tillvib.tails import TailCrossings, tail_campaign

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")


def base(**kw):
    args = dict(speed=3.0, duration=3.0, runs=12, seed=4)
    args.update(kw)
    return Campaign(ROW, FIELD, **args)


# ---------------------------------------------------------------- the description


def test_a_campaign_is_frozen_hashable_and_varied_by_replace():
    c = base()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.speed = 4.0  # type: ignore[misc]
    same = Campaign(ROW, "C", 3, 3.0, runs=12, seed=4)  # an int speed, a class letter
    assert same == c and hash(same) == hash(c) and same.speed == 3.0
    assert isinstance(same.field, tillvib.Field)
    other = c.replace(speed=4.0)
    assert other != c and other.speed == 4.0 and other.runs == c.runs
    assert {c, same, other} == {c, other}
    # every default is the dataclass's own, read by the public functions
    assert c.tolerance == Campaign.tolerance and c.model == Campaign.model
    assert tillvib.simulate.__defaults__ is not None
    assert Campaign.tolerance in tillvib.simulate.__defaults__
    # the engine's set-up does not depend on the runs or the seed
    assert c.engine_key == c.replace(runs=3, seed=9).engine_key != other.engine_key


@pytest.mark.parametrize(
    ("change", "parameter"),
    [
        ({"speed": -1.0}, "speed"),
        ({"duration": float("nan")}, "duration"),
        ({"runs": 0}, "runs"),
        ({"runs": 2.0}, "runs"),
        ({"seed": -1}, "seed"),
        ({"model": "quadratic"}, "model"),
        ({"method": "euler"}, "method"),
        ({"dt": 0.0}, "dt"),
        ({"tolerance": "2 cm"}, "tolerance"),
        ({"control": "no"}, "control"),
        ({"thresholds": [0.01, -0.02]}, "thresholds[1]"),
        ({"thresholds": "0.01"}, "thresholds"),
        ({"tolerence": 0.03}, "tolerence"),
    ],
)
def test_a_bad_setting_is_refused_when_the_campaign_is_made(change, parameter):
    with pytest.raises(ParameterError) as err:
        base().replace(**change)
    assert err.value.parameter == parameter


def test_the_toml_campaign_reads_into_a_campaign():
    c = parse_campaign("[campaign]\nruns = 5\nspeed = 3.0\nduration = 2.0\ntolerance = 0.03\n")
    assert isinstance(c, Campaign)
    plain = Campaign(c.implement, c.field, 3.0, 2.0, runs=5, tolerance=0.03)
    assert c == plain  # shard_size, checkpoint and source decide no number
    assert c.parameters() == plain.parameters()


# ---------------------------------------------------------------- the runner


def test_monte_carlo_of_a_campaign_equals_the_keyword_form():
    c = base()
    a = monte_carlo(c, progress=False)
    b = monte_carlo(ROW, FIELD, 3.0, 3.0, 12, seed=4, progress=False, shard_size=5)
    assert_identical(a, b)
    assert_identical(a, monte_carlo(ROW, FIELD, 3.0, 3.0, 12, 4, progress=False))
    assert monte_carlo(c, seed=0, runs=2, progress=False).seed == 0  # given, not the campaign's
    assert monte_carlo(c, runs=2, progress=False).seed == c.seed
    assert a.spec == c
    # a campaign's settings replaced by keywords
    assert_identical(
        monte_carlo(c, runs=6, progress=False), monte_carlo(c.replace(runs=6), progress=False)
    )


def test_the_engine_is_set_up_once_per_campaign_not_once_per_shard(monkeypatch):
    made = []
    real = _core.Simulation

    def counting(*args, **kwargs):
        made.append(kwargs)
        return real(*args, **kwargs)

    def builds() -> tuple[int, int]:
        """The campaign's set-ups and its step check's (tillvib.step_check: the first
        runs at half the step, a campaign of its own, set up once too)."""
        main = [k for k in made if k["dt"] is None]
        return len(main), len(made) - len(main)

    tillvib.campaign._ENGINES.clear()
    monkeypatch.setattr(_core, "Simulation", counting)
    c = base(runs=20, seed=41)
    r = monte_carlo(c, shard_size=3, progress=False)  # 7 shards
    assert builds() == (1, 1)
    again = monte_carlo(c.replace(runs=9), shard_size=2, progress=False)  # 5 shards
    assert builds() == (1, 1)  # other runs, the same set-up
    assert np.array_equal(again.table["rms_depth_deviation"], r.table["rms_depth_deviation"][:9])
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        threaded = monte_carlo(c, shard_size=4, executor=pool, progress=False)
    assert builds() == (1, 1)
    assert_identical(r, threaded)
    monte_carlo(c.replace(tolerance=0.03), shard_size=5, progress=False)
    assert builds() == (2, 2)
    monte_carlo(c.replace(tolerance=0.04, step_error=False), shard_size=5, progress=False)
    assert builds() == (3, 2)


# ---------------------------------------------------------------- threshold crossings


@pytest.mark.parametrize(
    ("model", "method"), [("nonlinear", "rk4"), ("linear", "rk4"), ("nonlinear", "dopri5")]
)
def test_the_engine_counts_the_crossings_a_recorded_trace_shows(model, method):
    thresholds = (0.0005, 0.002, 0.004, 0.02)
    c = base(model=model, method=method, duration=2.0 if method == "dopri5" else 4.0)
    with_t = c.replace(thresholds=thresholds).engine()
    runs = list(range(6))
    b = with_t.batch(c.seed, runs, record=runs, decimate=1)
    counts = np.asarray(b.threshold_crossings)
    assert counts.shape == (6, 4) and counts.dtype == np.int64
    first = with_t.steps + 1 - with_t.counted_samples
    for i, trace in enumerate(b.traces):
        dh = np.abs(np.asarray(trace.depth_deviation)[first:])
        assert dh.size == with_t.counted_samples
        expected = (dh[:, None] > np.asarray(thresholds)[None, :]).sum(axis=0)
        assert counts[i].tolist() == expected.tolist()
    # the counts measure something: the smallest level is crossed, the largest rarely
    assert (counts[:, 0] > counts[:, 2]).all() and (counts[:, 0] > 0).all()
    # the band's own level counts the exceedance fraction's samples, exactly
    fraction = counts[:, 3] / with_t.counted_samples
    assert fraction.tobytes() == np.asarray(b.statistics["exceedance_fraction"]).tobytes()
    # the thresholds change no other number of a run
    plain = c.engine().batch(c.seed, runs)
    for s in _core.STATISTICS:
        assert (
            np.asarray(plain.statistics[s.name]).tobytes()
            == np.asarray(b.statistics[s.name]).tobytes()
        ), s.name
    assert np.asarray(plain.threshold_crossings).shape == (6, 0)


# ---------------------------------------------------------------- tails over the runner

TAIL = dict(duration=6.0, runs=24, seed=3, thresholds=[0.002, 0.003, 0.004])


def tail_bits(res):
    points = [
        (p.threshold, p.exceedance.estimate, p.exceedance.stderr, p.max_exceedance.estimate)
        for p in res.points
    ]
    return (
        res.log_weights.tobytes(),
        res.extra["fractions"].tobytes(),
        res.extra["maxima"].tobytes(),
        points,
        res.effective_sample_size,
    )


@pytest.fixture(scope="module")
def reference_tails():
    return tail_campaign(ROW, "C", 3.0, **TAIL)


def test_tails_count_in_the_engine_what_the_traces_counted(reference_tails):
    res = reference_tails
    c = Campaign(
        ROW,
        "C",
        3.0,
        TAIL["duration"],
        runs=TAIL["runs"],
        seed=TAIL["seed"],
        control=False,
        importance_levels=res.levels,
    )
    sim = c.engine()
    runs = list(range(TAIL["runs"]))
    b = sim.batch(c.seed, runs, record=runs, decimate=1)
    first = sim.steps + 1 - sim.counted_samples
    thr = np.asarray(TAIL["thresholds"])
    fractions = np.array(
        [
            (np.abs(np.asarray(t.depth_deviation)[first:])[:, None] > thr).mean(axis=0)
            for t in b.traces
        ]
    )
    maxima = np.array([np.abs(np.asarray(t.depth_deviation)[first:]).max() for t in b.traces])
    assert fractions.tobytes() == res.extra["fractions"].tobytes()
    assert maxima.tobytes() == res.extra["maxima"].tobytes()
    assert np.asarray(b.log_weights).tobytes() == res.log_weights.tobytes()
    assert res.plain_runs < res.runs  # importance-sampled runs among them


def test_an_interrupted_tail_campaign_resumes_to_the_same_bits(
    reference_tails, tmp_path, monkeypatch
):
    real = TailCrossings.shard
    calls = {"n": 0}

    def interrupting(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 2:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    ckpt = tmp_path / "tails"
    monkeypatch.setattr(TailCrossings, "shard", interrupting)
    with pytest.raises(KeyboardInterrupt):
        tail_campaign(ROW, "C", 3.0, shard_size=5, checkpoint=ckpt, **TAIL)
    assert len(list(ckpt.glob("shard-*.npz"))) == 2
    monkeypatch.setattr(TailCrossings, "shard", real)
    resumed = tail_campaign(ROW, "C", 3.0, shard_size=7, checkpoint=ckpt, **TAIL)
    assert resumed.extra["computed_runs"] == TAIL["runs"] - 10
    assert tail_bits(resumed) == tail_bits(reference_tails)
    # a checkpoint of another tail campaign is refused, naming what differs
    with pytest.raises(ParameterError, match=r"campaign\.seed"):
        tail_campaign(ROW, "C", 3.0, checkpoint=ckpt, **{**TAIL, "seed": 4})
    # nor is a Monte-Carlo campaign's directory taken for a tail campaign's
    with pytest.raises(ParameterError):
        monte_carlo(
            ROW, "C", 3.0, TAIL["duration"], TAIL["runs"], seed=3, checkpoint=ckpt, progress=False
        )


def test_a_tail_campaign_on_executors_and_dask_gives_the_same_bits(reference_tails):
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        threaded = tail_campaign(ROW, "C", 3.0, executor=pool, shard_size=5, **TAIL)
    assert tail_bits(threaded) == tail_bits(reference_tails)
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_dask = tail_campaign(ROW, "C", 3.0, executor=client.get_executor(), shard_size=3, **TAIL)
        # 8 shards on 2 workers: each worker set the engine up once for the campaign
        built = client.run(lambda: dict(tillvib.campaign.BUILT))
        assert sum(sum(b.values()) for b in built.values()) >= 1
        assert all(n == 1 for b in built.values() for n in b.values()), built
    assert tail_bits(on_dask) == tail_bits(reference_tails)


def test_the_tails_memory_budget_and_options_are_the_runners():
    with pytest.raises(ParameterError) as err:
        tail_campaign(ROW, "C", 3.0, duration=2.0, runs=10**15, thresholds=[0.01])
    assert err.value.parameter == "runs"
    with pytest.raises(ParameterError) as err:
        tail_campaign(ROW, "C", 3.0, duration=2.0, runs=4, thresholds=[0.01], shard_size=0)
    assert err.value.parameter == "shard_size"
    assert tails_module.KIND.startswith("tillvib.")


def test_the_engine_cache_tells_apart_every_part_of_the_machine():
    """A cached set-up is reused only by a campaign with the same parameters: one with a
    carrier, a speed-dependent soil force or another field gets its own (a shared one
    would be silently wrong)."""
    from test_soil_force import opener

    plain = base(duration=10.0)
    on_carrier = plain.replace(
        implement=tillvib.Implement.preset("row-unit", carrier="row-crop-tractor")
    )
    with_force = plain.replace(implement=opener())
    rougher = plain.replace(field=tillvib.Field.iso8608("D"))
    variants = [plain, on_carrier, with_force, rougher]
    assert len({c.engine_key for c in variants}) == 4
    rms = [
        np.asarray(c.engine().batch(c.seed, [0, 1]).statistics["rms_depth_deviation"])
        for c in variants
    ]
    for i, a in enumerate(rms):
        for b in rms[i + 1 :]:
            assert a.tobytes() != b.tobytes()
    # and each equals the set-up built afresh
    for c, r in zip(variants, rms, strict=True):
        fresh = _core.Simulation(c.implement, c.field, c.speed, c.duration, **c.engine_settings())
        assert (
            np.asarray(fresh.batch(c.seed, [0, 1]).statistics["rms_depth_deviation"]).tobytes()
            == r.tobytes()
        )


def test_a_tail_campaign_of_a_campaign_equals_the_keyword_form(reference_tails):
    c = Campaign(ROW, "C", 3.0, TAIL["duration"], runs=TAIL["runs"], seed=TAIL["seed"])
    res = tail_campaign(c, thresholds=TAIL["thresholds"])
    assert tail_bits(res) == tail_bits(reference_tails)
    with pytest.raises(ParameterError) as err:
        tail_campaign(c.replace(runs=1), thresholds=TAIL["thresholds"])
    assert err.value.parameter == "runs"


def test_compare_takes_two_campaigns():
    a = base(runs=8, duration=4.0)
    b = a.replace(speed=4.0)
    by_campaign = tillvib.compare(a, b)
    by_mapping = tillvib.compare(
        {"speed": 3.0},
        {"speed": 4.0},
        **{k: getattr(a, k) for k in ("implement", "field", "duration", "runs", "seed")},
    )
    assert list(by_campaign.changed) == list(by_mapping.changed) == ["campaign.speed"]
    for name in by_campaign.figures:
        x, y = by_campaign[name].difference, by_mapping[name].difference
        assert (x.estimate, x.low, x.high) == (y.estimate, y.low, y.high) or np.isnan(x.estimate)
    with pytest.raises(ParameterError) as err:
        tillvib.compare(a, b.replace(runs=9))
    assert err.value.parameter == "b.runs"
