"""The step's error in every campaign report (issue 21, item 1): the first runs again at
half the step, paired, Richardson's bias of each headline figure with its interval, the
warning and the step that would do (tillvib.step_check)."""

from __future__ import annotations

import concurrent.futures
import json
import math

import numpy as np
import pytest

import tillvib
from tillvib import ParameterError, step_check
from tillvib.cli import main
from tillvib.config import parse_campaign
from tillvib.montecarlo import MonteCarloResult, campaign_parameters
from tillvib.report import format_report, write_report
from tillvib.summary import STUDENT_T, Estimate

ROW = tillvib.Implement.preset("row-unit")
SPEED = 12 / 3.6
FIGURES = ("rms_depth_deviation", "exceedance_fraction", "liftoff_fraction_front")
FIGURES += ("liftoff_fraction_rear",)


def campaign(**changes):
    base = dict(duration=10.0, runs=24, warmup=1.0, progress=False)
    return tillvib.monte_carlo(ROW, "C", SPEED, **{**base, **changes})


def truth(coarse: MonteCarloResult, fine: MonteCarloResult, m: int) -> dict[str, float]:
    """Each headline figure at the coarse step minus the fine step's, over the first m
    runs (the same surfaces): the step error the check estimates."""
    a, b = coarse.table, fine.table
    out = {
        "rms_depth_deviation": math.sqrt(np.mean(a["rms_depth_deviation"][:m] ** 2))
        - math.sqrt(np.mean(b["rms_depth_deviation"][:m] ** 2)),
        "exceedance_fraction": float(
            np.mean(a["exceedance_fraction"][:m] - b["exceedance_fraction"][:m])
        ),
    }
    for j, roller in enumerate(("front", "rear")):
        out[f"liftoff_fraction_{roller}"] = float(
            np.mean(a["liftoff_fraction"][:m, j] - b["liftoff_fraction"][:m, j])
        )
    return out


def test_the_1_2_5_steps():
    assert step_check.nice_step(0.0013) == 0.001
    assert step_check.nice_step(0.002) == 0.002
    assert step_check.nice_step(0.0049) == 0.002
    assert step_check.nice_step(0.00051) == 0.0005
    assert step_check.nice_step(7e-5) == 5e-5
    assert step_check.nice_step(0.0) is None and step_check.nice_step(math.inf) is None


