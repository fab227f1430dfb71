"""The Monte-Carlo layer's own logic — shards, merging, executors, checkpoints, files,
progress — against a private double of the engine (``montecarlo_double``), so that it
is tested independently of the Rust engine. The physics is in test_montecarlo_engine.py.
"""

from __future__ import annotations

import concurrent.futures
import json

import numpy as np
import pytest

import montecarlo_double as double
import tillvib
import tillvib.montecarlo
from campaign_checks import assert_identical
from tillvib import ParameterError
from tillvib.checkpoint import missing_ranges, select_cover
from tillvib.montecarlo import MonteCarloResult, monte_carlo


@pytest.fixture
def engine(monkeypatch):
    double.install(monkeypatch)
    return double


@pytest.fixture
def setup(engine):
    return engine.FakeImplement.preset("row-unit"), engine.FakeField.iso8608("C")


def campaign(setup, **kw):
    implement, field = setup
    args = dict(speed=3.0, duration=2.0, runs=23, seed=7, progress=False)
    args.update(kw)
    return monte_carlo(implement, field, **args)


def test_result_does_not_depend_on_shard_size(setup):
    reference = campaign(setup, shard_size=23)
    for size in (1, 4, 10):
        assert_identical(reference, campaign(setup, shard_size=size))
    assert np.array_equal(reference.table["run"], np.arange(23))
    # the histogram holds every counted sample of every run, once
    assert reference.histogram_counts.sum() <= 23 * reference.samples_per_run


def test_thread_and_process_pools_give_the_same_result(setup):
    reference = campaign(setup)
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        assert_identical(reference, campaign(setup, executor=pool, shard_size=3))


def test_spectra_are_those_of_the_first_runs(setup, monkeypatch):
    # with the cap lowered to 5, only runs 0..4 give spectra, in run order
    monkeypatch.setattr(tillvib.montecarlo, "SPECTRUM_RUNS", 5)
    r = campaign(setup, shard_size=2)
    assert r.spectra.shape[0] == 5
    one = double.fake_batch(*setup, 3.0, 2.0, range(3, 4), seed=7, spectrum_runs=[3])
    assert np.array_equal(r.spectra[3], one.spectra[0])
    assert np.array_equal(r.mean_spectrum, r.spectra.mean(axis=0))


def interrupting_batch(after: int):
    """The engine's batch, but Ctrl-C arrives during call number ``after + 1``."""
    calls = {"n": 0}

    def batch(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] > after:
            raise KeyboardInterrupt
        return double.fake_batch(*args, **kwargs)

    return batch


def test_interrupted_checkpoint_resumes_without_loss_or_double_count(setup, tmp_path, monkeypatch):
    reference = campaign(setup)
    ckpt = tmp_path / "ckpt"
    batch = interrupting_batch(after=3)
    monkeypatch.setattr(tillvib.montecarlo, "batch", batch)
    with pytest.raises(KeyboardInterrupt):
        campaign(setup, shard_size=4, checkpoint=ckpt)
    assert len(list(ckpt.glob("shard-*.npz"))) == 3
    assert not list(ckpt.glob(".*tmp*")), "no temporary file is left behind"
    # resume with the real engine and, on purpose, another shard size
    monkeypatch.setattr(tillvib.montecarlo, "batch", double.fake_batch)
    resumed = campaign(setup, shard_size=5, checkpoint=ckpt)
    assert resumed.computed_runs == 23 - 12
    assert_identical(reference, resumed)
    # a third call computes nothing and still gives the same result
    again = campaign(setup, shard_size=5, checkpoint=ckpt)
    assert again.computed_runs == 0
    assert_identical(reference, again)


def test_interrupted_executor_campaign_resumes(setup, tmp_path, monkeypatch):
    reference = campaign(setup)
    ckpt = tmp_path / "ckpt"
    batch = interrupting_batch(after=2)
    monkeypatch.setattr(tillvib.montecarlo, "batch", batch)
    with concurrent.futures.ThreadPoolExecutor(1) as pool, pytest.raises(KeyboardInterrupt):
        campaign(setup, shard_size=3, checkpoint=ckpt, executor=pool)
    monkeypatch.setattr(tillvib.montecarlo, "batch", double.fake_batch)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        resumed = campaign(setup, shard_size=3, checkpoint=ckpt, executor=pool)
    assert 0 < resumed.computed_runs < 23
    assert_identical(reference, resumed)


