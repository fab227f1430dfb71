"""The engine against independent references: scipy's exact linear simulation, the
linear frequency response, the linear model at small amplitude, Dormand–Prince, and
the observed order of RK4 (issue 5's "tests that must hold")."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import signal

import tillvib as tv

SPEED = 3.0


@pytest.fixture(scope="module")
def row_unit():
    return tv.Implement.preset("row-unit")


@pytest.fixture(scope="module")
def cultivator():
    return tv.Implement.preset("cultivator")


def point_inputs(implement, heights, dx, dt, n_steps):
    """Heights under O, O1, W at the step times: the profile starts under the rearmost
    point at t = 0 and is linear between samples (docs/model.md §2.5)."""
    off = np.asarray(implement.track_offsets())
    off = off - off.min()
    t = np.arange(n_steps + 1) * dt
    x = np.arange(heights.size) * dx
    u = np.stack([np.interp(SPEED * t + o, x, heights) for o in off], axis=1)
    return t, u


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_linear_engine_matches_scipy_lsim(name):
    """x' = A x + E u + F u̇ with u linear between step times; z = x − F u removes u̇:
    z' = A z + (A F + E) u, x = z + F u, which lsim's first-order hold solves exactly."""
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608("C")
    dt, duration = 1e-3, 3.0
    tr = tv.simulate(imp, field, SPEED, duration, dt=dt, model="linear", seed=4, run=2, warmup=0.5)
    lin = imp.linearize()
    n = lin.dof
    a = lin.state_matrix()
    minv = np.linalg.inv(lin.m)
    e = np.vstack([np.zeros((n, 3)), minv @ lin.b])
    f = np.vstack([np.zeros((n, 3)), minv @ lin.bd])
    n_steps = round(duration / dt)
    # the same profile, regenerated on its own from (seed, run), long enough
    heights = field.sample(SPEED * (n_steps + 2) * dt + 2.0 + 25.0, SPEED * dt, seed=4, run=2)
    t, u = point_inputs(imp, heights, SPEED * dt, dt, n_steps)
    dq0 = np.linalg.solve(lin.k, lin.b @ u[0])
    x0 = np.concatenate([dq0, np.zeros(n)])
    sys = signal.StateSpace(a, a @ f + e, np.eye(2 * n), f)
    _, x, _ = signal.lsim(sys, u, t, X0=x0 - f @ u[0])
    q_star = lin.equilibrium.q
    dq = tr.q[:, :n] - q_star[:n]
    # both sides are exact for this input: only round-off separates them (measured
    # 7e-14); the issue asks for 1e-8
    for i in range(n):
        err = np.max(np.abs(dq[:, i] - x[:, i])) / np.max(np.abs(x[:, i]))
        assert err < 1e-8, (name, i, err)
        err_v = np.max(np.abs(tr.qd[:, i] - x[:, n + i])) / np.max(np.abs(x[:, n + i]))
        assert err_v < 1e-8, (name, i, err_v)
    dh = u[:, 2] - x[:, :n] @ lin.depth_q
    assert np.max(np.abs(tr.depth_deviation - dh)) < 1e-8 * np.max(np.abs(dh))


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_small_amplitude_nonlinear_rms_equals_linear(name):
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608("A")
    kw = dict(speed=SPEED, duration=12.0, dt=1e-3, seed=1, run=0)
    lin = tv.simulate(imp, field, model="linear", **kw).stats()
    non = tv.simulate(imp, field, model="nonlinear", **kw).stats()
    assert non["liftoff_fraction"].max() == 0.0
    ratio = non["rms_depth_deviation"] / lin["rms_depth_deviation"]
    assert abs(ratio - 1.0) < 0.01, ratio


@pytest.mark.parametrize(("name", "model"), [("row-unit", "nonlinear"), ("cultivator", "linear")])
@pytest.mark.parametrize("wavelength", [0.7, 2.5])
def test_sinusoidal_profile_steady_state_matches_depth_frf(name, model, wavelength):
    """A measured sine profile ξ(X) = A sin(2πX/λ): the steady-state depth deviation is
    A |H| sin(ωt + φ0 + arg H), H = depth_frf at f = V0/λ, φ0 the phase of the profile
    under the front point at t = 0 (the FRF's phase reference)."""
    imp = tv.Implement.preset(name)
    amp, spacing, duration = 1e-3, 0.002, 8.0
    x = np.arange(0.0, SPEED * duration + 5.0, spacing)
    field = tv.Field.measured(x, amp * np.sin(2 * np.pi * x / wavelength))
    tr = tv.simulate(imp, field, SPEED, duration, dt=spacing / SPEED / 2, model=model, warmup=4.0)
    steady = tr.t >= 4.0
    omega = 2 * np.pi * SPEED / wavelength
    t = tr.t[steady]
    basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)], axis=1)
    (s, c, _), *_ = np.linalg.lstsq(basis, tr.depth_deviation[steady], rcond=None)
    measured = complex(s, c)  # s sin + c cos = Im[(s + ic) e^{iωt}]
    off = np.asarray(imp.track_offsets())
    phase0 = 2 * np.pi * (off.max() - off.min()) / wavelength
    h = imp.depth_frf([SPEED / wavelength], SPEED)[0]
    expected = amp * h * np.exp(1j * phase0)
    assert abs(abs(measured) / abs(expected) - 1.0) < 0.005
    assert abs(np.angle(measured / expected)) < 0.005