def test_richardson_recovers_a_known_power_law():
    """Synthetic per-run statistics s_r(dt) = s_r(0) + c_r dt^p with the assumed orders
    (2 for the mean square, 1 for the fractions): the estimate is the true bias, and the
    interval (any order >= 1) covers it."""
    rng = np.random.default_rng(0)
    m, dt = 40, 0.004
    ms0 = rng.uniform(2e-6, 4e-6, m)
    c_ms = rng.uniform(-2e-3, -1e-3, m)  # m²/s²: dt² c ~ -2e-8
    f0 = rng.uniform(0.0, 0.1, (m, 2))
    c_f = rng.uniform(-0.3, -0.1, (m, 2))  # 1/s
    e0 = rng.uniform(0.0, 0.01, m)
    c_e = rng.uniform(0.0, 0.5, m)

    def table(h: float) -> dict[str, np.ndarray]:
        return {
            "rms_depth_deviation": np.sqrt(ms0 + c_ms * h**2),
            "exceedance_fraction": e0 + c_e * h,
            "liftoff_fraction": f0 + c_f * h,
        }

    half = step_check.HalfStep(dt, table(dt / 2), 1.0, 10.0)
    at_dt = table(dt)
    rms = math.sqrt(np.mean(at_dt["rms_depth_deviation"] ** 2))

    def est(x: float, hw: float) -> Estimate:
        return Estimate(x, x - hw, x + hw, hw / 2, STUDENT_T, "m")

    headline = {name: est(0.5, 1e-9) for name in FIGURES}
    headline["rms_depth_deviation"] = est(rms, 1e-9)
    units = {"rms_depth_deviation": "m", "exceedance_fraction": "1", "liftoff_fraction": "1"}
    se = step_check.step_error(half, at_dt, headline, units)
    exact = {
        "rms_depth_deviation": rms - math.sqrt(np.mean(ms0)),
        "exceedance_fraction": float(np.mean(c_e) * dt),
        "liftoff_fraction_front": float(np.mean(c_f[:, 0]) * dt),
        "liftoff_fraction_rear": float(np.mean(c_f[:, 1]) * dt),
    }
    for name in FIGURES:
        f = se.figures[name]
        # the RMS through the square root: exact to the delta method's second order
        rel = 1e-2 if name == "rms_depth_deviation" else 1e-12
        assert f.bias == pytest.approx(exact[name], rel=rel), name
        assert f.low <= exact[name] <= f.high, name
        assert f.exceeds and f.step is not None and f.step < dt
    assert se.cost == pytest.approx(0.1)
    assert len(se.warnings) == 4


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_the_bias_interval_covers_the_error_against_a_fine_step(model):
    """A deliberately coarse step (4 ms): the check's bias interval covers the change of
    each headline figure against a 0.125 ms run of the same runs (the dt -> 0 answer to
    within 1e-4 of these figures' errors); the RMS moves well beyond its noise in both
    models, and in the linear model (per-sample counts) the rear roller's lift-off too,
    so the check is not trivially right. The nonlinear lift-off no longer does: with the
    landings sub-stepped and the crossings located on the quadratic its change at 4 ms
    is within its noise (bias −2.1e-4, interval [−4.5e-4, +2.8e-5] of a share of 0.044)."""
    coarse = campaign(dt=0.004, model=model)
    fine = campaign(dt=0.000125, model=model, control=False, step_error=False)
    se = coarse.summary().step_error
    assert se.enabled and se.runs == 24 and se.dt == 0.004
    want = truth(coarse, fine, se.runs)
    for name in FIGURES:
        f = se.figures[name]
        assert f.low <= want[name] <= f.high, (name, f.low, want[name], f.high)
    moved = ("rms_depth_deviation",) + (("liftoff_fraction_rear",) if model == "linear" else ())
    for name in moved:
        f = se.figures[name]
        assert f.high < 0.0, name  # the coarse step lowers them, significantly
    # the same runs: the campaign's own table is untouched by the check
    plain = campaign(dt=0.004, model=model, step_error=False)
    for key, column in plain.table.items():
        np.testing.assert_array_equal(column, coarse.table[key])


def test_the_warning_fires_at_a_coarse_step_and_not_at_a_fine_one(tmp_path):
    # the linear model: it keeps the first-order hold (docs/model.md §4.2), whose O(dt²)
    # error at 4 ms is several fifths of the half-width (the nonlinear model's stage-exact
    # input leaves its RMS within a fifth even there)
    coarse = campaign(dt=0.004, runs=32, model="linear")
    se = coarse.summary().step_error
    rms = se.figures["rms_depth_deviation"]
    assert rms.exceeds and rms.share > step_check.BIAS_SHARE
    # the named step: the largest 1-2-5 step whose predicted bias is below a fifth of
    # the half-width, at the figure's order
    for f in se.figures.values():
        if not f.exceeds:
            continue
        assert f.step is not None and f.step < se.dt

        def predicted(h: float, f=f) -> float:
            return abs(f.bias) * (h / se.dt) ** f.order

        assert predicted(f.step) < step_check.BIAS_SHARE * f.half_width
        bigger = [s for s in (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3) if s > f.step]
        assert predicted(bigger[0]) >= step_check.BIAS_SHARE * f.half_width
    text, _ = write_report(coarse, tmp_path, plot=False)
    assert "Step error (dt = 4 ms against dt/2 on the first 32 runs" in text
    assert "warning: the step's error in the RMS depth deviation" in text
    assert f"dt = {rms.step:g} s would do" in text
    on_file = json.loads((tmp_path / "report.json").read_text(encoding="utf-8"))
    saved = on_file["statistics"]["step_error"]
    assert saved["figures"]["rms_depth_deviation"]["exceeds"] is True
    assert saved["warnings"] == se.warnings and saved["cost"] == pytest.approx(se.cost)
    assert "step error at dt = 0.004 s" in coarse._repr_html_()

    fine = campaign(dt=0.00005, runs=32, model="linear")
    quiet = fine.summary().step_error
    assert quiet.enabled and not quiet.warnings
    assert all(f.share < step_check.BIAS_SHARE for f in quiet.figures.values())
    assert "warning: the step's error" not in format_report(
        json.loads(json.dumps(write_report(fine, tmp_path / "fine", plot=False)[1]))
    )


