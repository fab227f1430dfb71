"""The exact expectations of the linear model's run statistics (docs/model.md §4.9)
against large linear-only Monte-Carlo campaigns: the mean square of Δh, the time
fraction with |Δh| > tolerance and each roller's time fraction with a non-positive
linear force, within 3 standard errors, for both presets, two speeds, two bands and
fine, default and coarse steps. The mean square is checked with enough runs for a
standard error of about 0.05 % (at the default step; the coarse-step and ISO-band cases
with a few times that), so that a bias of the size of the continuous-spectrum σ's
(0.1–0.4 %) would show.

The expectation is also checked against the continuous-spectrum σ² it approximates (to
about 1 %), and its error paths (measured field, roller envelope)."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import _core

ISO_BAND = (0.011, 2.83)
DEFAULT = tillvib.field.DEFAULT_BAND

# (preset, speed m/s, band, dt s or None for the default, runs of 30 s)
CASES = [
    ("row-unit", 3.33, DEFAULT, None, 12_000),
    ("row-unit", 2.0, DEFAULT, 5e-4, 2_000),
    ("row-unit", 3.33, ISO_BAND, 6e-3, 6_000),
    ("row-unit", 2.0, ISO_BAND, None, 4_000),
    ("cultivator", 3.33, DEFAULT, 6e-3, 6_000),
    ("cultivator", 2.0, DEFAULT, None, 12_000),
    ("cultivator", 3.33, ISO_BAND, None, 4_000),
    ("cultivator", 2.0, ISO_BAND, 1e-3, 3_000),
]


def _z(sample: np.ndarray, expected: float) -> tuple[float, float]:
    mean = float(sample.mean())
    se = float(sample.std(ddof=1) / np.sqrt(sample.size))
    return mean, (mean - expected) / se if se > 0 else (0.0 if mean == expected else np.inf)


@pytest.mark.parametrize(("preset", "speed", "band", "dt", "runs"), CASES)
def test_expectations_match_a_large_linear_campaign(preset, speed, band, dt, runs):
    imp = tillvib.Implement.preset(preset)
    field = tillvib.Field.iso8608("C", band=band)
    sigma = imp.variance(speed, field).depth_rms
    # a tolerance the depth leaves a few per cent of the time, so that the fraction is
    # measured, not just bounded
    tol = 1.6 * sigma
    sim = _core.Simulation(imp, field, speed, 30.0, model="linear", dt=dt, tolerance=tol)
    exp = sim.control_expectations()
    stats = sim.batch(20261218, list(range(runs))).statistics
    ms = np.asarray(stats["rms_depth_deviation"]) ** 2
    mean, z = _z(ms, exp.mean_square)
    assert abs(z) < 3, f"mean square {mean:.6e} vs exact {exp.mean_square:.6e}: z = {z:.2f}"
    se_rel = ms.std(ddof=1) / np.sqrt(ms.size) / exp.mean_square
    print(f"{preset} {speed} {band} dt={sim.dt}: mean-square z = {z:+.2f}, se = {se_rel:.2%}")
    assert se_rel < 2.5e-3  # the campaign is large enough to see a 0.5 % bias
    ex = np.asarray(stats["exceedance_fraction"])
    mean, z = _z(ex, exp.exceedance_fraction)
    assert abs(z) < 3, f"exceedance {mean:.6e} vs exact {exp.exceedance_fraction:.6e}: z = {z:.2f}"
    lf = np.asarray(stats["liftoff_fraction"])
    for r in range(2):
        want = exp.liftoff_fraction[r]
        if want < 1e-7:  # never seen in this many runs: only check none was seen often
            assert lf[:, r].mean() < 1e-5
            continue
        mean, z = _z(lf[:, r], want)
        assert abs(z) < 3, f"roller {r} lift-off {mean:.6e} vs exact {want:.6e}: z = {z:.2f}"
    # the bounds are far below what such a campaign can resolve: a hundredth of its
    # standard error (the issue asks for a tenth of the smallest half-width)
    assert exp.mean_square_bound < 1e-2 * se_rel * exp.mean_square
    assert exp.fraction_bound < 1e-4


def test_the_exact_mean_square_is_close_to_the_continuous_spectrum_variance():
    # the synthesis reproduces the target spectrum to its cell averages, the step's
    # discretisation is exact for the piecewise-linear input, and the warm-up leaves
    # a transient of e^-5: the two agree to about 1 %, not exactly
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    sim = _core.Simulation(imp, field, 3.33, 30.0, model="linear")
    exact = sim.control_expectations().mean_square
    continuous = imp.variance(3.33, field).depth
    assert exact == pytest.approx(continuous, rel=1e-2)
    assert exact != continuous


def test_the_expectations_do_not_depend_on_the_model_or_integrator_asked():
    # a nonlinear simulation's controls are the linear model at the same step
    imp = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C")
    lin = _core.Simulation(imp, field, 3.33, 30.0, model="linear", dt=2e-3)
    nl = _core.Simulation(imp, field, 3.33, 30.0, model="nonlinear", dt=2e-3)
    a, b = lin.control_expectations(), nl.control_expectations()
    assert a.mean_square == b.mean_square
    assert a.liftoff_fraction == b.liftoff_fraction


def test_a_measured_field_or_an_envelope_has_no_expectations():
    imp = tillvib.Implement.preset("row-unit")
    x = np.linspace(0.0, 200.0, 2001)
    survey = tillvib.Field.measured(x, 0.01 * np.sin(x))
    sim = _core.Simulation(imp, survey, 3.33, 10.0, model="linear")
    with pytest.raises(tillvib.ParameterError) as err:
        sim.control_expectations()
    assert err.value.parameter == "field"
    env = _core.Simulation(imp, tillvib.Field.iso8608("C"), 3.33, 10.0, roller_envelope=True)
    with pytest.raises(tillvib.ParameterError) as err:
        env.control_expectations()
    assert err.value.parameter == "roller_envelope"


def test_the_sampled_autocovariance_starts_at_the_band_variance():
    field = tillvib.Field.iso8608("C")
    r = field.sampled_autocovariance(6.7e-3, 50)
    assert r.shape == (51,)
    assert r[0] == pytest.approx(field.variance(), rel=1e-3)
    assert np.all(np.abs(r) <= r[0])
