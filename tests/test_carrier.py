"""The carrying vehicle (docs/model.md §2.11).

- The implement's equations with a prescribed moving hitch against an independent sympy
  derivation: Lagrange's equations in the ground frame with A(t) = (·, h_a + z_A(t)),
  the hitch spring on φ − θ_c, a parallelogram body's pitch γ = θ_c(t) (rheonomic) and
  a pin body's free γ, written here from the model's text at hypothesis-drawn states,
  soil inputs and base motions (z_A, ż_A, z̈_A, θ_c, θ̇_c, θ̈_c), 1e-9 relative.
- The vehicle's equations against a sympy Lagrangian (kinetic energy, tyre potential
  and Rayleigh dissipation).
- The low-frequency limit (a long wave moves tool and soil together), a quasi-static
  case by hand (A lowered: the tool goes deeper by k_eff/c of the drop), the vehicle's
  static geometry by hand, the analytic σ against a plain numerical integral of the
  spectrum, the user's view (presets, dicts, TOML, errors) and the engine's refusal.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import tillvib

G = 9.81
TRACTOR = "row-crop-tractor"


@functools.cache
def moving_hitch_model(pin: bool):
    """Lambdified mass matrix, remaining terms of Lagrange's equations, and a body
    point's height, Jacobian and total vertical rate, with the base motion as symbols."""
    t = sp.symbols("t")
    h_a, l_ab, phi0, m, i_e, e_x, e_z, k_h, tau_h = sp.symbols(
        "h_a l_ab phi0 m i_e e_x e_z k_h tau_h"
    )
    z_a = sp.Function("z_A")(t)
    theta = sp.Function("theta")(t)
    phi = sp.Function("phi")(t)
    gamma = sp.Function("gamma")(t) if pin else theta
    coords = [phi, gamma] if pin else [phi]

    def position(px, pz):
        alpha = phi0 + phi
        a = sp.Matrix([0, h_a + z_a])  # A's X (uniform travel) does no work and is dropped
        link = sp.Matrix([-l_ab * sp.cos(alpha), -l_ab * sp.sin(alpha)])
        rot = sp.Matrix([[sp.cos(gamma), -sp.sin(gamma)], [sp.sin(gamma), sp.cos(gamma)]])
        return a + link + rot * sp.Matrix([px, pz])

    r_e = position(e_x, e_z)
    v_e = r_e.diff(t)
    kinetic = (
        sp.Rational(1, 2) * m * (v_e.T * v_e)[0] + sp.Rational(1, 2) * i_e * gamma.diff(t) ** 2
    )
    relative = phi - theta  # the link's angle relative to the hitch frame
    potential = m * G * r_e[1] + sp.Rational(1, 2) * k_h * relative**2 - tau_h * relative
    lag = kinetic - potential
    eqs = [sp.diff(lag.diff(qi.diff(t)), t) - lag.diff(qi) for qi in coords]

    n = len(coords)
    q = sp.symbols(f"q0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    qdd = sp.symbols(f"qdd0:{n}")
    base = sp.symbols("zA zAd zAdd th thd thdd")
    subs = {}
    for i, qi in enumerate(coords):
        subs[qi.diff(t, 2)] = qdd[i]
        subs[qi.diff(t)] = qd[i]
    for fn, (_, vd, vdd) in ((z_a, base[:3]), (theta, base[3:])):
        subs[fn.diff(t, 2)] = vdd
        subs[fn.diff(t)] = vd
    late = {qi: q[i] for i, qi in enumerate(coords)} | {z_a: base[0], theta: base[3]}
    eqs = [sp.expand(e.subs(subs).subs(late)) for e in eqs]
    mass = sp.Matrix([[e.coeff(a) for a in qdd] for e in eqs])
    rest = sp.Matrix([e.subs({a: 0 for a in qdd}) for e in eqs])
    par = (h_a, l_ab, phi0, m, i_e, e_x, e_z, k_h, tau_h)
    args = (q, qd, base, par)
    f_mass = sp.lambdify(args, mass, "numpy")
    f_rest = sp.lambdify(args, rest, "numpy")

    px, pz = sp.symbols("p_x p_z")
    r_p = position(px, pz)
    rate_p = r_p.diff(t).subs(subs).subs(late)
    r_p = r_p.subs(late)
    jac = r_p.jacobian(q)
    f_point = sp.lambdify((q, qd, base, par, (px, pz)), [r_p, jac, rate_p[1]], "numpy")
    return f_mass, f_rest, f_point


def sympy_moving(p: dict, q, qd, heights, rates, base):
    """q̈, roller forces and depth from the sympy model with the external forces of
    docs/model.md §2.2, every height absolute (A at h_a + z_A)."""
    pin = p["hitch"] == "pin"
    n = 2 if pin else 1
    f_mass, f_rest, f_point = moving_hitch_model(pin)
    q, qd = list(q[:n]), list(qd[:n])
    par = (p["h_a"], p["l_ab"], p["phi0"], p["m"], p["i_e"], *p["e"], p["k_h"], p["tau_h"])
    mass = np.asarray(f_mass(q, qd, base, par), dtype=float)
    rest = np.asarray(f_rest(q, qd, base, par), dtype=float).ravel()
    force = np.zeros(n)
    force[0] -= p["c_h"] * (qd[0] - base[4])  # the hitch damper on the relative rate
    forces = []
    for i, roller in enumerate(p["rollers"]):
        r, jac, z_rate = f_point(q, qd, base, par, (roller["x"], roller["z"]))
        jac = np.asarray(jac, dtype=float)
        delta = heights[i] - (float(np.asarray(r).ravel()[1]) - roller["r"])
        delta_rate = rates[i] - float(z_rate)
        f = (
            max(0.0, roller["k"] * delta ** roller["p"] + roller["c"] * delta_rate)
            if delta > 0
            else 0.0
        )
        forces.append(f)
        force += jac.T @ np.array([-roller["f"] * f, f])
    r, jac, z_rate = f_point(q, qd, base, par, tuple(p["w"]))
    jac = np.asarray(jac, dtype=float)
    flat = tillvib.Implement.from_dict({k: v for k, v in p.items() if k != "carrier"})
    depth = heights[2] - float(np.asarray(r).ravel()[1])
    depth_rate = rates[2] - float(z_rate)
    f_w = p["p_z"] + p["c3"] * (depth - flat.set_depth) + p["k3"] * depth_rate
    force += jac.T @ np.array([-p["p_x"], f_w])
    return np.linalg.solve(mass, force - rest), np.array(forces), depth


small = st.floats(-0.06, 0.06)
rate = st.floats(-1.0, 1.0)
factor = st.floats(0.6, 1.6)
base_motion = st.tuples(
    st.floats(-0.05, 0.05),  # z_A, m
    st.floats(-0.5, 0.5),  # ż_A, m/s
    st.floats(-20.0, 20.0),  # z̈_A, m/s²
    st.floats(-0.05, 0.05),  # θ_c, rad
    st.floats(-0.5, 0.5),  # θ̇_c
    st.floats(-20.0, 20.0),  # θ̈_c
)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
@settings(deadline=None, max_examples=60)
@given(
    scale=st.fixed_dictionaries(
        {k: factor for k in ("m", "i_e", "k_h", "c_h", "tau_h", "c3", "k3", "p_x")}
    ),
    exponent=st.sampled_from([1.0, 1.5]),
    q=st.tuples(small, small),
    qd=st.tuples(rate, rate),
    heights=st.tuples(small, small, small),
    soil_rates=st.tuples(rate, rate, rate),
    base=base_motion,
)
def test_moving_hitch_matches_an_independent_lagrangian(
    name, scale, exponent, q, qd, heights, soil_rates, base
):
    p = tillvib.Implement.preset(name).to_dict()
    for key, s in scale.items():
        p[key] *= s
    for roller in p["rollers"]:
        roller["p"] = exponent
    imp = tillvib.Implement.from_dict({**p, "carrier": TRACTOR})
    # a one-coordinate implement takes φ alone (issue 22: a γ it would ignore is refused)
    n = imp.dof
    got = imp.accelerations(
        list(q)[:n], list(qd)[:n], list(heights), list(soil_rates), base=list(base)
    )
    want, want_force, want_depth = sympy_moving(p, q, qd, heights, soil_rates, base)
    # as in test_mechanism: round-off of a handful of terms and a 2x2 solve, with a floor
    # for a component that cancels (3e-10 of g/l_ab); the base's accelerations add
    # terms of the same size as the drawn contact forces
    floor = 3e-10 * G / p["l_ab"]
    np.testing.assert_allclose(got.qdd, want, rtol=1e-9, atol=floor)
    np.testing.assert_allclose(got.roller_force, want_force, rtol=1e-9, atol=1e-9)
    assert got.depth == pytest.approx(want_depth, rel=1e-12, abs=1e-14)


def test_the_moving_hitch_is_not_the_still_one():
    """The comparison above can fail: the base motion changes every output."""
    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    still = imp.accelerations([0.01], [0.1])
    moved = imp.accelerations([0.01], [0.1], base=[0.01, 0.1, 2.0, 0.01, 0.1, 2.0])
    assert abs(moved.qdd[0] - still.qdd[0]) > 1.0
    assert moved.depth == pytest.approx(still.depth - 0.01 - 0.01 * imp.to_dict()["w"][0], abs=1e-3)


@functools.cache
def vehicle_model():
    t = sp.symbols("t")
    m, i_p, a, b, k_f, c_f, k_r, c_r = sp.symbols("m i_p a b k_f c_f k_r c_r")
    xi_f, xi_r, xid_f, xid_r = sp.symbols("xi_f xi_r xid_f xid_r")
    z = sp.Function("z")(t)
    th = sp.Function("theta")(t)
    front = z + a * th  # axle heights, nose up = θ > 0 (small-angle ride kinematics)
    rear = z - b * th
    kinetic = sp.Rational(1, 2) * m * z.diff(t) ** 2 + sp.Rational(1, 2) * i_p * th.diff(t) ** 2
    potential = (
        sp.Rational(1, 2) * k_f * (front - xi_f) ** 2 + sp.Rational(1, 2) * k_r * (rear - xi_r) ** 2
    )
    dissipation = (
        sp.Rational(1, 2) * c_f * (front.diff(t) - xid_f) ** 2
        + sp.Rational(1, 2) * c_r * (rear.diff(t) - xid_r) ** 2
    )
    lag = kinetic - potential
    y, yd, ydd = sp.symbols("y0:2"), sp.symbols("yd0:2"), sp.symbols("ydd0:2")
    eqs = [
        sp.diff(lag.diff(c.diff(t)), t) - lag.diff(c) + dissipation.diff(c.diff(t)) for c in (z, th)
    ]
    subs = {z.diff(t, 2): ydd[0], th.diff(t, 2): ydd[1], z.diff(t): yd[0], th.diff(t): yd[1]}
    eqs = [e.subs(subs).subs({z: y[0], th: y[1]}) for e in eqs]
    sol = sp.solve(eqs, ydd, dict=True)[0]
    return sp.lambdify(
        (y, yd, (xi_f, xi_r), (xid_f, xid_r), (m, i_p, a, b, k_f, c_f, k_r, c_r)),
        [sol[ydd[0]], sol[ydd[1]]],
        "numpy",
    )


@settings(deadline=None, max_examples=60)
@given(
    scale=st.fixed_dictionaries(
        {k: factor for k in ("m", "i_p", "k_f", "c_f", "k_r", "c_r", "l_cg")}
    ),
    y=st.tuples(small, small),
    yd=st.tuples(rate, rate),
    heights=st.tuples(small, small),
    rates=st.tuples(rate, rate),
)
def test_vehicle_matches_an_independent_lagrangian(scale, y, yd, heights, rates):
    c = tillvib.Implement.preset("row-unit", carrier=TRACTOR).carrier
    c = {k: v * scale.get(k, 1.0) for k, v in c.items()}
    imp = tillvib.Implement.preset("row-unit", carrier=c)
    got = imp.carrier_accelerations(list(y), list(yd), list(heights), list(rates))
    a, b = c["l_cg"], c["wheelbase"] - c["l_cg"]
    par = (c["m"], c["i_p"], a, b, c["k_f"], c["c_f"], c["k_r"], c["c_r"])
    want = vehicle_model()(y, yd, heights, rates, par)
    np.testing.assert_allclose(got, np.asarray(want, dtype=float), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_long_waves_move_tool_and_soil_together(name):
    """With a carrier a very long wave lifts tyres, A, rollers and W alike: H → 0 (to
    first order in f), while without one the hitch spring and preload keep a residual."""
    on = tillvib.Implement.preset(name, carrier=TRACTOR)
    off = tillvib.Implement.preset(name)
    f = np.array([1e-5, 1e-4])
    h_on = np.abs(on.depth_frf(f, 3.0))
    h_off = np.abs(off.depth_frf(f, 3.0))
    assert h_on[1] < 1e-5 and h_on[1] / h_on[0] == pytest.approx(10.0, rel=1e-3)
    assert np.all(h_off > 100 * h_on)
    # the rollers' forces vanish at zero frequency as well
    assert np.all(np.abs(on.roller_force_frf([1e-8], 3.0)) < 1e-3)


def test_lowering_a_pushes_the_tool_deeper_by_hand():
    """Quasi-static: A held 1 mm lower (no pitch) on flat soil. For a parallelogram row
    unit without horizontal forces (f = 0, p_x = 0), the moment balance of the link
    about A gives Δh = d·k_eff/c with c = l² cos²α* Σk + k_eff, Σk = k_O + k_O1 + c3 and
    k_eff = k_h − tan α*(τ_h − k_h φ*) (docs/model.md §2.4's c): the tool goes deeper.
    The equilibrium here is solved on the nonlinear moving-hitch equations."""
    p = tillvib.Implement.preset("row-unit").to_dict()
    for roller in p["rollers"]:
        roller["f"] = 0.0
    p["p_x"] = 0.0
    imp = tillvib.Implement.from_dict({**p, "carrier": TRACTOR})
    phi_star = imp.equilibrium().q[0]
    depth_star = imp.equilibrium().working_depth
    d = 1e-4

    def accel(phi):
        return imp.accelerations([phi], [0.0], base=[-d, 0, 0, 0, 0, 0]).qdd[0]

    phi = brentq(accel, phi_star - 0.05, phi_star + 0.05, xtol=1e-15)
    got = imp.accelerations([phi], [0.0], base=[-d, 0, 0, 0, 0, 0]).depth - depth_star
    alpha = p["phi0"] + phi_star
    k_sum = p["rollers"][0]["k"] + p["rollers"][1]["k"] + p["c3"]
    k_eff = p["k_h"] - math.tan(alpha) * (p["tau_h"] - p["k_h"] * phi_star)
    c = p["l_ab"] ** 2 * math.cos(alpha) ** 2 * k_sum + k_eff
    assert got > 0
    assert got == pytest.approx(d * k_eff / c, rel=1e-3)


def test_variance_is_the_integral_of_the_spectrum_with_a_carrier():
    """The analytic σ² with a carrier (one quadrature) against a plain trapezoid sum of
    |H|² G_d over the band on a fine log grid."""
    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    field = tillvib.Field.iso8608("C", band=(0.011, 10.0))
    speed = 2.0
    n = np.geomspace(0.011, 10.0, 200_001)
    s = imp.depth_spectrum(n * speed, speed, field) * speed  # per cycles/m
    want = np.trapezoid(s * n, np.log(n))
    got = imp.variance(speed, field)
    assert got.depth == pytest.approx(want, rel=1e-6)
    assert got.depth != pytest.approx(
        tillvib.Implement.preset("row-unit").variance(speed, field).depth, rel=1e-2
    )


def test_carrier_modes_are_listed_apart():
    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    vehicle = imp.carrier_modes()
    assert len(vehicle) == 2 and all(2.0 < m.natural_frequency < 5.0 for m in vehicle)
    # the implement's own modes are those without a carrier, bit for bit
    bare = tillvib.Implement.preset("row-unit").modes()
    assert [m.natural_frequency for m in imp.modes()] == [m.natural_frequency for m in bare]
    assert tillvib.Implement.preset("row-unit").carrier_modes() == []


def test_dict_round_trip_and_presets():
    imp = tillvib.Implement.preset("cultivator", carrier=TRACTOR)
    d = imp.to_dict()
    assert set(d["carrier"]) == set(tillvib._core.CARRIER_PARAMETERS)
    again = tillvib.Implement.from_dict(d)
    assert again.to_dict() == d
    import pickle

    assert pickle.loads(pickle.dumps(imp)).to_dict() == d
    assert "carrier" not in tillvib.Implement.preset("cultivator").to_dict()
    changed = tillvib.Implement.preset("row-unit", carrier={"preset": TRACTOR, "k_r": 5e5})
    assert changed.carrier["k_r"] == 5e5 and changed.carrier["k_f"] == d["carrier"]["k_f"]
    assert tillvib.Implement.preset("row-unit", carrier=None).carrier is None


@pytest.mark.parametrize(
    ("carrier", "parameter"),
    [
        ({"preset": TRACTOR, "k_f": -1.0}, "carrier.k_f"),
        ({"preset": TRACTOR, "l_cg": 9.0}, "carrier.l_cg"),
        ({"preset": TRACTOR, "mass": 1.0}, "carrier.mass"),
        ({"m": 1.0}, "carrier.i_p"),
        ("combine", "carrier"),
        (3.0, "carrier"),
    ],
)
def test_carrier_errors_name_the_parameter(carrier, parameter):
    with pytest.raises(tillvib.ParameterError) as info:
        tillvib.Implement.preset("row-unit", carrier=carrier)
    assert info.value.parameter == parameter
    assert info.value.fix


def test_toml_carrier_table(tmp_path):
    from tillvib.config import parse_campaign

    camp = parse_campaign(
        '[implement]\npreset = "row-unit"\n[carrier]\npreset = "row-crop-tractor"\nk_r = 8e5\n'
        '[campaign]\nmodel = "linear"\n'
    )
    assert camp.implement.carrier["k_r"] == 8e5
    with pytest.raises(tillvib.ParameterError) as info:
        parse_campaign('[carrier]\npreset = "row-crop-tractor"\nk_r = -1\n')
    assert info.value.parameter == "carrier.k_r" and info.value.line == 3
    with pytest.raises(tillvib.ParameterError) as info:
        parse_campaign("[carrier]\nwheel_base = 2.0\n")
    assert info.value.parameter == "carrier.wheel_base"
    # an implement file keeps its carrier: to_toml, from_toml
    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    imp.to_toml(tmp_path / "unit.toml")
    assert tillvib.Implement.from_toml(tmp_path / "unit.toml").to_dict() == imp.to_dict()


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_rk4_fine_agrees_with_dopri5_tight_on_a_carrier(name):
    """The two nonlinear integrators of the moving-hitch system, as without a carrier
    (test_engine): on class A (smooth, the rollers in contact) RK4 at 0.25 ms within
    1e-8 of the amplitude of Dormand–Prince at rtol 1e-10."""
    imp = tillvib.Implement.preset(name, carrier=TRACTOR)
    kw = dict(speed=3.0, duration=1.5, dt=2.5e-4, seed=3, run=1, warmup=0.5)
    rk = tillvib.simulate(imp, "A", method="rk4", **kw)
    dp = tillvib.simulate(imp, "A", method="dopri5", rtol=1e-10, **kw)
    assert rk.in_contact.all()
    scale = np.max(np.abs(dp.depth_deviation))
    assert np.max(np.abs(rk.depth_deviation - dp.depth_deviation)) < 1e-8 * scale


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_small_amplitude_nonlinear_rms_on_a_carrier_equals_linear(name):
    """RK4 on the moving-hitch equations and the exact linear discretisation of
    implement and vehicle, over the same class-A run (no lift-off): the same RMS to 1 %
    (as without a carrier, test_engine)."""
    imp = tillvib.Implement.preset(name, carrier=TRACTOR)
    kw = dict(speed=3.0, duration=20.0, dt=1e-3, seed=1, run=0)
    lin = tillvib.simulate(imp, "A", model="linear", **kw).stats()
    non = tillvib.simulate(imp, "A", model="nonlinear", **kw).stats()
    assert non["liftoff_fraction"].max() == 0.0
    ratio = non["rms_depth_deviation"] / lin["rms_depth_deviation"]
    assert abs(ratio - 1.0) < 0.01, ratio
    bare = tillvib.simulate(tillvib.Implement.preset(name), "A", model="nonlinear", **kw).stats()
    assert bare["rms_depth_deviation"] != non["rms_depth_deviation"]


@pytest.mark.parametrize(("name", "model"), [("row-unit", "nonlinear"), ("cultivator", "linear")])
@pytest.mark.parametrize("wavelength", [0.7, 6.0])
def test_sine_profile_on_a_carrier_matches_depth_frf(name, model, wavelength):
    """A measured sine ξ(X) = A sin(2πX/λ) under implement and tyres: the steady-state
    depth deviation is A |H| sin(ωt + φ0 + arg H) with H the depth_frf on the carrier and
    φ0 the profile's phase under the front tyre at t = 0 (the profile starts under the
    implement's rearmost point; the FRF is referred to the front tyre)."""
    imp = tillvib.Implement.preset(name, carrier=TRACTOR)
    speed, amp, spacing, duration, settle = 3.0, 1e-3, 0.002, 14.0, 8.0
    x = np.arange(0.0, speed * duration + 10.0, spacing)
    field = tillvib.Field.measured(x, amp * np.sin(2 * np.pi * x / wavelength))
    dt = spacing / speed / 2
    tr = tillvib.simulate(imp, field, speed, duration, dt=dt, model=model, warmup=settle)
    steady = tr.t >= settle
    omega = 2 * np.pi * speed / wavelength
    t = tr.t[steady]
    basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)], axis=1)
    (s, c, _), *_ = np.linalg.lstsq(basis, tr.depth_deviation[steady], rcond=None)
    measured = complex(s, c)
    front = imp.tyre_offsets()[0]
    phase0 = 2 * np.pi * (front - min(imp.track_offsets())) / wavelength
    h = imp.depth_frf([speed / wavelength], speed)[0]
    expected = amp * h * np.exp(1j * phase0)
    assert abs(abs(measured) / abs(expected) - 1.0) < 0.01, (measured, expected)
    assert abs(np.angle(measured / expected)) < 0.01