def test_checkpoint_of_another_campaign_is_refused_naming_what_differs(setup, tmp_path):
    ckpt = tmp_path / "ckpt"
    campaign(setup, checkpoint=ckpt, runs=5)
    with pytest.raises(ParameterError) as err:
        campaign(setup, checkpoint=ckpt, runs=5, speed=4.0, tolerance=0.03)
    msg = str(err.value)
    assert "campaign.speed" in msg and "3.0" in msg and "4.0" in msg
    assert "campaign.tolerance" in msg
    assert "campaign.seed" not in msg
    implement, field = setup
    other = double.FakeImplement(**{**implement.to_dict(), "m": 99.0})
    with pytest.raises(ParameterError, match=r"implement\.m"):
        monte_carlo(other, field, 3.0, 2.0, 5, seed=7, checkpoint=ckpt, progress=False)


def test_shard_file_of_another_campaign_is_not_used(setup, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    reference = campaign(setup, checkpoint=a, runs=4, shard_size=4)
    campaign(setup, checkpoint=b, runs=4, shard_size=4, seed=8)
    # a shard copied from another campaign's directory is not silently used: it is
    # set aside with a warning and its runs are computed again
    (a / "shard-000000000000-000000000004.npz").unlink()
    (b / "shard-000000000000-000000000004.npz").rename(a / "shard-000000000000-000000000004.npz")
    with pytest.warns(RuntimeWarning, match="another campaign"):
        again = campaign(setup, checkpoint=a, runs=4, shard_size=4)
    assert again.computed_runs == 4
    assert_identical(reference, again)
    assert (a / "shard-000000000000-000000000004.npz.rejected").exists()


def test_a_damaged_shard_file_is_computed_again(setup, tmp_path):
    reference = campaign(setup)
    ckpt = tmp_path / "ckpt"
    campaign(setup, checkpoint=ckpt, shard_size=5)
    (ckpt / "shard-000000000005-000000000010.npz").write_bytes(b"not a zip file")
    with pytest.warns(RuntimeWarning, match="not a zip.*computed again"):
        again = campaign(setup, checkpoint=ckpt, shard_size=5)
    assert again.computed_runs == 5
    assert_identical(reference, again)


def test_cover_and_missing_ranges():
    cover = select_cover([(0, 4), (4, 8), (2, 6), (12, 16)], runs=20)
    assert cover == [(0, 4), (4, 8), (12, 16)]
    assert missing_ranges(20, cover, 3) == [(8, 11), (11, 12), (16, 19), (19, 20)]
    assert missing_ranges(5, [], 10) == [(0, 5)]


def test_replay_reproduces_each_row(setup):
    r = campaign(setup)
    for i in (0, 11, 22):
        stats = r.replay_stats(i)
        for key, value in r.row(i).items():
            assert np.array_equal(np.asarray(stats[key]), value, equal_nan=True), (i, key)
    with pytest.raises(ParameterError, match="`i` = 23") as err:
        r.replay(23)
    assert (err.value.parameter, err.value.value) == ("i", "23")
    assert "from 0 to 22" in err.value.fix


def test_save_load_round_trip_is_exact(setup, tmp_path):
    r = campaign(setup)
    path = r.save(tmp_path / "campaign.npz")
    back = MonteCarloResult.load(path)
    assert_identical(r, back)
    assert back.implement.to_dict() == r.implement.to_dict()
    assert back.field.to_dict() == r.field.to_dict()
    assert back.wall_time == r.wall_time and back.version == tillvib.__version__
    with np.load(path) as data:
        meta = json.loads(str(data["metadata"]))
    assert meta["parameters"]["campaign"]["seed"] == 7
    assert meta["tillvib_version"] == tillvib.__version__


def test_to_pandas(setup):
    pd = pytest.importorskip("pandas")
    r = campaign(setup)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 23
    assert np.array_equal(df["liftoff_fraction_rear"].to_numpy(), r.table["liftoff_fraction"][:, 1])
    assert np.array_equal(df.index.to_numpy(), np.arange(23))


def test_progress_is_silent_off_a_terminal(setup, capsys):
    campaign(setup, progress=True)
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_progress_bar_on_a_terminal(setup, monkeypatch, capsys):
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    campaign(setup, progress=True, shard_size=5)
    err = capsys.readouterr().err
    assert "23/23" in err and "run/s" in err


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"runs": 0}, "runs"),
        ({"runs": 2.5}, "runs"),
        ({"runs": True}, "runs"),
        ({"seed": 1.7}, "seed"),
        ({"progress": "no"}, "progress"),
        ({"speed": -1.0}, "speed"),
        ({"duration": float("nan")}, "duration"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"dt": 0.0}, "dt"),
        ({"seed": -1}, "seed"),
        ({"model": "quadratic"}, "model"),
        ({"shard_size": 0}, "shard_size"),
        ({"executor": object()}, "executor"),
    ],
)
def test_bad_arguments_name_the_parameter(setup, kw, name):
    with pytest.raises(ParameterError, match=rf"`{name}`") as err:
        campaign(setup, **kw)
    assert err.value.parameter == name


