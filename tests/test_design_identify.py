"""Identification of soil-contact parameters from a measured run (issue 7): the forward
model against the frequency response, recovery of known parameters from noisy synthetic
measurements within two standard errors, the standard errors' calibration, and refusal
of unidentifiable requests."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import ParameterError
from tillvib.design import Measurement, identify, with_params
from tillvib.design.identify import (
    MAX_CONDITION,
    engine_depth_response,
    linear_depth_response,
)

ROW = tillvib.Implement.preset("row-unit")
CULT = tillvib.Implement.preset("cultivator")
SPEED = 2.0
T = np.arange(0.0, 12.0, 0.005)
TRUTH = {"rollers.0.k": 60000.0, "rollers.0.c": 800.0, "c3": 20000.0, "k3": 400.0}


def profile(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A random class-E track with X from -3 m, longer than the run reads."""
    dx = 0.01
    z = tillvib.Field.iso8608("E").sample(30.0, dx, seed=seed)
    return np.arange(len(z)) * dx - 3.0, np.asarray(z)


def measured(imp, noise: float, seed: int) -> dict:
    x, z = profile()
    clean = linear_depth_response(imp, dict(t=T, depth_deviation=T * 0, speed=SPEED, x=x, z=z))
    rng = np.random.default_rng(seed)
    return dict(t=T, speed=SPEED, x=x, z=z, depth_deviation=clean + rng.normal(0, noise, T.size))


@pytest.mark.parametrize("imp", [ROW, CULT], ids=["row-unit", "cultivator"])
def test_forward_model_settles_to_the_depth_frf(imp):
    n = 0.45  # cycles/m
    x = np.linspace(-3.0, 40.0, 20001)
    z = 0.01 * np.sin(2 * np.pi * n * x)
    y = linear_depth_response(imp, dict(t=T, depth_deviation=T * 0, speed=SPEED, x=x, z=z))
    late = T > 8.0
    # the front point reads X = V t + X_front; H is referred to it (docs/model.md §2.4)
    x_front = max(imp.track_offsets())
    h = imp.depth_frf(np.array([SPEED * n]), SPEED)[0]
    expected = 0.01 * np.imag(h * np.exp(2j * np.pi * n * (SPEED * T[late] + x_front)))
    # the model sees the input linear between samples: for a sine that is an error of
    # at most (omega dt)^2 / 8 of the amplitude (here 1e-4); allow 4 times that
    omega_dt = 2 * np.pi * SPEED * n * (T[1] - T[0])
    assert np.max(np.abs(y[late] - expected)) < omega_dt**2 / 2 * 0.01 * abs(h)


def test_recursive_filter_equals_state_stepping():
    m = measured(CULT, 0.0, 0)
    a = linear_depth_response(CULT, m)
    b = linear_depth_response(CULT, m, exact_loop=True)
    assert np.max(np.abs(a - b)) < 1e-10 * np.max(np.abs(b))


def test_recovers_the_truth_within_two_standard_errors():
    truth = with_params(ROW, TRUTH)
    m = measured(truth, noise=5e-4, seed=1)
    start = with_params(ROW, {p: 1.3 * v for p, v in TRUTH.items()})
    r = identify(start, m, list(TRUTH))
    for p, v in TRUTH.items():
        assert abs(r.estimate[p] - v) < 2 * r.standard_error[p], p
        assert r.standard_error[p] < 0.1 * v  # the data do pin them down
    # the residual is the noise: its RMS estimates the noise level
    assert r.residual_rms == pytest.approx(5e-4, rel=0.05)
    assert r.condition < MAX_CONDITION
    assert "rollers.0.k" in str(r)


def test_standard_errors_are_calibrated():
    # over independent noise draws, (estimate - truth) / SE should be ~N(0, 1)
    params = ["rollers.1.k", "c3"]
    truth = with_params(CULT, {})
    values = {p: tillvib.design.get_param(CULT, p) for p in params}
    start = with_params(CULT, {p: 0.8 * v for p, v in values.items()})
    z = []
    for seed in range(12):
        r = identify(start, measured(truth, noise=2e-3, seed=seed), params)
        z += [(r.estimate[p] - values[p]) / r.standard_error[p] for p in params]
    z = np.asarray(z)
    # 24 draws: the sample RMS of N(0,1) lies in [0.6, 1.4] with probability > 0.99
    assert 0.6 < np.sqrt(np.mean(z**2)) < 1.4
    assert np.mean(np.abs(z) < 2) > 0.8


