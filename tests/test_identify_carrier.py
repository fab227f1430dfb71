"""Identification on a carrier (issue 20): the forward models step the implement and its
vehicle together, from the combined linear system the engine assembles
(``LinearModel.carrier_system``), and recover known parameters of a carried implement
from a noisy synthetic measurement made by the engine."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lsim

import tillvib
from tillvib import ParameterError
from tillvib.design import Measurement, identify, with_params
from tillvib.design.identify import (
    engine_depth_response,
    linear_depth_response,
    reading_offsets,
    state_space,
)

TRACTOR = "row-crop-tractor"
ROW = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
CULT = tillvib.Implement.preset("cultivator", carrier=TRACTOR)
SPEED = 2.0
T = np.arange(0.0, 12.0, 0.005)


def profile(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A random class-E track from X = -3 m, longer than the tyres read."""
    dx = 0.01
    z = tillvib.Field.iso8608("E").sample(45.0, dx, seed=seed)
    return np.arange(len(z)) * dx - 3.0, np.asarray(z)


def blank(x: np.ndarray, z: np.ndarray) -> dict:
    return dict(t=T, depth_deviation=T * 0, speed=SPEED, x=x, z=z)


def test_the_binding_gives_the_engine_system_and_none_without_a_carrier():
    assert tillvib.Implement.preset("row-unit").linearize().carrier_system() is None
    lin = ROW.linearize()
    m, c, k, b, bd, depth, roller = lin.carrier_system()
    n = lin.dof + 2
    assert m.shape == c.shape == k.shape == (n, n)
    assert b.shape == bd.shape == (n, 5) and depth.shape == (n,) and roller.shape == (2, n)
    # the implement's own block is its linear model; the vehicle's rows do not feel it
    # (one-way coupling) and take only the tyres' inputs
    d = lin.dof
    np.testing.assert_array_equal(m[:d, :d], lin.m)
    np.testing.assert_array_equal(k[:d, :d], lin.k)
    np.testing.assert_array_equal(b[:d, :3], lin.b)
    assert not np.any(k[d:, :d]) and not np.any(b[d:, :3]) and not np.any(b[:d, 3:])
    np.testing.assert_array_equal(depth[:d], lin.depth_q)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_carried_filter_equals_the_engine_linear_run(name):
    """Two integrations of the combined system on one measured profile: the engine's
    exact discretisation (Rust, Van Loan) and scipy's first-order-hold filter here."""
    imp = tillvib.Implement.preset(name, carrier=TRACTOR)
    # the survey on the engine's own grid (spacing V dt from the rearmost point): the
    # tyres read between its samples, and both interpolate the same samples linearly
    # (off it, the engine's resampling adds its interpolation error, 2e-4 of the largest)
    dx = SPEED * (T[1] - T[0])
    x = min(reading_offsets(imp)) + dx * np.arange(4600)
    z = tillvib.Field.iso8608("E").sample(46.0, dx, seed=3)[: x.size]
    m = blank(x, np.asarray(z))
    a = engine_depth_response(imp, m)
    b = linear_depth_response(imp, m)
    assert np.max(np.abs(b)) > 1e-3  # a real response (class E: mm)
    assert np.max(np.abs(a - b)) < 1e-10 * np.max(np.abs(b))
    # and the carrier matters: without it the same run differs by far more than that
    fixed = linear_depth_response(tillvib.Implement.preset(name), m)
    assert np.max(np.abs(fixed - b)) > 1e-2 * np.max(np.abs(b))


def test_carried_filter_equals_lsim_of_the_state_space():
    m = blank(*profile())
    a = linear_depth_response(CULT, m)
    b = linear_depth_response(CULT, m, exact_loop=True)
    assert np.max(np.abs(a - b)) < 1e-10 * np.max(np.abs(b))


@pytest.mark.parametrize("imp", [ROW, CULT], ids=["row-unit", "cultivator"])
def test_carried_forward_model_settles_to_the_carrier_frf(imp):
    """Against the frequency domain (``depth_frf`` on the carrier, CarrierLinear::response,
    another code path): under a sine profile the steady state is |H| sin(ωt + arg H)."""
    n = 0.45  # cycles/m
    x = np.linspace(-3.0, 70.0, 36501)
    z = 0.01 * np.sin(2 * np.pi * n * x)
    t = np.arange(0.0, 30.0, 0.005)
    y = linear_depth_response(imp, dict(t=t, depth_deviation=t * 0, speed=SPEED, x=x, z=z))
    late = t > 24.0  # the vehicle's slowest mode has decayed (its warm-up is 6.5 s)
    x_front = max(reading_offsets(imp))  # H is referred to the front tyre
    assert x_front == imp.tyre_offsets()[0]
    h = imp.depth_frf(np.array([SPEED * n]), SPEED)[0]
    expected = 0.01 * np.imag(h * np.exp(2j * np.pi * n * (SPEED * t[late] + x_front)))
    omega_dt = 2 * np.pi * SPEED * n * (t[1] - t[0])
    # first-order hold of a sine: an error of at most (omega dt)^2 / 8 of the amplitude
    assert np.max(np.abs(y[late] - expected)) < omega_dt**2 / 2 * 0.01 * abs(h)