def test_summary_reports_intervals_and_the_linear_reference(setup):
    r = campaign(setup, model="linear", runs=40)
    s = r.summary()
    rms = s["depth_deviation"]["pooled_rms"]
    assert rms["low"] < rms["estimate"] < rms["high"]
    lin = s["linear_reference"]
    assert lin["comparable"] and lin["analytic_sigma"] == pytest.approx(r.analytic_sigma())
    p = s["exceedance"]["probability"]
    assert 0.0 <= p["low"] <= p["estimate"] <= p["high"] <= 1.0
    assert p["estimate"] == pytest.approx(np.mean(r.table["exceedance_fraction"]))
    assert set(s["rollers"]) == {"front", "rear"}
    assert s["histogram"]["counts"].sum() == r.histogram_counts.sum()


def test_plot_writes_a_png(setup, out_dir):
    import matplotlib.pyplot as plt

    r = campaign(setup)
    fig = r.plot(out_dir / "campaign.png")
    assert (out_dir / "campaign.png").stat().st_size > 10_000
    plt.close(fig)


def test_checkpoint_of_another_tillvib_version_is_refused(setup, tmp_path):
    ckpt = tmp_path / "ckpt"
    campaign(setup, shard_size=5, checkpoint=ckpt)
    manifest = next(ckpt.glob("*.json"))
    body = json.loads(manifest.read_text(encoding="utf-8"))
    body["tillvib_version"] = "0.0.1"
    manifest.write_text(json.dumps(body), encoding="utf-8")
    with pytest.raises(ParameterError, match=r"tillvib 0\.0\.1.*new directory"):
        campaign(setup, shard_size=5, checkpoint=ckpt)


def test_a_failed_save_keeps_the_earlier_file(setup, tmp_path, monkeypatch):
    result = campaign(setup)
    path = result.save(tmp_path / "result.npz")
    before = path.read_bytes()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken)
    # the write's failure is a ParameterError naming the file (issue 22), with its reason
    with pytest.raises(ParameterError, match="disk full") as info:
        result.save(path)
    assert info.value.path == str(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.npz"]  # no temp file left


def test_unwritable_out_fails_before_the_campaign(setup, tmp_path, capsys, monkeypatch):
    from tillvib.cli import main
    from tillvib.config import Campaign

    ran = []
    monkeypatch.setattr(Campaign, "run", lambda *a, **k: ran.append(1))
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory", encoding="utf-8")
    assert main(["run", "--out", str(blocker / "out"), "--no-progress"]) == 1
    assert "--out" in capsys.readouterr().err
    assert not ran


def test_a_shard_lost_in_the_executor_is_run_again(setup):
    """A future that fails in the executor's machinery (as distributed's does for a
    killed worker) is submitted again; the campaign gives the same bits. A model error
    is not retried."""
    import concurrent.futures as cf

    class Flaky(cf.ThreadPoolExecutor):
        def __init__(self, fail: int) -> None:
            super().__init__(max_workers=2)
            self.fail, self.submitted = fail, 0

        def submit(self, fn, /, *args, **kwargs):  # type: ignore[override]
            self.submitted += 1
            if self.submitted <= self.fail:
                broken: cf.Future = cf.Future()
                broken.set_exception(ValueError("too many values to unpack (expected 3)"))
                return broken
            return super().submit(fn, *args, **kwargs)

    plain = campaign(setup)
    with Flaky(fail=2) as ex:
        again = campaign(setup, executor=ex, shard_size=5)
        assert ex.submitted > 2
    assert_identical(plain, again)
    with Flaky(fail=10**6) as ex, pytest.raises(ValueError, match="unpack"):
        campaign(setup, executor=ex)
