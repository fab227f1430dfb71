"""Control variates from the linear model (issue 14, item 1): the estimator of
:mod:`tillvib.control_variates` against an independent derivation and in repeated
samples with a known mean, the control statistics of the engine against a linear run,
and the coverage of the control-variate intervals of whole campaigns."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tillvib
from tillvib import control_variates as cv
from tillvib.montecarlo import monte_carlo

SPEED = 12 / 3.6


# ---------------------------------------------------------------- the estimator


def _ols_at(y: np.ndarray, x: np.ndarray, mu: float) -> tuple[float, float]:
    """The least-squares line of y on x read at x = mu, and its standard error, from the
    design matrix: se² = s² · a (XᵀX)⁻¹ aᵀ with a = (1, mu) and s² on n − 2 dof."""
    design = np.column_stack([np.ones_like(x), x])
    coef, res, _, _ = np.linalg.lstsq(design, y, rcond=None)
    s2 = float(res[0]) / (y.size - 2)
    a = np.array([1.0, mu])
    return float(a @ coef), math.sqrt(s2 * float(a @ np.linalg.inv(design.T @ design) @ a))


def test_estimate_is_the_regression_line_at_the_known_mean():
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 0.5, 40)
    y = 1.5 * x + rng.normal(0.0, 0.2, 40)
    e = cv.estimate(y, x, 2.1)
    value, se = _ols_at(y, x, 2.1)
    assert e.method == "control variate"
    assert math.isclose(e.estimate, value, rel_tol=1e-12)
    assert math.isclose(e.stderr, se, rel_tol=1e-10)
    from scipy.stats import t

    half = t.ppf(0.975, 38) * se
    assert math.isclose(e.high - e.estimate, half, rel_tol=1e-10)
    plain_var = np.var(y, ddof=1) / y.size
    assert math.isclose(e.variance_reduction, plain_var / se**2, rel_tol=1e-12)
    assert math.isclose(e.correlation, np.corrcoef(x, y)[0, 1], rel_tol=1e-12)
    assert e.plain.estimate == float(np.mean(y))


def test_a_figure_equal_to_its_control_is_its_expectation():
    x = np.random.default_rng(0).normal(size=10)
    e = cv.estimate(x, x, 0.25)
    assert math.isclose(e.estimate, 0.25, abs_tol=1e-15) and e.stderr < 1e-15
    assert math.isclose(e.beta, 1.0, rel_tol=1e-14)


def test_without_spread_in_the_control_the_plain_estimate_stands():
    # every run sees the event (fewer that did would take the few-events rule first)
    y = np.array([0.05, 0.1, 0.02, 0.2])
    e = cv.estimate(y, np.zeros(4), 1e-9)
    assert e.method == "plain" and e.estimate == pytest.approx(0.0925) and e.variance_reduction == 1
    assert cv.estimate(y[:2], y[:2], 0.0).method == "plain"  # fewer than 3 runs


def test_a_known_bound_on_the_expectation_widens_the_interval():
    rng = np.random.default_rng(5)
    x = rng.normal(size=30)
    y = 2.0 * x + rng.normal(size=30)
    exact, bounded = cv.estimate(y, x, 0.0), cv.estimate(y, x, 0.0, bound=0.01)
    assert bounded.bias_allowance == pytest.approx(abs(exact.beta) * 0.01)
    assert bounded.high - bounded.estimate == pytest.approx(
        exact.high - exact.estimate + bounded.bias_allowance
    )


def test_coverage_in_repeated_samples_with_a_known_mean():
    """Bivariate normal (Y, X) with known E[X] = 1 and E[Y] = 3, 12 pairs per sample:
    the t interval on n − 2 dof is exact given the X's, so 95 % of 4000 intervals cover
    3 (binomial: 94.0-96.0 % with probability > 0.999). Can fail: the normal quantile,
    or n − 1 dof, or ignoring the estimated β (the (X̄ − μ)² term) cover 91-94 %."""
    rng = np.random.default_rng(11)
    covered = 0
    for _ in range(4000):
        x = 1.0 + rng.normal(0.0, 1.0, 12)
        y = 3.0 + 0.8 * (x - 1.0) + rng.normal(0.0, 0.3, 12)
        covered += cv.estimate(y, x, 1.0).contains(3.0)
    assert 3760 <= covered <= 3840, covered


# ---------------------------------------------------------------- the engine's controls


@pytest.mark.parametrize("preset", ["row-unit", "cultivator"])
@pytest.mark.parametrize("method", ["rk4", "dopri5"])
def test_control_statistics_are_the_linear_run_s_bit_for_bit(preset, method):
    imp = tillvib.Implement.preset(preset)
    field = tillvib.Field.iso8608("E")
    kw = dict(speed=2.0, duration=2.5, seed=4, tolerance=0.005)
    runs = range(6) if method == "rk4" else [0, 3]
    nl = tillvib.batch(imp, field, runs=runs, method=method, **kw)
    lin = tillvib.batch(imp, field, runs=runs, model="linear", dt=nl.dt, **kw)
    c, s = nl.stats, lin.stats
    # sqrt is correctly rounded: equal RMS bits from equal mean squares
    np.testing.assert_array_equal(np.sqrt(c["control_mean_square"]), s["rms_depth_deviation"])
    np.testing.assert_array_equal(c["control_exceedance_fraction"], s["exceedance_fraction"])
    np.testing.assert_array_equal(c["control_liftoff_fraction"], s["liftoff_fraction"])
    assert np.any(s["exceedance_fraction"] > 0) and np.any(s["liftoff_fraction"] > 0)
    # a linear run has no control statistics; control=False keeps none and changes nothing
    assert np.all(np.isnan(s["control_mean_square"]))
    off = tillvib.batch(imp, field, runs=runs, method=method, control=False, **kw)
    assert np.all(np.isnan(off.stats["control_liftoff_fraction"]))
    for key in ("rms_depth_deviation", "liftoff_count", "min_roller_force"):
        np.testing.assert_array_equal(off.stats[key], nl.stats[key], err_msg=key)


def test_simulate_keeps_the_same_controls_as_the_batch():
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("D")
    res = tillvib.batch(imp, field, 3.0, 3.0, runs=5, seed=2)
    tr = tillvib.simulate(imp, field, 3.0, 3.0, seed=2, run=3)
    for key in ("control_mean_square", "control_liftoff_fraction"):
        np.testing.assert_array_equal(tr.stats()[key], res.stats[key][3])


def test_control_expectations_of_a_simulation():
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    sim = tillvib._core.Simulation(imp, field, SPEED, 10.0)
    e = sim.control_expectations()
    assert sim.control
    assert e.mean_square > 0 and 0 <= e.exceedance_fraction < 1
    assert isinstance(e.liftoff_fraction, tuple) and len(e.liftoff_fraction) == 2
    measured = tillvib.Field.measured(np.linspace(0, 200, 4001), np.zeros(4001))
    with pytest.raises(tillvib.ParameterError) as err:
        tillvib._core.Simulation(imp, measured, SPEED, 10.0).control_expectations()
    assert err.value.parameter == "field"


# ---------------------------------------------------------------- campaigns


def test_summary_gives_both_estimates_and_off_says_why():
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    r = monte_carlo(imp, field, SPEED, 4.0, 24, seed=3, progress=False)
    c = r.summary()["control_variates"]
    assert c["enabled"] and "Lavenberg" in c["estimator"]
    ms = c["mean_square"]
    assert ms["method"] == "control variate" and ms["variance_reduction"] > 5
    rms = c["rms_depth_deviation"]
    assert rms["estimate"] == pytest.approx(math.sqrt(ms["estimate"]))
    assert rms["low"] == pytest.approx(math.sqrt(ms["low"]))
    assert rms["plain"] == r.summary()["depth_deviation"]["pooled_rms"]
    for roller in ("front", "rear"):
        d = c["liftoff_fraction"][roller]
        assert 0.0 <= d["low"] <= d["high"] <= 1.0
    off = monte_carlo(imp, field, SPEED, 4.0, 24, seed=3, progress=False, control=False)
    assert off.summary()["control_variates"] == {
        "enabled": False,
        "reason": "the campaign ran with control=False",
    }
    np.testing.assert_array_equal(off.table["rms_depth_deviation"], r.table["rms_depth_deviation"])
    lin = monte_carlo(imp, field, SPEED, 4.0, 4, seed=3, progress=False, model="linear")
    assert not lin.summary()["control_variates"]["enabled"]


def test_coverage_of_whole_campaigns_with_an_exact_expectation(monkeypatch):
    """The orchestration end to end on the engine double (tests/montecarlo_double.py),
    whose controls are a stationary Gaussian AR(1) series with exact expectations and
    whose "nonlinear" figure x + 0.3 x|x|/s has an exact mean square too:
    σ² + 0.6 E|x|³/s + 0.09 E x⁴/s² = σ² (1 + 1.2 √(2/π) σ/s + 0.27 σ²/s²). 200 campaigns
    of 10 runs: the summary's control-variate interval of the RMS covers its exact value
    in 90-99 %, and the variance reduction is real."""
    import montecarlo_double as double

    double.install(monkeypatch)
    imp, field = tillvib.Implement.preset("row-unit"), tillvib.Field.iso8608("C")
    a, s = double._ar(imp, 3.0, field)
    sigma = s / math.sqrt(1 - a * a)
    r = sigma / s
    exact = math.sqrt(sigma**2 * (1 + 1.2 * math.sqrt(2 / math.pi) * r + 0.27 * r * r))
    covered, reductions = 0, []
    for seed in range(200):
        c = monte_carlo(imp, field, 3.0, 2.0, 10, seed=seed, progress=False)
        rms = c.summary()["control_variates"]["rms_depth_deviation"]
        covered += rms["low"] <= exact <= rms["high"]
        reductions.append(rms["variance_reduction"])
    assert 180 <= covered <= 198, covered
    assert np.median(reductions) > 2


def _coverage_verdict(covered: int, e, what: str) -> None:
    # the expectations are exact (docs/model.md §4.9) with finite bounds
    assert math.isfinite(e.mean_square_bound) and math.isfinite(e.fraction_bound)
    assert 180 <= covered <= 198, f"{what}: covered {covered} of 200"


def test_linear_campaign_intervals_cover_the_control_expectation():
    """A linear campaign's runs are the controls' own statistics: for them a control
    variate is degenerate (the estimate is the expectation itself), so what decides
    whether the control-variate estimates are unbiased is whether the expectation is
    right. 200 campaigns of 8 runs: the plain 95 % interval of the mean square covers
    ``control_expectations().mean_square`` in 90-99 % of them (binomial: > 0.99 if the
    expectation is exact; a 1 % error in it, at these half-widths of about 10 %, still
    passes — the large-campaign test of the expectation is tests/test_control_expectations.py)."""
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    runs = 8
    kw = dict(speed=SPEED, duration=3.0, model="linear")
    res = tillvib.batch(imp, field, runs=200 * runs, seed=77, **kw)
    e = tillvib._core.Simulation(imp, field, SPEED, 3.0, model="linear").control_expectations()
    from tillvib import campaign_stats as cs

    ms = res.stats["rms_depth_deviation"] ** 2
    covered = sum(
        cs.mean_interval(ms[k * runs : (k + 1) * runs]).contains(e.mean_square) for k in range(200)
    )
    print(f"linear: {covered}/200 covered; E = {e.mean_square:.5e}, mean {ms.mean():.5e}")
    _coverage_verdict(covered, e, "linear campaigns")


def test_nonlinear_control_variate_intervals_cover_a_long_plain_campaign():
    """Class C at 12 km/h, row-unit, runs of 3 s: 200 campaigns of 100 runs, each with
    the control-variate 95 % interval of the nonlinear mean square, against the plain
    mean of 100 000 other runs (its standard error is under a quarter of a small campaign's
    control-variate one, which alone would lower a 95 % coverage to about 94 %).
    Coverage 90-99 % if the expectation is exact; with a biased expectation the
    control-variate estimates are biased by β·bias and coverage drops. (The regression
    estimator itself has an O(1/n) bias from β̂'s correlation with X̄ over these skewed
    per-run mean squares: measured +0.78 of its standard error at 6 runs a campaign
    (coverage 84 %), +0.40 at 24 (89 %); at 100 it is about 0.2, docs/montecarlo.md.)"""
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    runs, duration = 100, 3.0
    truth_runs = tillvib.batch(imp, field, SPEED, duration, runs=100_000, seed=1, control=False)
    ms_truth = truth_runs.stats["rms_depth_deviation"] ** 2
    truth, truth_se = ms_truth.mean(), ms_truth.std(ddof=1) / math.sqrt(ms_truth.size)
    res = tillvib.batch(imp, field, SPEED, duration, runs=200 * runs, seed=2)
    e = tillvib._core.Simulation(imp, field, SPEED, duration).control_expectations()
    y = res.stats["rms_depth_deviation"] ** 2
    x = res.stats["control_mean_square"]
    estimates = [
        cv.estimate(y[k * runs : (k + 1) * runs], x[k * runs : (k + 1) * runs], e.mean_square)
        for k in range(200)
    ]
    assert truth_se < 0.25 * np.median([est.stderr for est in estimates])
    covered = sum(est.contains(truth) for est in estimates)
    print(f"nonlinear: {covered}/200 covered; truth {truth:.5e} ± {truth_se:.1e}")
    _coverage_verdict(covered, e, "nonlinear campaigns")
