"""Weighted nonlinear least squares with standard errors: the one fitting routine behind
:func:`tillvib.paper.identify` (the paper's inputs from its characteristic points,
docs/paper.md) and :func:`tillvib.design.identify` (implement parameters from a measured
depth deviation, docs/model.md §2.6).

A fit minimises ½‖r(x)‖² within bounds (:func:`scipy.optimize.least_squares`) and
checks, before it starts and again at the estimate, that the observations can identify
every unknown (:func:`check_identifiable`): no column of the Jacobian may vanish, and the
column-normalised Jacobian's condition number may not exceed the caller's limit (a
combination of unknowns the data cannot separate). Standard errors come from the
Jacobian J by central differences (:func:`jacobian`; one-sided next to a lower bound, so
that no step leaves the valid range) and the residual variance:
cov = s² (JᵀJ)⁻¹ with s² = ‖r‖²/(m − p), or s² = 1 when the residuals are already
weighted by known standard deviations (``absolute_sigma``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib.errors import invalid

__all__ = ["Fit", "check_identifiable", "jacobian", "least_squares_fit"]

FloatArray = npt.NDArray[np.float64]
Residual = Callable[[FloatArray], FloatArray]

#: A Jacobian column smaller than this share of the largest counts as zero: the unknown
#: changes none of the observations.
DEAD_COLUMN = 1e-12


@dataclass(frozen=True)
class Fit:
    """What a least-squares fit found, in the order of its unknowns."""

    x: FloatArray
    """The estimate."""
    covariance: FloatArray
    """cov = s² (JᵀJ)⁻¹ at the estimate."""
    standard_error: FloatArray
    """√diag(cov)."""
    residual: FloatArray
    """r at the estimate."""
    cost: float
    """½‖r‖² at the estimate."""
    dof: int
    """Degrees of freedom m − p."""
    condition: float
    """Condition number of the column-normalised Jacobian at the estimate."""
    success: bool
    """Whether the optimiser met its tolerances."""
    message: str
    """The optimiser's closing message."""

    @property
    def correlation(self) -> FloatArray:
        """The estimates' correlation matrix."""
        se = self.standard_error
        corr: FloatArray = self.covariance / np.outer(se, se)
        return corr


def jacobian(
    residual: Residual, x: FloatArray, *, rel_step: float, lower: FloatArray | None = None
) -> FloatArray:
    """∂r/∂x by central differences with the step ``rel_step``·max(|x_j|, 1e-3), forward
    where a central step would reach the lower bound."""
    cols = []
    for j in range(len(x)):
        h = rel_step * max(abs(float(x[j])), 1e-3)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        if lower is None or x[j] - h > lower[j]:
            xm[j] -= h
            cols.append((residual(xp) - residual(xm)) / (2 * h))
        else:
            cols.append((residual(xp) - residual(x)) / h)
    return np.column_stack(cols)


def check_identifiable(
    jac: FloatArray, names: Sequence[str], where: str, *, parameter: str, max_condition: float
) -> float:
    """The condition number of the column-normalised ``jac``; raises a
    :class:`tillvib.ParameterError` naming ``parameter`` and the unknowns when a column
    vanishes or the condition number exceeds ``max_condition``."""
    norms = np.linalg.norm(jac, axis=0)
    largest = max(float(norms.max()), 1e-300) if norms.size else 1e-300
    dead = [n for n, v in zip(names, norms, strict=True) if not v > DEAD_COLUMN * largest]
    if dead:
        them = "it" if len(dead) == 1 else "them"
        raise invalid(
            parameter,
            tuple(dead) if len(dead) > 1 else dead[0],
            f"cannot identify {', '.join(dead)} from these observations: {where} "
            f"{'it changes' if len(dead) == 1 else 'they change'} none of the observed "
            f"values (the Jacobian's column is zero); fix {them} or observe quantities "
            f"{'it affects' if len(dead) == 1 else 'they affect'}",
        )
    _, sv, vt = np.linalg.svd(jac / norms, full_matrices=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if condition > max_condition:
        v = vt[-1]
        involved = [n for n, c in zip(names, v, strict=True) if abs(c) > 0.1]
        combo = " + ".join(f"{c:+.2f}·{n}" for n, c in zip(names, v, strict=True) if abs(c) > 0.1)
        raise invalid(
            parameter,
            tuple(involved),
            f"the observations cannot separate {', '.join(involved)}: {where} the Jacobian "
            f"is ill-conditioned (condition number {condition:.3g} > {max_condition:g}): "
            f"only the combination {combo} (in relative changes) is barely seen; fix one "
            "of them or add observations that separate them",
        )
    return condition


def least_squares_fit(
    residual: Residual,
    x0: FloatArray,
    names: Sequence[str],
    *,
    lower: FloatArray,
    upper: FloatArray,
    rel_step: float,
    parameter: str,
    max_condition: float,
    absolute_sigma: bool = False,
    options: dict[str, Any] | None = None,
) -> Fit:
    """Fits the unknowns ``names`` from ``x0`` within [``lower``, ``upper``]; ``options``
    go to :func:`scipy.optimize.least_squares`. The identifiability is checked at the
    start and at the estimate; the observations must outnumber the unknowns."""
    from scipy.optimize import least_squares

    check_identifiable(
        jacobian(residual, x0, rel_step=rel_step, lower=lower),
        names,
        "at the start",
        parameter=parameter,
        max_condition=max_condition,
    )
    fit = least_squares(residual, x0, bounds=(lower, upper), **(options or {}))
    x = np.asarray(fit.x, dtype=np.float64)
    jac = jacobian(residual, x, rel_step=rel_step, lower=lower)
    condition = check_identifiable(
        jac, names, "at the estimate", parameter=parameter, max_condition=max_condition
    )
    r = np.asarray(residual(x), dtype=np.float64)
    dof = r.size - len(names)
    s2 = 1.0 if absolute_sigma else float(r @ r) / dof
    covariance: FloatArray = s2 * np.linalg.inv(jac.T @ jac)
    return Fit(
        x=x,
        covariance=covariance,
        standard_error=np.sqrt(np.diag(covariance)),
        residual=r,
        cost=0.5 * float(r @ r),
        dof=dof,
        condition=condition,
        success=bool(fit.success),
        message=str(fit.message),
    )
