"""Control-variate intervals of rare events (issue 21, item 3; docs/montecarlo.md,
"Control variates", and :mod:`tillvib.control_variates`, "Few runs see the event").

- The reproduction: no nonlinear run exceeds but a linear control does; the interval
  used to have no width (β̂ = 0, s = 0). It now has the plain bound's.
- Fay & Feuer's gamma interval against its definition (scipy.stats.gamma) and against
  Garwood's exact Poisson interval, which it is when every value is the same.
- Coverage over repeated campaigns with a known truth: the linear model, whose exact
  P(|Δh| > a) is known (docs/model.md §4.9) at two thresholds, one the figure, the other
  its control.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import tillvib
from tillvib import _core
from tillvib import campaign_stats as cs
from tillvib import control_variates as cv
from tillvib.tails import _z

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")
SPEED = 12 / 3.6


def test_no_exceeding_run_with_an_exceeding_control_keeps_the_plain_width():
    # the shape of monte_carlo(cultivator, "C", 12/3.6, 30.0, 5000, seed=94002): no run's
    # figure above 0, a few controls above 0 (the exact engine case is the next test)
    n = 5000
    y = np.zeros(n)
    x = np.zeros(n)
    x[[17, 400, 3100]] = [2e-4, 5e-5, 1e-4]
    plain = cs.fraction_with_bound(y, cs.share_interval(0, n))
    e = cv.clipped(cv.estimate(y, x, 3e-8, plain=plain))
    assert e.method == "plain (few events)" and e.events == 0
    assert e.high == plain.high > 0.0 and e.low == 0.0 == e.estimate


def test_the_reproduction_reports_an_interval_with_width():
    r = tillvib.monte_carlo(
        tillvib.Implement.preset("cultivator"),
        "C",
        12 / 3.6,
        30.0,
        5000,
        seed=94002,
        progress=False,
    )
    d = r.summary().to_dict()["control_variates"]["exceedance_fraction"]
    print(d)
    assert d["high"] > d["low"]
    assert d["high"] >= d["plain"]["high"]  # never narrower than the plain evidence
    assert d["low"] <= d["estimate"] <= d["high"]


def test_gamma_interval_is_its_definition_and_garwood_for_equal_values():
    rng = np.random.default_rng(1)
    x = np.zeros(1000)
    x[rng.choice(1000, 7, replace=False)] = rng.exponential(1e-3, 7)
    g = cs.gamma_interval(x)
    n = x.size
    y, v, w = x.sum() / n, (x @ x) / n**2, x.max() / n
    low = stats.gamma.ppf(0.025, a=y * y / v, scale=v / y)
    high = stats.gamma.ppf(0.975, a=(y + w) ** 2 / (v + w * w), scale=(v + w * w) / (y + w))
    assert g.estimate == pytest.approx(y, rel=1e-14)
    assert g.low == pytest.approx(low, rel=1e-10) and g.high == pytest.approx(high, rel=1e-10)
    # k runs of the same value c: Garwood's exact Poisson interval for k, times c/n
    c, k = 2e-3, 6
    x = np.zeros(500)
    x[:k] = c
    g = cs.gamma_interval(x)
    assert g.low == pytest.approx(stats.chi2.ppf(0.025, 2 * k) / 2 * c / 500, rel=1e-10)
    assert g.high == pytest.approx(stats.chi2.ppf(0.975, 2 * k + 2) / 2 * c / 500, rel=1e-10)


def test_the_dof_follow_the_runs_that_see_the_event():
    rng = np.random.default_rng(2)
    n, m = 400, 14
    x = np.zeros(n)
    x[:m] = rng.exponential(1e-3, m)
    y = 0.8 * x + np.where(x > 0, rng.normal(0, 1e-4, n), 0.0)
    y = np.clip(y, 0.0, None)
    e = cv.estimate(y, x, 14e-3 / n * 1.1)
    assert e.method == "control variate" and e.events == m
    half = e.high - e.estimate
    assert half == pytest.approx(stats.t.ppf(0.975, m - 1) * e.stderr, rel=1e-10)
    # a figure every run makes non-zero (a mean square) keeps n − 2
    z = rng.normal(1.0, 0.1, 50)
    e = cv.estimate(z**2, z, 1.0)
    assert e.high - e.estimate == pytest.approx(stats.t.ppf(0.975, 48) * e.stderr, rel=1e-10)


#: The coverage study: campaigns of RUNS linear runs of DURATION s, P(|Δh| > a) at the
#: Gaussian level P_FIGURE with the fraction above the level P_CONTROL as control. The
#: same expected number of runs seeing the event as 1000 runs of 30 s at 3e-6 (a median of
#: 6 here, 9 there), at a fiftieth of the cost.
RUNS, DURATION, CAMPAIGNS = 50, 3.0, 600


@pytest.mark.parametrize("p_control", [1e-3, 2e-4])
def test_coverage_of_the_rare_exceedance_over_repeated_campaigns(p_control):
    """600 campaigns: the control-variate interval of P(|Δh| > a), true P = 6e-4, covers
    the exact answer in 93-99 % of them (measured on 2000-3000 campaigns of seed 5: 96.7 %
    and 96.4 %; binomial sd at 96.5 % 0.75 %, so the band is more than 3 sd either
    side; the t interval on n − 2 dof the rule replaces covers about 87 % here, 86.7 %
    in the issue's 1000-run, 30 s set-up, and fails the band). The control sees the
    event in more runs (1e-3) or in fewer (2e-4) than the figure."""
    p_figure = 6e-4
    probe = _core.Simulation(ROW, FIELD, SPEED, DURATION, model="linear")
    sigma = math.sqrt(probe.control_expectations().mean_square)
    a_y, a_x = sigma * _z(p_figure), sigma * _z(p_control)

    def exact(a: float) -> float:
        sim = _core.Simulation(ROW, FIELD, SPEED, DURATION, model="linear", tolerance=a)
        return float(sim.control_expectations().exceedance_fraction)

    truth, mu = exact(a_y), exact(a_x)
    sim = _core.Simulation(
        ROW, FIELD, SPEED, DURATION, model="linear", tolerance=a_y, thresholds=[a_x]
    )
    b = sim.batch(7, list(range(RUNS * CAMPAIGNS)))
    y = np.asarray(b.statistics["exceedance_fraction"])
    x = np.asarray(b.threshold_crossings)[:, 0] / sim.counted_samples
    covered, old, events = 0, 0, []
    for k in range(CAMPAIGNS):
        yk, xk = y[k * RUNS : (k + 1) * RUNS], x[k * RUNS : (k + 1) * RUNS]
        plain = cs.fraction_with_bound(yk, cs.share_interval(int(np.sum(yk > 0)), RUNS))
        e = cv.clipped(cv.estimate(yk, xk, mu, plain=plain))
        covered += e.low <= truth <= e.high
        events.append(e.events)
        # the t interval on n − 2 dof the rule replaces, from its definition
        dx, dy = xk - xk.mean(), yk - yk.mean()
        if dx @ dx > 0:
            beta = (dx @ dy) / (dx @ dx)
            r = dy - beta * dx
            se = math.sqrt(r @ r / (RUNS - 2) * (1 / RUNS + (xk.mean() - mu) ** 2 / (dx @ dx)))
            theta = yk.mean() - beta * (xk.mean() - mu)
            half = stats.t.ppf(0.975, RUNS - 2) * se
            old += max(0.0, theta - half) <= truth <= theta + half
        else:
            old += plain.low <= truth <= plain.high
    rate = covered / CAMPAIGNS
    print(
        f"control at {p_control}: coverage {rate:.3f} of {CAMPAIGNS}; runs seeing the event "
        f"median {np.median(events)}; truth {truth:.3e}; the t interval on n − 2 dof: "
        f"{old / CAMPAIGNS:.3f}"
    )
    assert 0.93 <= rate <= 0.99, rate