@pytest.mark.parametrize("preset", ["row-unit", "cultivator"])
@pytest.mark.parametrize("speed", [2.0, 12 / 3.6])
def test_linear_campaign_on_a_carrier_matches_the_analytic_sigma(preset, speed):
    """The engine's exact linear discretisation of implement and vehicle together
    against the analytic σ of the linear model on its carrier (one quadrature), within
    three standard errors of the campaign's RMS (runs as the independent units)."""
    from tillvib import campaign_stats
    from tillvib.montecarlo import monte_carlo

    implement = tillvib.Implement.preset(preset, carrier=TRACTOR)
    field = tillvib.Field.iso8608("C")
    r = monte_carlo(implement, field, speed, 20.0, 48, seed=11, model="linear", progress=False)
    rms = campaign_stats.rms_interval(r.table["rms_depth_deviation"])
    sigma = r.analytic_sigma()
    assert abs(rms.estimate - sigma) <= 3 * rms.stderr, (rms, sigma)
    # and the carrier's σ is not the implement's alone by more than this campaign's error
    bare = tillvib.Implement.preset(preset).depth_rms(speed, field)
    assert sigma != bare
    # the warm-up covers the vehicle's slowly decaying modes (5 time constants)
    slowest = min(-m.eigenvalue.real for m in implement.carrier_modes())
    assert r.warmup >= 5 / slowest - r.dt


