"""The transient of (6), its characteristic points, frequency response and spectrum
(docs/model.md §1.3), against numerical integration and FFTs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import tillvib
from tillvib import paper

C1 = 26000.0  # any c1 that makes Table 1 stable and underdamped

# (a, b, c, d) in each regime: b² < 4ac, = 4ac, > 4ac
REGIMES = {
    "underdamped": (2.0, 0.8, 50.0, 3.0),
    "critically damped": (2.0, 20.0, 50.0, 3.0),
    "overdamped": (2.0, 60.0, 50.0, -3.0),
}


def integrate(coeffs, t_end, t_eval=None, events=None):
    """(6) from rest by DOP853 at rtol 1e-12: an independent reference."""
    a, b, c, d = coeffs

    def rhs(_t, y):
        return [y[1], (d - b * y[1] - c * y[0]) / a]

    return solve_ivp(
        rhs, (0.0, t_end), [0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14 * abs(d / c),
        t_eval=t_eval, events=events, dense_output=True,
    )  # fmt: skip


@pytest.mark.parametrize("regime", REGIMES)
def test_transient_matches_integration_in_every_regime(regime):
    coeffs = REGIMES[regime]
    t = np.linspace(0.0, 12.0, 241)
    ref = integrate(coeffs, 12.0, t_eval=t).y[0]
    phi = paper.transient(t, coeffs=coeffs)
    assert paper.characteristic_points(coeffs=coeffs).regime == regime
    # DOP853 at rtol 1e-12 over ~10 oscillations is good to a few 1e-11 of the static value
    assert np.max(np.abs(phi - ref)) < 1e-9 * abs(coeffs[3] / coeffs[2])


def test_transient_of_table1_inputs_matches_integration():
    k = paper.coefficients(c1=C1)
    t = np.linspace(0.0, 6.0, 121)
    ref = integrate(k.as_tuple(), 6.0, t_eval=t).y[0]
    assert np.max(np.abs(paper.transient(t, c1=C1) - ref)) < 1e-9 * abs(k.d / k.c)
    # an overdamped variant from the inputs: a large k1 (b ~ k1, c ~ k1/8)
    k = paper.coefficients(c1=C1, k1=3000.0)
    assert paper.characteristic_points(c1=C1, k1=3000.0).regime == "overdamped"
    ref = integrate(k.as_tuple(), 6.0, t_eval=t).y[0]
    assert np.max(np.abs(paper.transient(t, c1=C1, k1=3000.0) - ref)) < 1e-9 * abs(k.d / k.c)


def test_shape_of_t_is_kept():
    t = np.linspace(0.0, 1.0, 6).reshape(2, 3)
    assert paper.transient(t, c1=C1).shape == (2, 3)
    assert np.ndim(paper.transient(0.5, c1=C1)) == 0


@pytest.mark.parametrize("inputs", [{}, {"l_ab": 1.0}, {"l_be": 0.5}, {"m3": 10.0}])
def test_points_are_the_extrema_of_the_integrated_curve(inputs):
    k = paper.coefficients(c1=C1, **inputs)
    pts = paper.characteristic_points(c1=C1, **inputs)

    def rate_zero(_t, y):
        return y[1]

    sol = integrate(k.as_tuple(), 3.0 * pts.B.time, events=rate_zero)
    t_ext = sol.t_events[0]
    t_ext = t_ext[t_ext > 1e-9][:2]  # the start from rest is not an extremum
    phi_ext = sol.sol(t_ext)[0]
    l_ab = paper.resolve(c1=C1, **inputs)["l_ab"]
    phi0 = math.radians(15.0)
    phi_inf = k.d / k.c
    h_ext = np.abs(l_ab * (np.sin(phi0 + phi_ext) - np.sin(phi0 + phi_inf)))
    assert pts.A.time == pytest.approx(t_ext[0], rel=1e-8)
    assert pts.B.time == pytest.approx(t_ext[1], rel=1e-8)
    assert pts.A.height == pytest.approx(h_ext[0], rel=1e-8)
    assert pts.B.height == pytest.approx(h_ext[1], rel=1e-8)
    assert pts.A.phi == pytest.approx(phi_ext[0], rel=1e-8)
    # Δz from displacement() agrees with H at the points
    dz = paper.displacement([pts.A.time, pts.B.time], c1=C1, **inputs)
    assert np.allclose(np.abs(dz), [pts.A.height, pts.B.height], rtol=1e-12)


def test_aperiodic_response_has_no_points():
    pts = paper.characteristic_points(coeffs=REGIMES["overdamped"])
    assert not pts.periodic and pts.A is None and pts.B is None
    assert "aperiodic" in pts.statement
    assert pts.value("T_A") is None


def test_unstable_and_degenerate_coefficients():
    with pytest.raises(tillvib.UnstableError, match=r"c1 > "):
        paper.transient([0.1], c1=0.0)
    with pytest.raises(tillvib.UnstableError):
        paper.transient([0.1], coeffs=(1.0, 1.0, -1.0, 1.0))
    with pytest.raises(tillvib.ParameterError, match="`a`"):
        paper.transient([0.1], coeffs=(0.0, 1.0, 1.0, 1.0))
    with pytest.raises(tillvib.ParameterError, match="`b`"):
        paper.transient([0.1], coeffs=(1.0, -1.0, 1.0, 1.0))
    with pytest.raises(tillvib.ParameterError, match="`t`"):
        paper.transient([-1.0], c1=C1)
    with pytest.raises(tillvib.ParameterError, match="`t`"):
        paper.transient([math.nan], c1=C1)
    with pytest.raises(tillvib.ParameterError, match="m3"):
        paper.transient([0.1], coeffs=(1.0, 1.0, 1.0, 1.0), m3=3.0)


positive = st.floats(1e-3, 1e3)


@given(
    a=positive,
    b=st.floats(0.0, 1e3),
    c=positive,
    d=st.floats(-1e3, 1e3).filter(lambda x: abs(x) > 1e-6),
    factor=st.floats(1e-3, 1e3) | st.floats(-1e3, -1e-3),
)
def test_scaling_the_coefficients_leaves_phi_unchanged(a, b, c, d, factor):
    k = paper.Coefficients(a, b, c, d)
    t = np.linspace(0.0, 20.0, 50) / math.sqrt(c / a)  # ~3 natural periods
    phi = paper.transient(t, coeffs=k)
    scaled = paper.transient(t, coeffs=k.scaled(factor))
    # n, k², h each change by ~1 ulp; φ = φ∞ (1 − …) carries that, as an error relative
    # to φ∞ (not to φ, which may still be a small part of φ∞ in the window)
    assert np.max(np.abs(scaled - phi)) <= 1e-12 * abs(d / c)


@given(a=positive, c=positive, zeta=st.floats(0.0, 0.99), d=st.floats(0.1, 100.0))
def test_underdamped_t_b_is_twice_t_a(a, c, zeta, d):
    b = 2.0 * zeta * math.sqrt(a * c)
    pts = paper.characteristic_points(coeffs=(a, b, c, d))
    assert pts.regime == "underdamped"
    assert pts.B.time == pytest.approx(2.0 * pts.A.time, rel=1e-15)
    assert pts.A.time == pytest.approx(math.pi / math.sqrt(c / a - (b / (2 * a)) ** 2), rel=1e-12)


def test_frequency_response_is_the_steady_state_of_harmonic_forcing():
    a, b, c = 1.0, 2.0, 25.0  # n = 1/s: transients die within 30 s
    for w in (1.0, 5.0, 12.0):
        t_end = 30.0 + 4 * 2 * math.pi / w
        sol = solve_ivp(
            lambda t, y, w=w: [y[1], (math.cos(w * t) - b * y[1] - c * y[0]) / a],
            (0.0, t_end), [0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-14, dense_output=True,
        )  # fmt: skip
        t = np.linspace(30.0, t_end, 4001)
        x = sol.sol(t)[0]
        # least-squares fit of x = A cos(wt + φ) = p cos wt + q sin wt
        basis = np.column_stack([np.cos(w * t), np.sin(w * t)])
        p, q = np.linalg.lstsq(basis, x, rcond=None)[0]
        amp, phase = paper.frequency_response(w, coeffs=(a, b, c, 0.0))
        assert float(amp) == pytest.approx(math.hypot(p, q), rel=1e-7)
        assert float(phase) == pytest.approx(math.atan2(-q, p), abs=1e-7)


@pytest.mark.parametrize("regime", REGIMES)
def test_spectrum_matches_an_fft_of_the_transient(regime):
    coeffs = REGIMES[regime]
    pts = paper.characteristic_points(coeffs=coeffs)
    decay = pts.n - math.sqrt(max(pts.n**2 - pts.k**2, 0.0))  # slowest rate, 1/s
    dt = 1e-3
    t = np.arange(0.0, 40.0 / decay, dt)  # e^(−40): the truncation is invisible
    x = paper.transient(t, coeffs=coeffs) - pts.phi_inf
    # trapezoid rule for ∫₀^∞ x e^(−iωt) dt: the sum minus half the t = 0 sample
    spec = np.abs(dt * np.fft.rfft(x) - 0.5 * dt * x[0])
    omega = 2 * np.pi * np.fft.rfftfreq(len(t), dt)
    keep = omega < 5.0 * pts.k
    w0 = paper.spectrum_peak_frequency(coeffs=coeffs)
    peak = (
        abs(pts.phi_inf) * math.hypot(w0, 2 * pts.n) / math.hypot(pts.k**2 - w0**2, 2 * pts.n * w0)
    )
    analytic = paper.transient_spectrum(omega[keep], coeffs=coeffs)
    # trapezoid error ~ (ω dt)²/12 ≈ 5e-5 at the top of the band (ω ≈ 25 rad/s)
    assert np.max(np.abs(spec[keep] / peak - analytic)) < 1e-4
    assert np.max(analytic) <= 1.0 + 1e-12
    assert paper.transient_spectrum(w0, coeffs=coeffs) == pytest.approx(1.0, rel=1e-14)


def test_spectrum_needs_damping():
    with pytest.raises(tillvib.ParameterError, match="`b`"):
        paper.transient_spectrum([1.0], coeffs=(1.0, 0.0, 4.0, 1.0))
    with pytest.raises(tillvib.ParameterError, match="`omega`"):
        paper.transient_spectrum([-1.0], c1=C1)
