"""Importance sampling of rare depth excursions (docs/model.md §4.10).

- The design-point shift is what it claims: over the same noise, the linear model's
  response to the shifted surface differs from the plain one by β σ ρ(n − k), the
  response's autocorrelation — so by exactly ±β σ at the design step k, its largest.
- The weights are likelihood ratios: their mean is 1.
- Coverage: on the linear model, the importance-sampling interval of P(|Δh| > a) covers
  the exact answer (`Simulation.control_expectations` at tolerance a) in 90–99 % of 200
  independent small campaigns, at 1e-4, 1e-5 and 1e-6.
- Errors at the boundary.
"""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import _core
from tillvib.campaign_stats import mean_interval
from tillvib.tails import _z, tail_campaign

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")
SPEED = 3.33


def test_the_shift_moves_the_linear_response_to_the_design_point():
    imp = _core.Simulation(ROW, FIELD, SPEED, 12.0, model="linear", importance_levels=[4.0])
    plain = _core.Simulation(ROW, FIELD, SPEED, 12.0, model="linear", warmup=imp.warmup)
    sigma = imp.importance_sigma
    assert sigma == pytest.approx(np.sqrt(plain.control_expectations().mean_square), rel=1e-2)
    first = imp.steps + 1 - imp.counted_samples
    runs = list(range(40))
    a = imp.batch(5, runs, record=runs)
    b = plain.batch(5, runs, record=runs)
    shifted = 0
    for level, ta, tb in zip(a.levels, a.traces, b.traces, strict=True):
        d = np.asarray(ta.depth_deviation) - np.asarray(tb.depth_deviation)
        if level == 0.0:
            assert np.all(d == 0.0)  # the plain share: the same surface, bit for bit
            continue
        shifted += 1
        k = int(np.argmax(np.abs(d)))
        assert k >= first
        assert abs(d[k]) == pytest.approx(level * sigma, rel=2e-3)
    assert shifted > 20


def test_the_weights_average_to_one():
    sim = _core.Simulation(
        ROW,
        FIELD,
        SPEED,
        10.0,
        model="linear",
        importance_levels=[3.0, 4.5],
        importance_defensive=0.2,
    )
    w = np.exp(np.asarray(sim.batch(11, list(range(3000))).log_weights))
    iv = mean_interval(w)
    assert iv.low <= 1.0 <= iv.high, iv
    assert np.all(w <= 1.0 / 0.2 * (1 + 1e-12))  # the defensive bound


@pytest.mark.parametrize("p", [1e-4, 1e-5, 1e-6])
def test_the_interval_covers_the_exact_linear_probability(p):
    # 200 independent campaigns of 100 linear runs of 10 s (different seeds)
    probe = _core.Simulation(ROW, FIELD, SPEED, 10.0, model="linear", importance_levels=[1.0])
    a = probe.importance_sigma * _z(p)
    exact = (
        _core.Simulation(ROW, FIELD, SPEED, 10.0, model="linear", warmup=probe.warmup, tolerance=a)
        .control_expectations()
        .exceedance_fraction
    )
    assert exact == pytest.approx(p, rel=0.1)  # a is where the Gaussian answer is p
    # the tolerance at a: each run's exceedance fraction is the engine's own statistic
    sim = _core.Simulation(
        ROW,
        FIELD,
        SPEED,
        10.0,
        model="linear",
        tolerance=a,
        importance_levels=[a / probe.importance_sigma],
    )
    covered, widths = 0, []
    campaigns, runs = 200, 100
    for c in range(campaigns):
        b = sim.batch(1000 + c, list(range(runs)))
        f = np.asarray(b.statistics["exceedance_fraction"])
        iv = mean_interval(np.exp(np.asarray(b.log_weights)) * f)
        covered += iv.low <= exact <= iv.high
        widths.append((iv.high - iv.low) / 2 / exact)
    rate = covered / campaigns
    print(f"p = {p}: coverage {rate:.3f}, median half-width {np.median(widths):.1%}")
    assert 0.90 <= rate <= 0.99, f"coverage {rate:.3f} at p = {p}"
    assert np.median(widths) < 0.5  # 100 runs already pin a 1e-6 tail to tens of per cent


def test_tail_campaign_reports_the_curve():
    res = tail_campaign(ROW, "C", SPEED, duration=8.0, runs=120, seed=3, model="linear")
    assert [p.threshold for p in res.points] == sorted(p.threshold for p in res.points)
    for p in res.points:
        # the linear model: each estimate within 4 of its standard errors of the exact
        # probability (five thresholds; the coverage test above checks the intervals)
        assert abs(p.exceedance.estimate - p.linear_exact) < 4 * p.exceedance.stderr
        # a run's time fraction above a is at most 1{its max exceeds a}, run by run, so
        # the weighted means keep the order
        assert p.max_exceedance.estimate >= p.exceedance.estimate
    text = res.summary()
    assert "importance" in text and "linear exact" in text
    d = res.to_dict()
    assert d["runs"] == 120 and len(d["points"]) == 5
    # the weights are not degenerate: more than a tenth of the runs count
    assert res.effective_sample_size > 12


def test_bad_importance_settings_name_the_parameter():
    for kw, name in [
        ({"importance_levels": []}, "importance_levels"),
        ({"importance_levels": [-1.0]}, "importance_levels"),
        ({"importance_levels": [float("nan")]}, "importance_levels"),
        ({"importance_levels": [3.0], "importance_defensive": 0.0}, "importance_defensive"),
        ({"importance_levels": [3.0], "importance_defensive": 1.0}, "importance_defensive"),
        ({"importance_levels": [3.0], "roller_envelope": True}, "roller_envelope"),
        ({"importance_levels": [3.0], "warmup": 0.1}, "warmup"),
    ]:
        with pytest.raises(tillvib.ParameterError) as err:
            _core.Simulation(ROW, FIELD, SPEED, 10.0, **kw)
        assert err.value.parameter == name, kw
    x = np.linspace(0.0, 200.0, 2001)
    survey = tillvib.Field.measured(x, 0.01 * np.sin(x))
    with pytest.raises(tillvib.ParameterError) as err:
        _core.Simulation(ROW, survey, SPEED, 10.0, importance_levels=[3.0])
    assert err.value.parameter == "field"
    with pytest.raises(tillvib.ParameterError) as err:
        tail_campaign(ROW, "C", SPEED, runs=1)
    assert err.value.parameter == "runs"


def test_tillvib_run_tails_writes_the_curve(tmp_path):
    import json

    from tillvib.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(
        '[implement]\npreset = "row-unit"\n[field]\nclass = "C"\n'
        "[campaign]\nspeed = 3.33\nduration = 8.0\nruns = 16\n"
    )
    out = tmp_path / "out"
    assert main(["run", str(cfg), "--out", str(out), "--no-progress", "--tails", "24"]) == 0
    tails = json.loads((out / "tails.json").read_text())
    assert tails["runs"] == 24 and len(tails["points"]) == 5
    assert json.loads((out / "report.json").read_text())["tails"] == tails
    assert (out / "tails.png").stat().st_size > 10_000