@pytest.mark.parametrize("model", ["linear", "nonlinear"])
def test_runs_on_a_carrier_are_reproducible_in_any_grouping(model):
    from campaign_checks import assert_identical
    from tillvib.montecarlo import monte_carlo

    implement = tillvib.Implement.preset("cultivator", carrier=TRACTOR)
    args = (implement, "C", 3.0, 10.0, 10)
    a = monte_carlo(*args, seed=4, model=model, progress=False, shard_size=3)
    b = monte_carlo(*args, seed=4, model=model, progress=False, shard_size=10)
    assert_identical(a, b)
    if model == "nonlinear":  # control statistics on the carrier's linear run (issue 20)
        assert a.summary()["control_variates"]["enabled"] is True
        return
    one = tillvib.simulate(implement, "C", 3.0, 10.0, seed=4, run=7, model="linear")
    assert one.stats()["rms_depth_deviation"] == a.table["rms_depth_deviation"][7]
    # the tyres read the track ahead: another carrier gives another run
    other = tillvib.Implement.preset("cultivator", carrier={"preset": TRACTOR, "k_r": 4e5})
    two = tillvib.simulate(other, "C", 3.0, 10.0, seed=4, run=7, model="linear")
    assert two.stats()["rms_depth_deviation"] != one.stats()["rms_depth_deviation"]