def test_rk4_fine_agrees_with_dopri5_tight(row_unit):
    kw = dict(speed=SPEED, duration=1.5, dt=2.5e-4, seed=3, run=1)
    # class B: both rollers stay on the ground, the right-hand side is smooth
    field = tv.Field.iso8608("B")
    rk = tv.simulate(row_unit, field, method="rk4", **kw)
    dp = tv.simulate(row_unit, field, method="dopri5", rtol=1e-10, **kw)
    assert rk.in_contact.all()
    scale = np.max(np.abs(dp.depth_deviation))
    # RK4's global error at dt = 0.25 ms is ~1e-10 of the amplitude (fourth order on the
    # smooth first-order-hold input); 1e-8 leaves margin without hiding an O(dt²) bug
    assert np.max(np.abs(rk.depth_deviation - dp.depth_deviation)) < 1e-8 * scale
    # class C lifts the rear roller: at each contact kink RK4 drops to low order, the
    # adaptive reference does not; they still agree to a few 1e-4 of the amplitude
    field = tv.Field.iso8608("C")
    rk = tv.simulate(row_unit, field, method="rk4", **kw)
    dp = tv.simulate(row_unit, field, method="dopri5", rtol=1e-10, **kw)
    assert not rk.in_contact.all()
    scale = np.max(np.abs(dp.depth_deviation))
    assert np.max(np.abs(rk.depth_deviation - dp.depth_deviation)) < 1e-3 * scale


def test_rk4_observed_order_is_four_on_a_ramp(cultivator):
    """A ramp profile is linear, so its first-order hold is exact at every step: the
    input does not change with dt and the error is RK4's alone."""
    x = np.linspace(0.0, 20.0, 201)
    field = tv.Field.measured(x, 0.02 * x)
    kw = dict(speed=SPEED, duration=0.4, warmup=0.0)
    ref = tv.simulate(cultivator, field, dt=2.5e-4, method="dopri5", rtol=1e-13, **kw)
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        tr = tv.simulate(cultivator, field, dt=dt, **kw)
        errs.append(abs(tr.q[-1, 0] - ref.q[-1, 0]))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 4.0) < 0.2), (orders, errs)


@pytest.mark.parametrize("duration", [1e7, 1e30])
def test_a_run_beyond_the_step_limit_is_refused_not_allocated(row_unit, duration):
    """1e7 s at 3 m/s would be ~1e10 profile samples per lane; 1e30 s used to saturate
    the step count. Both must be refused up front, naming `duration`."""
    field = tv.Field.iso8608("C")
    with pytest.raises(tv.ParameterError, match=r"`duration` = (\S+) is invalid") as err:
        tv.simulate(row_unit, field, SPEED, duration)
    msg = str(err.value)
    given = re.search(r"`duration` = (\S+) is invalid", msg).group(1)
    assert float(given) == duration
    # the fix: the longest duration allowed at this dt, or splitting into runs
    longest = float(re.search(r"longest run at this dt is (\S+) s", msg).group(1))
    assert 0.0 < longest < duration and "split" in msg