def test_the_check_changes_no_bit_of_the_campaign_in_any_grouping():
    off = campaign(runs=12, duration=3.0, step_error=False)
    on = campaign(runs=12, duration=3.0, shard_size=5)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        spread = campaign(runs=12, duration=3.0, shard_size=7, executor=pool)
    for key, column in off.table.items():
        np.testing.assert_array_equal(column, on.table[key])
        np.testing.assert_array_equal(column, spread.table[key])
    np.testing.assert_array_equal(off.histogram_counts, on.histogram_counts)
    np.testing.assert_array_equal(off.spectra, spread.spectra)
    for key, column in on.half_step.table.items():  # and the check's own runs alike
        np.testing.assert_array_equal(column, spread.half_step.table[key])
    assert off.half_step is None
    assert off.summary().step_error.enabled is False
    assert "step_error=False" in off.summary().step_error.reason
    assert off.parameters == on.parameters  # a checkpoint resumes either way
    assert on.summary().step_error.runs == 12


def test_the_setting_in_the_campaign_the_file_and_the_command_line(tmp_path, capsys):
    c = tillvib.Campaign(ROW, "C", speed=SPEED, duration=2.0, runs=3)
    off = c.replace(step_error=False)
    assert c.step_error is True and off.step_error is False
    assert c.engine_key == off.engine_key and c.key != off.key
    assert campaign_parameters(c) == campaign_parameters(off)
    assert "step_error" not in c.engine_settings()
    with pytest.raises(ParameterError, match="step_error"):
        tillvib.Campaign(ROW, "C", speed=SPEED, step_error="no")
    assert parse_campaign("[campaign]\nstep_error = false\n").step_error is False
    with pytest.raises(ParameterError) as err:
        parse_campaign("[campaign]\nstep_error = 1\n")
    assert err.value.parameter == "campaign.step_error"
    config = tmp_path / "tiny.toml"
    config.write_text(
        '[implement]\npreset = "row-unit"\n[campaign]\nspeed_kmh = 12.0\nduration = 2.0\n'
        "runs = 3\n",
        encoding="utf-8",
    )
    out = tmp_path / "a"
    assert main(["montecarlo", str(config), "--out", str(out), "--no-plot"]) == 0
    assert "Step error (dt = " in capsys.readouterr().out
    saved = MonteCarloResult.load(out / "result.npz")  # the check survives the file
    assert saved.half_step is not None and saved.half_step.runs == 3
    assert saved.summary().step_error.enabled and saved.summary().step_error.runs == 3
    out = tmp_path / "b"
    assert main(["montecarlo", str(config), "--out", str(out), "--no-plot", "--no-step-error"]) == 0
    assert "Step error: not checked (turned off (step_error=False))" in capsys.readouterr().out
    assert MonteCarloResult.load(out / "result.npz").half_step is None
    for flags, shown in (([], "Step error (dt = "), (["--no-step-error"], "not checked")):
        out = tmp_path / f"run{len(flags)}"
        assert main(["run", str(config), "--out", str(out), "--no-progress", *flags]) == 0
        assert shown in capsys.readouterr().out
        report = json.loads((out / "report.json").read_text(encoding="utf-8"))
        assert report["statistics"]["step_error"]["enabled"] is (not flags)
    config.write_text(config.read_text(encoding="utf-8") + "step_error = false\n", "utf-8")
    assert main(["run", str(config), "--out", str(tmp_path / "file"), "--no-progress"]) == 0
    assert "Step error: not checked" in capsys.readouterr().out


def test_save_and_load_keep_the_check(tmp_path):
    r = campaign(runs=4, duration=2.0)
    back = MonteCarloResult.load(r.save(tmp_path / "r.npz"))
    for key, column in r.half_step.table.items():
        np.testing.assert_array_equal(column, back.half_step.table[key])
    assert back.summary().step_error.to_dict() == r.summary().step_error.to_dict()


def test_where_the_check_does_not_apply_it_says_why():
    dopri = campaign(runs=3, duration=2.0, method="dopri5")
    assert dopri.half_step is None
    assert "rtol" in dopri.summary().step_error.reason
    one = campaign(runs=1, duration=2.0)
    assert "two runs" in one.summary().step_error.reason