def test_design_paths_reach_the_carrier():
    from tillvib.design.paths import numeric_paths, parameter_unit, with_params

    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    assert "carrier.k_f" in numeric_paths(imp)
    assert parameter_unit("carrier.k_f") == "N/m"
    assert with_params(imp, {"carrier.l_ra": 1.5}).carrier["l_ra"] == 1.5


def _jacobian(fn, x0, h):
    """Central differences of a vector function."""
    x0 = np.asarray(x0, dtype=float)
    cols = []
    for j in range(x0.size):
        step = np.zeros_like(x0)
        step[j] = h
        cols.append((np.asarray(fn(x0 + step)) - np.asarray(fn(x0 - step))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_depth_frf_with_a_carrier_from_finite_differences(name):
    """H(ω) assembled here from central differences of the nonlinear moving-hitch and
    vehicle equations (not the core's linear matrices), the geometry of docs/model.md
    §2.11 (lever b + l_ra, tyres at l_ra and l_ra + wheelbase) and the delays behind
    the front tyre, against Implement.depth_frf."""
    imp = tillvib.Implement.preset(name, carrier=TRACTOR)
    c = imp.carrier
    n = imp.dof
    q0 = np.asarray(imp.equilibrium().q[:n], dtype=float)
    zero3 = [0.0] * 3

    def implement(x):  # x = (q, qd, heights, rates, base)
        q, qd = x[:n], x[n : 2 * n]
        h, r, b = x[2 * n : 2 * n + 3], x[2 * n + 3 : 2 * n + 6], x[2 * n + 6 :]
        e = imp.accelerations(list(q), list(qd), list(h), list(r), base=list(b))
        return [*e.qdd[:n], e.depth]

    x0 = np.concatenate([q0, np.zeros(n), zero3, zero3, np.zeros(6)])
    jac = _jacobian(implement, x0, 1e-7)
    acc, depth = jac[:n], jac[n]
    a_q, a_qd = acc[:, :n], acc[:, n : 2 * n]
    a_h, a_r, a_b = acc[:, 2 * n : 2 * n + 3], acc[:, 2 * n + 3 : 2 * n + 6], acc[:, 2 * n + 6 :]
    d_q, d_h, d_b = depth[:n], depth[2 * n : 2 * n + 3], depth[2 * n + 6 :]

    def vehicle(x):
        return imp.carrier_accelerations(list(x[:2]), list(x[2:4]), list(x[4:6]), list(x[6:]))

    vj = _jacobian(vehicle, np.zeros(8), 1e-6)
    lever = c["wheelbase"] - c["l_cg"] + c["l_ra"]
    x_front = c["l_ra"] + c["wheelbase"]
    x_points = np.array([*imp.track_offsets(), x_front, c["l_ra"]])
    speed = 2.5
    tau = (x_front - x_points) / speed
    np.testing.assert_allclose(imp.track_delays(speed), tau[:3], rtol=1e-12)
    freqs = np.array([0.3, 1.0, 2.4, 3.3, 6.0, 11.0])
    got = imp.depth_frf(freqs, speed)
    for f, h in zip(freqs, got, strict=True):
        w = 2 * np.pi * f
        u = np.exp(-1j * w * tau)
        y = np.linalg.solve(
            -(w**2) * np.eye(2) - 1j * w * vj[:, 2:4] - vj[:, :2],
            (vj[:, 4:6] + 1j * w * vj[:, 6:]) @ u[3:],
        )
        base = np.array([y[0] - lever * y[1], y[1]])
        drive = np.concatenate([base, 1j * w * base, -(w**2) * base])  # z, ż, z̈, θ, θ̇, θ̈
        drive = drive[[0, 2, 4, 1, 3, 5]]
        dq = np.linalg.solve(
            -(w**2) * np.eye(n) - 1j * w * a_qd - a_q,
            (a_h + 1j * w * a_r) @ u[:3] + a_b @ drive,
        )
        want = d_h @ u[:3] + d_q @ dq + d_b[[0, 3]] @ base
        assert abs(h - want) <= 1e-6 * abs(want), (f, h, want)


def test_variance_split_sums_to_the_total():
    field = tillvib.Field.iso8608("C", band=(0.011, 10.0))
    on = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    split = on.variance_split(12 / 3.6, field)
    assert split.total == on.variance(12 / 3.6, field).depth
    assert split.surface == tillvib.Implement.preset("row-unit").variance(12 / 3.6, field).depth
    assert split.surface + split.vehicle == pytest.approx(split.total, rel=1e-15)
    assert split.vehicle != 0.0
    bare = tillvib.Implement.preset("row-unit").variance_split(12 / 3.6, field)
    assert bare.vehicle == 0.0 and bare.vehicle_share == 0.0


def test_cli_sweeps_and_runs_a_carrier(tmp_path, capsys):
    from tillvib.cli import main

    study = tmp_path / "sweep.toml"
    study.write_text(
        '[implement]\npreset = "row-unit"\n[carrier]\npreset = "row-crop-tractor"\n'
        '[sweep]\nspeed_kmh = 12\n[sweep.params]\n"carrier.l_ra" = [0.8, 1.5]\n'
    )
    assert main(["sweep", str(study)]) == 0
    out = capsys.readouterr().out
    assert "carrier.l_ra" in out and "2 valid" in out
    campaign = tmp_path / "run.toml"
    campaign.write_text(
        '[carrier]\npreset = "row-crop-tractor"\n[campaign]\nruns = 4\nduration = 10.0\n'
    )
    assert main(["run", str(campaign), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "Modes of the carrier" in out and "2.450 Hz" in out
    import json

    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["carrier"]["parameters"]["k_f"] == 650e3
    assert len(report["carrier"]["modes"]) == 2


def test_sensitivity_ranks_the_carrier_parameters():
    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    result = tillvib.sensitivity(imp, "C", 12 / 3.6)
    carrier = [p for p in result.params if p.startswith("carrier.")]
    assert set(carrier) == {f"carrier.{k}" for k in tillvib._core.CARRIER_PARAMETERS}
    values = dict(zip(result.params, result.sensitivity, strict=True))
    assert values["carrier.k_f"] != 0.0


def test_the_notebook_view_shows_the_carrier_and_its_modes():
    html = tillvib.Implement.preset("row-unit", carrier=TRACTOR)._repr_html_()
    assert "Carrier modes" in html and ">wheelbase<" in html and "N/m" in html
    assert "Carrier modes" not in tillvib.Implement.preset("row-unit")._repr_html_()


def test_identification_takes_the_carrier():
    """The filter forward model steps the implement on its carrier (issue 20; the
    recovery and the cross-checks are tests/test_identify_carrier.py): not silently the
    model with A fixed."""
    from tillvib.design.identify import linear_depth_response

    imp = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    t = np.arange(0.0, 1.0, 0.01)
    x = np.linspace(-3.0, 20.0, 1000)
    m = dict(t=t, depth_deviation=0 * t, speed=2.0, x=x, z=0.01 * np.sin(x))
    carried = linear_depth_response(imp, m)
    fixed = linear_depth_response(tillvib.Implement.preset("row-unit"), m)
    assert np.max(np.abs(carried - fixed)) > 1e-2 * np.max(np.abs(fixed))


def test_the_moving_hitch_takes_the_speed_dependent_soil_force():
    """With a soil_force (docs/model.md §2.12) the moving-hitch equations at a still base
    are the implement's own, and the linear model on the carrier is still the long-wave
    follower (its soil stiffness dD/dh moves with the base like every contact)."""
    params = tillvib.Implement.preset("row-unit").to_dict()
    params.update(
        p_x=0.0,
        p_z=0.0,
        carrier=TRACTOR,
        soil_force={
            "a": 20.0,
            "b": 3.0,
            "c": 0.3,
            "texture_factor": 1.0,
            "width": 1.0,
            "per_depth": True,
            "vertical_ratio": 1.4,
        },
    )
    imp = tillvib.Implement.from_dict(params).at_speed(12 / 3.6)
    assert imp.carrier is not None
    q = list(imp.equilibrium().q[:1])
    a = imp.accelerations([q[0] + 0.01], [0.1], [0.01, 0.0, -0.01], [0.1, 0.0, 0.2])
    b = imp.accelerations([q[0] + 0.01], [0.1], [0.01, 0.0, -0.01], [0.1, 0.0, 0.2], base=[0.0] * 6)
    assert b.qdd[0] == pytest.approx(a.qdd[0], rel=1e-12)
    assert b.depth == a.depth
    assert abs(imp.depth_frf([1e-5], 12 / 3.6)[0]) < 1e-6
    bare = tillvib.Implement.from_dict({k: v for k, v in params.items() if k != "carrier"})
    assert imp.variance(12 / 3.6, "C").depth != bare.variance(12 / 3.6, "C").depth


def test_the_three_way_split_with_a_carrier_and_soil_variability():
    """Surface (A fixed), carrier and soil add to the total; the soil's part is the same
    with and without the carrier (the vehicle does not feel the soil factor), and the
    carrier's part is what it adds over uniform soil."""
    soil = tillvib.SoilVariability(0.3, 5.0)
    field = tillvib.Field.iso8608("C", soil=soil)
    uniform = tillvib.Field.iso8608("C")
    v = 12 / 3.6
    on = tillvib.Implement.preset("row-unit", carrier=TRACTOR)
    bare = tillvib.Implement.preset("row-unit")
    split = on.variance_split(v, field)
    assert split.total == on.variance(v, field).depth
    assert split.surface + split.vehicle + split.soil == pytest.approx(split.total, rel=1e-12)
    assert split.soil == pytest.approx(bare.soil_variance(v, field).depth, rel=1e-9)
    assert split.soil == pytest.approx(on.soil_variance(v, field).depth, rel=1e-12)
    assert split.surface == pytest.approx(bare.variance(v, uniform).depth, rel=1e-9)
    want = on.variance(v, uniform).depth - bare.variance(v, uniform).depth
    assert split.vehicle == pytest.approx(want, rel=1e-6)
    assert 0 < split.soil_share < 1 and split.surface_share > 0.3
    # a campaign on a carrier over varying soil runs (issue 20); its soil changes it
    for model in ["linear", "nonlinear"]:
        r = tillvib.monte_carlo(on, field, v, 10.0, runs=2, model=model, progress=False)
        plain = tillvib.monte_carlo(on, uniform, v, 10.0, runs=2, model=model, progress=False)
        rms = np.asarray(r.table["rms_depth_deviation"])
        assert np.all(np.isfinite(rms)) and np.all(rms > 0)
        assert not np.array_equal(rms, np.asarray(plain.table["rms_depth_deviation"]))
