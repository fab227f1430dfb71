"""The nonlinear equations of motion (docs/model.md §2.1–2.3) against an independent sympy
derivation: Lagrange's equations from the kinetic energy T, the potential of gravity
and of the hitch spring and preload, and the virtual work of the roller, working-body
and hitch-damper forces, all written here from the model's text. Also energy
conservation of the conservative, bilateral-contact system over 10 s."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

import tillvib

G = 9.81
PARAMS = sp.symbols("h_a l_ab phi0 m i_e e_x e_z")
OFFSETS = sp.symbols("o_x o_z")


@functools.cache
def lagrangian_model(pin: bool):
    """Lambdified M(q), the remaining terms of d/dt ∂L/∂q̇ − ∂L/∂q (velocity products,
    gravity, hitch spring/preload) and a body point's height and Jacobian."""
    t = sp.symbols("t")
    h_a, l_ab, phi0, m, i_e, e_x, e_z = PARAMS
    k_h, tau_h = sp.symbols("k_h tau_h")
    phi = sp.Function("phi")(t)
    gamma = sp.Function("gamma")(t) if pin else sp.Integer(0)
    coords = [phi, gamma] if pin else [phi]

    def position(px, pz):
        alpha = phi0 + phi
        b = sp.Matrix([-l_ab * sp.cos(alpha), h_a - l_ab * sp.sin(alpha)])
        rot = sp.Matrix([[sp.cos(gamma), -sp.sin(gamma)], [sp.sin(gamma), sp.cos(gamma)]])
        return b + rot * sp.Matrix([px, pz])

    r_e = position(e_x, e_z)
    v_e = r_e.diff(t)
    kinetic = (
        sp.Rational(1, 2) * m * (v_e.T * v_e)[0] + sp.Rational(1, 2) * i_e * gamma.diff(t) ** 2
    )
    potential = m * G * r_e[1] + sp.Rational(1, 2) * k_h * phi**2 - tau_h * phi
    lag = kinetic - potential
    eqs = [sp.diff(lag.diff(qi.diff(t)), t) - lag.diff(qi) for qi in coords]

    # plain symbols in place of q(t), q'(t), q''(t)
    n = len(coords)
    q = sp.symbols(f"q0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    qdd = sp.symbols(f"qdd0:{n}")
    subs = {}
    for i, qi in enumerate(coords):
        subs[qi.diff(t, 2)] = qdd[i]
        subs[qi.diff(t)] = qd[i]
    for i, qi in enumerate(coords):
        subs[qi] = q[i]
    eqs = [sp.expand(e.subs(subs)) for e in eqs]
    mass = sp.Matrix([[e.coeff(a) for a in qdd] for e in eqs])
    rest = sp.Matrix([e.subs({a: 0 for a in qdd}) for e in eqs])
    args = (q, qd, PARAMS, (k_h, tau_h))
    f_mass = sp.lambdify(args, mass, "numpy")
    f_rest = sp.lambdify(args, rest, "numpy")

    px, pz = OFFSETS
    r_p = position(px, pz).subs({c: q[i] for i, c in enumerate(coords)})
    jac = r_p.jacobian(q)
    f_point = sp.lambdify((q, PARAMS, OFFSETS), [r_p, jac], "numpy")
    return f_mass, f_rest, f_point


def sympy_accelerations(p: dict, q, qd, heights, rates, bilateral=False):
    """q̈ from the sympy Lagrangian with the model's external forces (docs/model.md §2.2)."""
    pin = p["hitch"] == "pin"
    n = 2 if pin else 1
    f_mass, f_rest, f_point = lagrangian_model(pin)
    q, qd = list(q[:n]), list(qd[:n])
    par = (p["h_a"], p["l_ab"], p["phi0"], p["m"], p["i_e"], *p["e"])
    mass = np.asarray(f_mass(q, qd, par, (p["k_h"], p["tau_h"])), dtype=float)
    rest = np.asarray(f_rest(q, qd, par, (p["k_h"], p["tau_h"])), dtype=float).ravel()
    force = np.zeros(n)
    force[0] -= p["c_h"] * qd[0]
    roller_force = []
    for i, roller in enumerate(p["rollers"]):
        r, jac = f_point(q, par, (roller["x"], roller["z"]))
        jac = np.asarray(jac, dtype=float)
        z = float(np.asarray(r).ravel()[1])
        z_rate = jac[1] @ np.asarray(qd)
        delta = heights[i] - (z - roller["r"])
        delta_rate = rates[i] - z_rate
        if bilateral:
            f = roller["k"] * np.sign(delta) * abs(delta) ** roller["p"] + roller["c"] * delta_rate
        elif delta > 0:
            f = max(0.0, roller["k"] * delta ** roller["p"] + roller["c"] * delta_rate)
        else:
            f = 0.0
        roller_force.append(f)
        force += jac.T @ np.array([-roller["f"] * f, f])
    r, jac = f_point(q, par, tuple(p["w"]))
    jac = np.asarray(jac, dtype=float)
    z_w = float(np.asarray(r).ravel()[1])
    r0, _ = f_point([0.0] * n, par, tuple(p["w"]))
    h_ref = -float(np.asarray(r0).ravel()[1])
    depth = heights[2] - z_w
    depth_rate = rates[2] - jac[1] @ np.asarray(qd)
    f_w = p["p_z"] + p["c3"] * (depth - h_ref) + p["k3"] * depth_rate
    force += jac.T @ np.array([-p["p_x"], f_w])
    qdd = np.linalg.solve(mass, force - rest)
    return qdd, np.array(roller_force), depth


BODY = ("m", "i_e", "l_ab", "phi0", "c3", "k3", "p_z", "p_x", "k_h", "c_h", "tau_h")
ROLLER = ("x", "z", "r", "k", "c", "f")


def perturbed(name: str, scale: dict, exponent: float) -> dict:
    """A preset with every parameter scaled by its own hypothesis-drawn factor (0.5-2:
    a different implement of the same layout; h_a only 0.8-1.25 so the drawn states
    keep the working body near the soil and the rollers within reach; roller x only
    0.7-1.4, which keeps the front roller in front in both presets)."""
    p = tillvib.Implement.preset(name).to_dict()
    for key in BODY:
        p[key] *= scale[key]
    p["h_a"] *= scale["h_a"]
    p["e"] = [p["e"][0] * scale["e.x"], p["e"][1] * scale["e.z"]]
    p["w"] = [p["w"][0] * scale["w.x"], p["w"][1] * scale["w.z"]]
    for i, roller in enumerate(p["rollers"]):
        for key in ROLLER:
            roller[key] *= scale[f"rollers.{i}.{key}"]
        roller["p"] = exponent
    return p


factor = st.floats(0.5, 2.0)
keys = [*BODY, "e.x", "e.z", "w.x", "w.z"] + [f"rollers.{i}.{k}" for i in (0, 1) for k in ROLLER]
narrow = {
    "h_a": st.floats(0.8, 1.25),
    "rollers.0.x": st.floats(0.7, 1.4),
    "rollers.1.x": st.floats(0.7, 1.4),
}
scales = st.fixed_dictionaries({k: factor for k in keys} | narrow)
small = st.floats(-0.08, 0.08)
rates = st.floats(-1.0, 1.0)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
@given(
    scale=scales,
    exponent=st.sampled_from([1.0, 1.3, 2.0]),
    q=st.tuples(small, small),
    qd=st.tuples(rates, rates),
    heights=st.tuples(small, small, small),
    soil_rates=st.tuples(rates, rates, rates),
)
def test_accelerations_match_an_independent_lagrangian(
    name, scale, exponent, q, qd, heights, soil_rates
):
    p = perturbed(name, scale, exponent)
    imp = tillvib.Implement.from_dict(p)
    p = imp.to_dict()
    n = imp.dof  # a one-coordinate implement takes φ alone (issue 22)
    got = imp.accelerations(list(q)[:n], list(qd)[:n], list(heights), list(soil_rates))
    want, want_force, want_depth = sympy_accelerations(p, q, qd, heights, soil_rates)
    # each component to rtol 1e-9: both sides are double-precision sums of a handful
    # of terms and one 2x2 solve, so they agree to round-off unless a term is wrong
    # (a 1e-6 change of the k3 or the roller-friction term fails this). A component
    # that cancels to near zero has no relative accuracy, only the round-off of the
    # solve, eps·cond(M)·max|q̈|: the drawn states reach |q̈| ≈ 1.2e3 g/l_ab (k·δ of
    # a roller over the body's inertia), with cond(M) up to ~1e2 that is ~3e-11 g/l_ab.
    # Measured over 3000 draws: absolute error ≤ 1.7e-11 g/l_ab, relative ≤ 7e-11
    # (on partly cancelled components). The floor is 3e-10 of the natural scale g/l_ab.
    floor = 3e-10 * 9.81 / p["l_ab"]
    np.testing.assert_allclose(got.qdd, want, rtol=1e-9, atol=floor)
    np.testing.assert_allclose(got.roller_force, want_force, rtol=1e-9, atol=1e-9)
    assert got.depth == pytest.approx(want_depth, rel=1e-12, abs=1e-14)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_some_drawn_states_have_a_lifted_roller(name):
    """The comparison above must cover the unilateral branch, not only contact."""
    imp = tillvib.Implement.preset(name)
    n = imp.dof
    got = imp.accelerations([-0.08, 0.05][:n], [0.0, 0.0][:n], [-0.05, -0.05, 0.0])
    want, want_force, _ = sympy_accelerations(
        imp.to_dict(), [-0.08, 0.05], [0, 0], [-0.05, -0.05, 0], [0, 0, 0]
    )
    assert 0.0 in want_force
    np.testing.assert_allclose(got.roller_force, want_force)
    np.testing.assert_allclose(got.qdd, want, rtol=1e-10)


def conservative(name: str, exponent: float) -> dict:
    p = tillvib.Implement.preset(name).to_dict()
    for roller in p["rollers"]:
        roller.update(c=0.0, f=0.0, p=exponent)
    p.update(c_h=0.0, k3=0.0, c3=0.0, p_z=0.0, p_x=0.0)
    return p


def energy(p: dict, q, qd) -> float:
    """T + V from the sympy model: V = m g Z_E + ½ k_h φ² − τ_h φ + Σ k|δ|^(p+1)/(p+1)."""
    pin = p["hitch"] == "pin"
    n = 2 if pin else 1
    f_mass, _, f_point = lagrangian_model(pin)
    par = (p["h_a"], p["l_ab"], p["phi0"], p["m"], p["i_e"], *p["e"])
    mass = np.asarray(f_mass(list(q[:n]), list(qd[:n]), par, (p["k_h"], p["tau_h"])), dtype=float)
    kinetic = 0.5 * qd[:n] @ mass @ qd[:n]
    r_e, _ = f_point(list(q[:n]), par, tuple(p["e"]))
    v = (
        p["m"] * G * float(np.asarray(r_e).ravel()[1])
        + 0.5 * p["k_h"] * q[0] ** 2
        - p["tau_h"] * q[0]
    )
    for roller in p["rollers"]:
        r, _ = f_point(list(q[:n]), par, (roller["x"], roller["z"]))
        delta = roller["r"] - float(np.asarray(r).ravel()[1])
        v += roller["k"] * abs(delta) ** (roller["p"] + 1) / (roller["p"] + 1)
    return float(kinetic + v)


@pytest.mark.parametrize(
    ("name", "exponent"), [("row-unit", 1.0), ("cultivator", 1.0), ("cultivator", 1.5)]
)
def test_energy_is_conserved_without_dissipation(name, exponent):
    from scipy.integrate import solve_ivp

    p = conservative(name, exponent)
    imp = tillvib.Implement.from_dict(p)
    n = imp.dof
    q0 = np.asarray(imp.equilibrium().q, dtype=float)

    def rhs(_t, y):
        q = np.zeros(2)
        qd = np.zeros(2)
        q[:n], qd[:n] = y[:n], y[n:]
        return np.concatenate([y[n:], imp.accelerations(q, qd, bilateral=True).qdd])

    y0 = np.concatenate([q0, np.full(n, 0.3)])
    sol = solve_ivp(
        rhs,
        (0.0, 10.0),
        y0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-13,
        t_eval=np.linspace(0, 10, 201),
    )
    assert sol.success
    pad = lambda v: np.concatenate([v, np.zeros(2 - n)])  # noqa: E731
    e = np.array([energy(p, pad(y[:n]), pad(y[n:])) for y in sol.y.T])
    # relative to the energy that is exchanged (the initial kinetic energy): stricter
    # than relative to the total, whose gravity part depends on the datum
    kinetic0 = e[0] - energy(p, pad(q0), np.zeros(2))
    assert kinetic0 > 0.1
    assert np.max(np.abs(e - e[0])) <= 1e-8 * kinetic0