def test_state_space_of_the_combined_system_by_lsim():
    """The carried state space stepped by lsim from the engine's start (its static
    deflection K⁻¹ B u(0)) equals the forward model: the state (s, ṡ − M⁻¹B_d u)."""
    x, z = profile()
    lin = CULT.linearize()
    a, b, c, d, minv_bd = state_space(lin)
    assert a.shape == (2 * (lin.dof + 2),) * 2 and b.shape[1] == d.shape[1] == 5
    offsets = reading_offsets(CULT)
    u = np.stack([np.interp(SPEED * T + o, x, z) for o in offsets], axis=1)
    _, _, k, bu, _, _, _ = lin.carrier_system()
    s0 = np.linalg.solve(k, bu @ u[0])
    _, y, _ = lsim((a, b, c, d), u, T, X0=np.concatenate([s0, -minv_bd @ u[0]]), interp=True)
    ours = linear_depth_response(CULT, blank(x, z))
    assert np.max(np.abs(y - ours)) < 1e-10 * np.max(np.abs(ours))


TRUTH = {"rollers.0.k": 60000.0, "c3": 20000.0, "carrier.k_r": 9.0e5}


@pytest.mark.parametrize("forward", ["filter", "engine"])
def test_recovers_a_carried_implement_from_an_engine_measurement(forward):
    """The measurement is the engine's linear run of the truth (on the carrier) plus
    white noise; the fit starts 30 % off and lands within the 95 % intervals."""
    truth = with_params(ROW, TRUTH)
    x, z = profile()
    clean = engine_depth_response(truth, blank(x, z))
    noise = 3e-4
    rng = np.random.default_rng(11)
    m = dict(blank(x, z), depth_deviation=clean + rng.normal(0.0, noise, T.size))
    start = with_params(ROW, {p: 1.3 * v for p, v in TRUTH.items()})
    r = identify(start, m, list(TRUTH), forward=forward)
    for p, v in TRUTH.items():
        assert abs(r.estimate[p] - v) < 1.96 * r.standard_error[p], (p, r.estimate[p], v)
        assert r.standard_error[p] < 0.1 * v, p  # the data pin each one down
    assert r.residual_rms == pytest.approx(noise, rel=0.05)
    assert r.implement.carrier is not None
    assert r.implement.carrier["k_r"] == pytest.approx(r.estimate["carrier.k_r"])


def test_heights_per_reading_point_on_a_carrier():
    x, z = profile()
    m = blank(x, z)
    m["depth_deviation"] = linear_depth_response(with_params(ROW, {"c3": 18000.0}), m)
    offsets = reading_offsets(ROW)
    assert offsets.size == 5
    heights = np.stack([np.interp(SPEED * T + o, x, z) for o in offsets], axis=1)
    dh = m["depth_deviation"]
    by_heights = Measurement(t=T, depth_deviation=dh, speed=SPEED, heights=heights)
    np.testing.assert_allclose(
        linear_depth_response(ROW, by_heights), linear_depth_response(ROW, m), rtol=0, atol=1e-15
    )
    a = identify(ROW, m, ["c3"], forward="filter")
    b = identify(ROW, by_heights, ["c3"])
    assert a.estimate["c3"] == pytest.approx(b.estimate["c3"], rel=1e-9)
    assert a.estimate["c3"] == pytest.approx(18000.0, rel=1e-6)
    # three columns are the implement's points only: refused on a carrier, naming them
    short = Measurement(t=T, depth_deviation=dh, speed=SPEED, heights=heights[:, :3])
    with pytest.raises(ParameterError, match="front and rear tyres") as err:
        linear_depth_response(ROW, short)
    assert err.value.parameter == "measurement.heights"
    fixed = tillvib.Implement.preset("row-unit")
    with pytest.raises(ParameterError, match="no carrier") as err:
        linear_depth_response(fixed, by_heights)
    assert err.value.parameter == "measurement.heights"


def test_the_profile_must_reach_the_tyres():
    x, z = profile()
    reach = SPEED * T[-1] + ROW.tyre_offsets()[0]
    keep = x < reach - 0.5  # covers the implement's points, not the front tyre's
    assert x[keep][-1] > SPEED * T[-1] + max(ROW.track_offsets())
    with pytest.raises(ParameterError, match="extend the profile"):
        linear_depth_response(ROW, blank(x[keep], z[keep]))


def test_standard_errors_on_a_carrier_are_calibrated():
    """Over independent noise draws (estimate − truth)/SE is ~N(0, 1): the reported
    intervals of a carried fit mean what they say (the filter, for speed)."""
    params = ["rollers.1.k", "carrier.c_r"]
    truth = {p: tillvib.design.get_param(CULT, p) for p in params}
    start = with_params(CULT, {p: 0.8 * v for p, v in truth.items()})
    x, z = profile()
    clean = engine_depth_response(CULT, blank(x, z))
    z_scores = []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        m = dict(blank(x, z), depth_deviation=clean + rng.normal(0.0, 2e-3, T.size))
        r = identify(start, m, params, forward="filter")
        z_scores += [(r.estimate[p] - truth[p]) / r.standard_error[p] for p in params]
    z_scores = np.asarray(z_scores)
    # 24 draws: the sample RMS of N(0, 1) lies in [0.6, 1.4] with probability > 0.99
    assert 0.6 < np.sqrt(np.mean(z_scores**2)) < 1.4
    assert np.mean(np.abs(z_scores) < 1.96) > 0.8
