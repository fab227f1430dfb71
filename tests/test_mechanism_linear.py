"""The linear model (MODEL.md §2.4): exact linearisation against central finite
differences of the nonlinear model, hand-computable coefficients, modes, the depth
frequency response against a direct complex solve, its quasi-static limit, and the
response spectrum and variance against an independent dense quadrature."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import tillvib
from tillvib import Implement

G = 9.81


def variant(name: str, **changes) -> Implement:
    d = Implement.preset(name).to_dict()
    rollers = changes.pop("rollers", None)
    if rollers:
        for roller in d["rollers"]:
            roller.update(rollers)
    d.update(changes)
    return Implement.from_dict(d)


CASES = {
    "row-unit": lambda: Implement.preset("row-unit"),
    "cultivator": lambda: Implement.preset("cultivator"),
    "cultivator p=1.5": lambda: variant("cultivator", rollers={"p": 1.5, "k": 1.0e6}),
}


@pytest.mark.parametrize("case", CASES)
def test_linearisation_matches_central_differences(case):
    imp = CASES[case]()
    lin = imp.linearize()
    n = lin.dof
    q0 = np.zeros(2)
    q0[:n] = lin.equilibrium.q

    def acc(q=q0, qd=(0.0, 0.0), h=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0)):
        return imp.accelerations(list(q), list(qd), list(h), list(r)).qdd

    # central differences: truncation ~ eps² |q'''| and round-off ~ 1e-16 |q̈|/eps;
    # eps = 1e-6 keeps both below 1e-7 of each matrix's scale
    eps = 1e-6
    for name, matrix, width, perturb, sign in (
        ("K", lin.k, n, lambda j, s: dict(q=q0 + s * np.eye(2)[j]), -1.0),
        ("C", lin.c, n, lambda j, s: dict(qd=s * np.eye(2)[j]), -1.0),
        ("B", lin.b, 3, lambda j, s: dict(h=s * np.eye(3)[j]), 1.0),
        ("Bd", lin.bd, 3, lambda j, s: dict(r=s * np.eye(3)[j]), 1.0),
    ):
        numeric = np.column_stack(
            [
                sign * lin.m @ (acc(**perturb(j, eps)) - acc(**perturb(j, -eps))) / (2 * eps)
                for j in range(width)
            ]
        )
        np.testing.assert_allclose(
            matrix, numeric, rtol=0, atol=1e-6 * np.abs(matrix).max(), err_msg=name
        )
    # the depth and roller Jacobians, from the nonlinear working depth
    dh = [
        (
            imp.accelerations(q0 + eps * np.eye(2)[j], [0, 0]).depth
            - imp.accelerations(q0 - eps * np.eye(2)[j], [0, 0]).depth
        )
        / (2 * eps)
        for j in range(n)
    ]
    np.testing.assert_allclose(lin.depth_q, -np.asarray(dh), rtol=1e-7)


def test_parallelogram_coefficients_by_hand():
    """No horizontal forces: c = l² cos²α (Σk + c3) + k_h − tan α (τ_h − k_h φ*),
    b = l² cos²α (Σc + k3) + c_h, a = m l², and d/c = φ*."""
    imp = variant("row-unit", p_x=0.0, rollers={"f": 0.0})
    p = imp.to_dict()
    co = imp.coefficients()
    eq = imp.equilibrium()
    phi = float(eq.q[0])
    alpha = p["phi0"] + phi
    l2c2 = (p["l_ab"] * math.cos(alpha)) ** 2
    k_sum = sum(r["k"] for r in p["rollers"]) + p["c3"]
    c_sum = sum(r["c"] for r in p["rollers"]) + p["k3"]
    assert co.a == pytest.approx(p["m"] * p["l_ab"] ** 2, rel=1e-14)
    c_hand = l2c2 * k_sum + p["k_h"] - math.tan(alpha) * (p["tau_h"] - p["k_h"] * phi)
    assert co.c == pytest.approx(c_hand, rel=1e-12)
    assert co.b == pytest.approx(l2c2 * c_sum + p["c_h"], rel=1e-12)
    assert co.d / co.c == pytest.approx(phi, rel=1e-14)
    # inputs: raising a track by u pushes with l cos α k_i u against φ
    lever = -p["l_ab"] * math.cos(alpha)
    want = [lever * p["rollers"][0]["k"], lever * p["rollers"][1]["k"], lever * p["c3"]]
    np.testing.assert_allclose(co.b_u, want, rtol=1e-12)


@pytest.mark.parametrize("case", CASES)
def test_modes_are_the_state_matrix_eigenvalues(case):
    imp = CASES[case]()
    lin = imp.linearize()
    modes = imp.modes()
    lam = np.linalg.eigvals(lin.state_matrix())
    lam = np.sort_complex(lam[lam.imag >= 0])
    got = np.sort_complex(np.array([m.eigenvalue for m in modes]))
    np.testing.assert_allclose(got, lam, rtol=1e-10)
    for m in modes:
        lam_m = m.eigenvalue
        assert m.natural_frequency == pytest.approx(abs(lam_m) / (2 * math.pi), rel=1e-12)
        assert m.damping_ratio == pytest.approx(-lam_m.real / abs(lam_m), rel=1e-12)
        assert m.damped_frequency == pytest.approx(lam_m.imag / (2 * math.pi), rel=1e-12)
        residual = (lam_m**2 * lin.m + lam_m * lin.c + lin.k) @ m.shape
        assert np.abs(residual).max() <= 1e-9 * np.abs(lin.k).max()


def delays(imp: Implement, speed: float) -> np.ndarray:
    """τ_P from the reference geometry, written out from MODEL.md §2.4–2.5."""
    p = imp.to_dict()
    x_b = -p["l_ab"] * math.cos(p["phi0"])
    x = np.array([x_b + p["rollers"][0]["x"], x_b + p["rollers"][1]["x"], x_b + p["w"][0]])
    return (x.max() - x) / speed


def direct_frf(imp: Implement, freq_hz: np.ndarray, speed: float) -> np.ndarray:
    lin = imp.linearize()
    tau = delays(imp, speed)
    out = []
    for f in np.atleast_1d(freq_hz):
        w = 2 * math.pi * f
        u = np.exp(-1j * w * tau)
        dq = np.linalg.solve(lin.k - w**2 * lin.m + 1j * w * lin.c, (lin.b + 1j * w * lin.bd) @ u)
        out.append(u[2] - lin.depth_q @ dq)
    return np.array(out)


@pytest.mark.parametrize("case", CASES)
def test_frf_equals_a_direct_complex_solve(case):
    imp = CASES[case]()
    f = np.geomspace(0.01, 50.0, 60)
    for speed in (1.0, 3.0):
        np.testing.assert_allclose(
            imp.depth_frf(f, speed), direct_frf(imp, f, speed), rtol=1e-11, atol=1e-14
        )
    assert imp.depth_frf(2.0, 3.0).shape == ()


def test_long_waves_are_followed_and_signs_by_hand():
    """Parallelogram without hitch spring, preload or horizontal forces: the vertical
    balance Σ k_i (u_i − Δz) + c3 (u_W − Δz) = 0 fixes the rise Δz of the body, so a
    uniform long wave gives Δh = 0, and raising only the front track by u makes the
    body rise by k_O u / (Σk + c3): the depth *decreases* (Δh = −Δz)."""
    imp = variant("row-unit", k_h=0.0, tau_h=0.0, p_x=0.0, rollers={"f": 0.0})
    p = imp.to_dict()
    # H(ω) = O(ωτ) as ω → 0 (the delays) with a real part O((ωτ)²): no constant term
    for f in (1e-3, 1e-5, 1e-7):
        h = imp.depth_frf(f, 3.0)
        wt = 2 * math.pi * f * delays(imp, 3.0).max()
        assert abs(h) <= wt and abs(h.real) <= wt**2
    k_total = sum(r["k"] for r in p["rollers"]) + p["c3"]
    expected = -p["rollers"][0]["k"] / k_total
    u = 1e-3
    base = imp.equilibrium().working_depth
    raised = imp.equilibrium([u, 0.0, 0.0]).working_depth
    assert (raised - base) / u == pytest.approx(expected, rel=1e-3)  # nonlinear: O(u) geometry
    # the presets (hitch spring and preload, draft) still follow long waves closely
    for name in Implement.PRESETS:
        assert abs(Implement.preset(name).depth_frf(1e-4, 3.0)) < 0.05


def iso_psd(n):
    return 256e-6 * (np.asarray(n) / 0.1) ** -2.0


def direct_response(imp: Implement, freq_hz: np.ndarray, speed: float) -> np.ndarray:
    """(F, 3) complex: depth deviation and both roller forces per unit track amplitude,
    by a direct complex solve of the linear model written out here (docs/model.md §2.4,
    §2.8): F_i − F_i* = (k_t,i + iω c_i)(U_i − ∂Z_i/∂q·Δq)."""
    lin = imp.linearize()
    tau = delays(imp, speed)
    w = 2 * math.pi * np.atleast_1d(freq_hz)
    u = np.exp(-1j * w[:, None] * tau[None, :])
    rhs = np.einsum("ij,fj->fi", lin.b, u) + 1j * w[:, None] * np.einsum("ij,fj->fi", lin.bd, u)
    dyn = lin.k[None] - w[:, None, None] ** 2 * lin.m[None] + 1j * w[:, None, None] * lin.c[None]
    dq = np.linalg.solve(dyn, rhs[..., None])[..., 0]
    depth = u[:, 2] - dq @ lin.depth_q
    rel = u[:, :2] - dq @ lin.roller_q.T
    force = (lin.roller_stiffness[None] + 1j * w[:, None] * lin.roller_damping[None]) * rel
    return np.column_stack([depth, force])


@pytest.mark.parametrize("name", Implement.PRESETS)
def test_roller_force_frf_equals_a_direct_complex_solve(name):
    imp = Implement.preset(name)
    f = np.geomspace(0.01, 50.0, 40)
    for speed in (1.0, 3.5):
        want = direct_response(imp, f, speed)
        np.testing.assert_allclose(imp.depth_frf(f, speed), want[:, 0], rtol=1e-12, atol=0)
        got = imp.roller_force_frf(f, speed)
        assert got.shape == (f.size, 2)
        np.testing.assert_allclose(got, want[:, 1:], rtol=1e-12, atol=0)
    # any shape in, the same shape out (with a trailing roller axis for the forces)
    grid = np.linspace(0.5, 5.0, 6).reshape(2, 3)
    assert imp.depth_frf(grid, 2.0).shape == (2, 3)
    assert imp.roller_force_frf(grid, 2.0).shape == (2, 3, 2)


@pytest.mark.parametrize("name", Implement.PRESETS)
@pytest.mark.parametrize("speed", [1.5, 3.3])
def test_variances_against_an_independent_scipy_quadrature(name, speed):
    """σ² of depth and of both roller forces, from the core's one quadrature, against
    scipy's adaptive quad of the directly solved responses (pieces at every 0.05
    cycles/m and at the resonances), to 1e-8."""
    from scipy.integrate import quad

    imp = Implement.preset(name)
    band = (0.05, 10.0)
    v = imp.variance(speed, {"gd0": 256e-6, "w": 2.0, "band": band})
    resonances = [m.natural_frequency / speed for m in imp.modes()]
    edges = np.unique(np.concatenate([np.arange(band[0], band[1], 0.05), [band[1]], resonances]))
    edges = edges[(edges >= band[0]) & (edges <= band[1])]

    def integrand(n: float, k: int) -> float:
        return float(np.abs(direct_response(imp, np.array([speed * n]), speed)[0, k]) ** 2) * float(
            iso_psd(n)
        )

    want = [
        sum(
            quad(integrand, a, b, args=(k,), epsabs=0.0, epsrel=1e-12, limit=200)[0]
            for a, b in itertools.pairwise(edges)
        )
        for k in range(3)
    ]
    assert v.depth == pytest.approx(want[0], rel=1e-8)
    assert v.roller_force[0] == pytest.approx(want[1], rel=1e-8)
    assert v.roller_force[1] == pytest.approx(want[2], rel=1e-8)
    assert v.depth_rms == math.sqrt(v.depth)
    np.testing.assert_array_equal(v.roller_force_rms, np.sqrt(v.roller_force))


@pytest.mark.parametrize("name", Implement.PRESETS)
def test_spectrum_and_variance(name):
    imp = Implement.preset(name)
    speed = 3.0
    band = (0.05, 2.0)
    spec = {"gd0": 256e-6, "w": 2.0, "band": band}
    f = np.array([0.5, 2.0, 5.0])
    s = imp.depth_spectrum(f, speed, spec)
    want = np.abs(direct_response(imp, f, speed)) ** 2 * iso_psd(f / speed)[:, None] / speed
    np.testing.assert_allclose(s, want[:, 0], rtol=1e-10)
    sf = imp.linearize().roller_force_spectrum(f, speed, tillvib.Field.psd(**spec))
    np.testing.assert_allclose(sf, want[:, 1:], rtol=1e-10)
    assert imp.depth_spectrum([10.0], speed, spec)[0] == 0.0

    var = imp.depth_variance(speed, spec)
    # independent: trapezoid over 2e5 log-spaced points of the directly solved FRF;
    # its error ~ (Δ ln n)² × curvature, below 1e-7 here
    n = np.geomspace(*band, 200_001)
    h = direct_response(imp, speed * n, speed)[:, 0]
    y, x = np.abs(h) ** 2 * iso_psd(n) * n, np.log(n)
    reference = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))
    assert var == pytest.approx(reference, rel=1e-6)
    assert imp.depth_rms(speed, tillvib.Field.psd(**spec)) == math.sqrt(var)


def test_a_measured_field_has_no_analytic_variance():
    field = tillvib.Field.measured([0.0, 1.0, 2.0], [0.0, 0.01, 0.0])
    with pytest.raises(tillvib.ParameterError) as err:
        Implement.preset("row-unit").depth_variance(3.0, field)
    assert err.value.parameter == "field"


def test_variance_accepts_a_field():
    imp = Implement.preset("cultivator")
    field = tillvib.Field.psd(256e-6, 2.0, (0.05, 2.0))
    want = imp.depth_variance(3.0, {"gd0": 256e-6, "w": 2.0, "band": (0.05, 2.0)})
    assert imp.depth_variance(3.0, field) == pytest.approx(want, rel=1e-9)
