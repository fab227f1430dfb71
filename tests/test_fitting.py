"""The one fitting routine behind both identifications (tillvib.fitting), against closed
forms: ordinary least squares, whose estimate and covariance are known exactly, and a
Jacobian of a function with an analytic derivative."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import fitting


def test_linear_least_squares_gives_the_closed_form_estimate_and_covariance():
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 2.0, 40)
    design = np.column_stack([np.ones_like(x), x, x**2])
    truth = np.array([0.5, -1.0, 2.0])
    y = design @ truth + 0.05 * rng.standard_normal(x.size)

    def residual(b: np.ndarray) -> np.ndarray:
        return design @ b - y

    fit = fitting.least_squares_fit(
        residual,
        np.ones(3),
        ("a", "b", "c"),
        lower=np.full(3, -np.inf),
        upper=np.full(3, np.inf),
        rel_step=1e-6,
        parameter="unknowns",
        max_condition=1e8,
        options=dict(xtol=1e-14, ftol=1e-14, gtol=1e-14),
    )
    beta, *_ = np.linalg.lstsq(design, y, rcond=None)
    r = design @ beta - y
    s2 = r @ r / (x.size - 3)
    cov = s2 * np.linalg.inv(design.T @ design)
    assert fit.dof == x.size - 3
    # the optimiser stops on its tolerances, not at the exact minimum: a millionth of a
    # standard error is what an estimate must match (measured: ~1e-7 of one)
    se = np.sqrt(np.diag(cov))
    assert np.all(np.abs(fit.x - beta) < 1e-6 * se)
    np.testing.assert_allclose(fit.covariance, cov, rtol=1e-6)
    np.testing.assert_allclose(fit.standard_error, np.sqrt(np.diag(cov)), rtol=1e-6)
    np.testing.assert_allclose(np.diag(fit.correlation), 1.0, rtol=1e-12)
    assert fit.cost == pytest.approx(0.5 * r @ r, rel=1e-9)


def test_the_jacobian_is_one_sided_at_a_lower_bound_and_accurate():
    def f(v: np.ndarray) -> np.ndarray:
        return np.array([np.sin(v[0]) * v[1], v[1] ** 3])

    v = np.array([0.7, 1.3])
    exact = np.array([[np.cos(0.7) * 1.3, np.sin(0.7)], [0.0, 3 * 1.3**2]])
    central = fitting.jacobian(f, v, rel_step=1e-5)
    np.testing.assert_allclose(central, exact, rtol=1e-8, atol=1e-12)
    # at the bound a central step would leave the range: the forward difference is O(h)
    seen = []

    def g(w: np.ndarray) -> np.ndarray:
        seen.append(w.copy())
        return f(w)

    lower = np.array([0.7, -np.inf])
    one_sided = fitting.jacobian(g, v, rel_step=1e-5, lower=lower)
    assert min(w[0] for w in seen) >= 0.7
    np.testing.assert_allclose(one_sided, exact, rtol=1e-4, atol=1e-9)


def test_unidentifiable_unknowns_are_refused_by_name():
    jac = np.array([[1.0, 0.0, 2.0], [3.0, 0.0, 6.0000001], [1.0, 0.0, 2.0]])
    with pytest.raises(tillvib.ParameterError, match="cannot identify b") as err:
        fitting.check_identifiable(jac, "abc", "here", parameter="p", max_condition=1e6)
    assert err.value.parameter == "p"
    with pytest.raises(tillvib.ParameterError, match="cannot separate a, c") as err:
        fitting.check_identifiable(jac[:, [0, 2]], "ac", "here", parameter="p", max_condition=1e6)
    assert "ill-conditioned" in str(err.value)
    # a well-posed Jacobian passes and reports its condition number
    good = np.array([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    cond = fitting.check_identifiable(good, "ab", "here", parameter="p", max_condition=1e6)
    norms = np.linalg.norm(good, axis=0)
    sv = np.linalg.svd(good / norms, compute_uv=False)
    assert cond == pytest.approx(sv[0] / sv[-1], rel=1e-12)