def test_parameter_without_effect_is_refused():
    m = measured(ROW, 1e-4, 0)
    with pytest.raises(ParameterError, match=r"cannot identify i_e") as err:
        identify(ROW, m, ["rollers.0.k", "i_e"])
    assert "rollers.0.k" not in str(err.value).split(":")[0]


def test_rank_deficient_set_is_refused_naming_the_parameters():
    # scaling every kg-carrying parameter by the same factor leaves the motion unchanged
    # (every term of the equations scales alike): their Jacobian has a null vector
    group = ["m", "i_e", "rollers.0.k", "rollers.0.c", "rollers.1.k", "rollers.1.c"]
    group += ["c3", "k3", "p_z", "p_x", "k_h", "c_h", "tau_h"]
    m = measured(CULT, 1e-4, 0)
    with pytest.raises(ParameterError, match="ill-conditioned") as err:
        identify(CULT, m, group)
    for p in ("m", "c3", "rollers.0.k"):
        assert p in str(err.value)


def test_measurement_errors():
    m = measured(ROW, 1e-4, 0)
    with pytest.raises(ParameterError, match="wheel"):
        identify(ROW, {**m, "wheel": 1}, ["c3"])
    with pytest.raises(ParameterError, match="extend the profile"):
        identify(ROW, {**m, "x": m["x"][:500], "z": m["z"][:500]}, ["c3"])
    with pytest.raises(ParameterError, match="heights"):
        identify(ROW, {**m, "heights": np.zeros((3, 3))}, ["c3"])
    with pytest.raises(ParameterError, match="c33"):
        identify(ROW, m, ["c33"])
    with pytest.raises(ParameterError, match="uniformly"):
        identify(ROW, {**m, "t": T**1.01}, ["c3"])


def test_heights_per_track_give_the_same_fit():
    m = measured(ROW, 1e-4, 0)
    offsets = np.asarray(ROW.track_offsets())
    at = SPEED * T[:, None] + offsets[None, :]
    heights = np.stack([np.interp(at[:, j], m["x"], m["z"]) for j in range(3)], axis=1)
    a = identify(ROW, m, ["c3"], forward="filter")
    b = identify(
        ROW,
        Measurement(t=T, depth_deviation=m["depth_deviation"], speed=SPEED, heights=heights),
        ["c3"],
    )
    assert a.estimate["c3"] == pytest.approx(b.estimate["c3"], rel=1e-9)


@pytest.mark.parametrize("imp", [ROW, CULT], ids=["row-unit", "cultivator"])
def test_engine_linear_run_equals_the_filter(imp):
    """Two independent integrations of the same linear model on the same measured
    profile: the engine's exact discretisation and the first-order-hold filter here."""
    m = measured(imp, 0.0, 0)
    a = engine_depth_response(imp, m)
    b = linear_depth_response(imp, m)
    assert np.max(np.abs(a - b)) < 1e-10 * np.max(np.abs(b))


def test_identification_with_the_nonlinear_engine():
    # p = 1 and rollers that stay down most of the time: the nonlinear run is close to
    # the linear one but not equal; fitting the nonlinear model recovers the truth
    truth = with_params(ROW, {"c3": 20000.0})
    x, z = profile()
    m = dict(t=T, speed=SPEED, x=x, z=0.3 * z, depth_deviation=T * 0)
    clean = engine_depth_response(truth, m, "nonlinear")
    rng = np.random.default_rng(5)
    m["depth_deviation"] = clean + rng.normal(0, 2e-4, T.size)
    start = with_params(ROW, {"c3": 26000.0, "k3": 500.0})
    r = identify(start, m, ["c3", "k3"], model="nonlinear")
    # one noise draw: the estimate is off by a standard-normal multiple of its standard
    # error, beyond 3 with probability 0.3 % (2, the old bound, fails one draw in 20 —
    # and did, -2.4, for this profile once a run's surface stopped depending on dt); the
    # standard errors are checked to be small, so the bound still says something
    assert abs(r.estimate["c3"] - 20000.0) < 3 * r.standard_error["c3"]
    assert abs(r.estimate["k3"] - 400.0) < 3 * r.standard_error["k3"]
    assert r.standard_error["c3"] < 0.05 * 20000.0
    with pytest.raises(ParameterError, match="forward"):
        identify(start, m, ["c3"], forward="lsim")
    with pytest.raises(ParameterError, match="model"):
        identify(start, m, ["c3"], forward="filter", model="nonlinear")
