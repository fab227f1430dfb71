"""Importance sampling on a carrier and over varying soil (issue 20, docs/model.md §4.10).

- On a carrier the design points and weights are those of the whole linear system's
  response to the surface, read at the implement's three points and the two tyres: on the
  linear model on a carrier the importance-sampling interval of P(|Δh| > a) covers the
  exact answer (``Simulation.control_expectations`` at tolerance a, itself checked by the
  Rust brute-force and campaign tests) in 90–99 % of 200 independent small campaigns.
- Over varying soil the factor is drawn from its own law (unshifted): the weights are the
  surface's alone, σ is the surface part of Δh's σ, and the estimate agrees with a plain
  campaign and with the exact Gaussian answer of the linear model over both inputs.
"""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import SoilVariability, _core
from tillvib.campaign_stats import mean_interval
from tillvib.tails import _z

TRACTOR = "row-crop-tractor"
SPEED = 3.33
# the carrier's slowest mode sets importance sampling's warm-up (20 time constants, 26 s)
DURATION = 32.0


def test_the_interval_covers_the_exact_linear_probability_on_a_carrier():
    row = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    field = tillvib.Field.iso8608("C")
    p = 1e-5
    probe = _core.Simulation(row, field, SPEED, DURATION, model="linear", importance_levels=[1.0])
    plain = _core.Simulation(row, field, SPEED, DURATION, model="linear", warmup=probe.warmup)
    # σ is the carrier system's: the stationary mean square of its linear Δh
    assert probe.importance_sigma == pytest.approx(
        np.sqrt(plain.control_expectations().mean_square), rel=1e-2
    )
    bare = _core.Simulation(
        tillvib.Implement.preset("row-unit"),
        field,
        SPEED,
        DURATION,
        model="linear",
        importance_levels=[1.0],
    )
    assert abs(probe.importance_sigma / bare.importance_sigma - 1) > 0.01  # the carrier matters
    a = probe.importance_sigma * _z(p)
    exact = (
        _core.Simulation(
            row, field, SPEED, DURATION, model="linear", warmup=probe.warmup, tolerance=a
        )
        .control_expectations()
        .exceedance_fraction
    )
    assert exact == pytest.approx(p, rel=0.1)
    sim = _core.Simulation(
        row,
        field,
        SPEED,
        DURATION,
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
    print(f"carrier p = {p}: coverage {rate:.3f}, median half-width {np.median(widths):.1%}")
    assert 0.90 <= rate <= 0.99, f"coverage {rate:.3f}"
    assert np.median(widths) < 0.5


@pytest.mark.parametrize("rollers", [False, True])
def test_over_varying_soil_the_estimate_agrees_with_a_plain_campaign(rollers):
    row = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C", soil=SoilVariability(0.4, 2.0, rollers=rollers))
    probe = _core.Simulation(row, field, SPEED, 10.0, model="linear", importance_levels=[1.0])
    surface = _core.Simulation(
        row, tillvib.Field.iso8608("C"), SPEED, 10.0, model="linear", importance_levels=[1.0]
    )
    # σ is the surface part: the weights are the surface's alone
    assert probe.importance_sigma == surface.importance_sigma
    total = _core.Simulation(row, field, SPEED, 10.0, model="linear", warmup=probe.warmup)
    sigma_total = np.sqrt(total.control_expectations().mean_square)
    assert sigma_total > 1.02 * probe.importance_sigma  # the soil adds to Δh's variance
    # a level a plain campaign resolves: P ≈ 2e-3 of the total Gaussian Δh
    a = sigma_total * _z(2e-3)
    exact = (
        _core.Simulation(row, field, SPEED, 10.0, model="linear", warmup=probe.warmup, tolerance=a)
        .control_expectations()
        .exceedance_fraction
    )
    kwargs = dict(model="linear", tolerance=a, warmup=probe.warmup)
    imp = _core.Simulation(
        row, field, SPEED, 10.0, importance_levels=[a / probe.importance_sigma], **kwargs
    )
    plain = _core.Simulation(row, field, SPEED, 10.0, **kwargs)
    runs = list(range(400))
    b = imp.batch(7, runs)
    est = mean_interval(
        np.exp(np.asarray(b.log_weights)) * np.asarray(b.statistics["exceedance_fraction"])
    )
    ref = mean_interval(np.asarray(plain.batch(8, runs).statistics["exceedance_fraction"]))
    se = np.hypot(est.stderr, ref.stderr)
    print(
        f"soil rollers={rollers}: exact {exact:.4e}, "
        f"importance {est.estimate:.4e} ± {est.stderr:.1e}, "
        f"plain {ref.estimate:.4e} ± {ref.stderr:.1e}, "
        f"z = {(est.estimate - ref.estimate) / se:+.2f}, "
        f"z(exact) = {(est.estimate - exact) / est.stderr:+.2f}"
    )
    assert abs(est.estimate - ref.estimate) <= 3 * se
    assert abs(est.estimate - exact) <= 3 * est.stderr


@pytest.mark.parametrize("case", ["carrier", "soil"])
def test_a_nonlinear_run_carries_the_weight_of_its_heights(case):
    # the weight is a function of the run's heights alone (its linear Δh over them): a
    # nonlinear run, RK4 or Dormand–Prince, carries the linear run's weight bit for bit
    if case == "carrier":
        row = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
        field = tillvib.Field.iso8608("C")
    else:
        row = tillvib.Implement.preset("row-unit")
        field = tillvib.Field.iso8608("C", soil=SoilVariability(0.3, 2.0, rollers=True))
    kwargs = dict(importance_levels=[3.0, 4.0], importance_defensive=0.2, dt=1e-3)
    runs = list(range(6))
    linear = _core.Simulation(row, field, SPEED, DURATION, model="linear", **kwargs).batch(3, runs)
    for method in ("rk4", "dopri5"):
        sim = _core.Simulation(row, field, SPEED, DURATION, method=method, **kwargs)
        b = sim.batch(3, runs)
        assert list(b.log_weights) == list(linear.log_weights), method
        assert list(b.levels) == list(linear.levels)
        assert any(level > 0 for level in b.levels)
