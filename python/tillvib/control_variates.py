"""Control-variate estimates of a campaign's figures (docs/montecarlo.md, "Control
variates"): statistics on per-run results, beside the plain intervals of
:mod:`tillvib.campaign_stats`.

Each nonlinear run also keeps the statistics of the exact linear model over the same
heights (its *control*, ``control_*`` columns of the table), whose expectation μ is
known (``Simulation.control_expectations()``). For a figure Y with control X over n
independent runs the estimator is the regression (control-variate) estimator with the
coefficient estimated from the same runs (Lavenberg & Welch 1981; Glasserman 2004,
§4.1.1)::

    β̂ = S_xy / S_xx,    θ̂ = Ȳ − β̂ (X̄ − μ),
    s² = Σ (Y_i − Ȳ − β̂ (X_i − X̄))² / (n − 2),
    se² = s² (1/n + (X̄ − μ)² / S_xx),

and the interval θ̂ ± t_{n−2} se. This is the ordinary least-squares fit of Y on X
read at X = μ: given the controls it is exact for a linear regression with normal
errors, and it accounts for β being estimated (one more degree of freedom lost, and the
(X̄ − μ)² term). Without normality it is asymptotically valid. A known bound on the
error of μ adds |β̂|·bound to the half-width.

The variance-reduction factor is the plain estimator's variance s_Y²/n over se²: how
many times more runs plain Monte-Carlo needs for the same half-width (about
1/(1 − ρ²) for correlation ρ).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from tillvib import campaign_stats as cs

#: What the control-variate figures are, as the report names them.
ESTIMATOR_NAME = (
    "control-variate (regression) estimator with the linear model as control: "
    "beta estimated by least squares from the runs, 95 % Student t interval with "
    "n - 2 degrees of freedom (Lavenberg & Welch 1981; Glasserman 2004, sec. 4.1)"
)


@dataclass(frozen=True)
class ControlVariateEstimate:
    """A control-variate estimate of a figure's mean over runs, and the plain one.

    ``estimate``, ``low``, ``high``, ``stderr``: the control-variate estimate and its
    interval; ``plain``: the plain Student t estimate of the same runs; ``beta``: the
    estimated coefficient; ``correlation``: the sample correlation of figure and control;
    ``variance_reduction``: (plain stderr / control-variate stderr)²; ``expectation``:
    the control's exact expectation used; ``bias_allowance``: what its error bound
    added to the half-width (0 when the bound is unknown or zero); ``method``:
    ``"control variate"``, or ``"plain"`` where the control cannot help (fewer than
    three runs, or a control without spread): the interval is then the plain one.
    """

    estimate: float
    low: float
    high: float
    stderr: float
    plain: cs.Interval
    beta: float
    correlation: float
    variance_reduction: float
    expectation: float
    bias_allowance: float
    method: str

    @property
    def interval(self) -> cs.Interval:
        return cs.Interval(self.estimate, self.low, self.high, self.stderr)

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["plain"] = self.plain.to_dict()
        return d


def estimate(
    figure: np.ndarray,
    control: np.ndarray,
    expectation: float,
    bound: float = float("nan"),
    level: float = cs.LEVEL,
    plain: cs.Interval | None = None,
) -> ControlVariateEstimate:
    """The control-variate estimate of the mean of ``figure`` (one value per run) with
    ``control`` (the same runs' control statistic, expectation ``expectation``).

    ``bound``: a bound on |computed − exact| of the expectation (NaN: unknown, nothing
    added). ``plain``: the plain interval reported beside it (default: the Student t
    interval of ``figure``)."""
    y = np.asarray(figure, dtype=np.float64).ravel()
    x = np.asarray(control, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"figure and control differ in length: {y.size} vs {x.size}")
    base = cs.mean_interval(y, level) if plain is None else plain
    n = y.size
    nan = float("nan")
    if n < 3 or not np.all(np.isfinite(x)) or not math.isfinite(expectation):
        return _plain(base, expectation)
    dx = x - x.mean()
    dy = y - y.mean()
    sxx = float(dx @ dx)
    syy = float(dy @ dy)
    if not sxx > 0.0:
        return _plain(base, expectation)
    beta = float(dx @ dy) / sxx
    theta = float(y.mean()) - beta * (float(x.mean()) - expectation)
    resid = dy - beta * dx
    s2 = float(resid @ resid) / (n - 2)
    se = math.sqrt(s2 * (1.0 / n + (float(x.mean()) - expectation) ** 2 / sxx))
    allowance = abs(beta) * bound if math.isfinite(bound) else 0.0
    half = cs._t_quantile(n - 2, level) * se + allowance
    plain_var = syy / (n - 1) / n
    reduction = plain_var / (se * se) if se > 0 else (math.inf if plain_var > 0 else nan)
    rho = float(dx @ dy) / math.sqrt(sxx * syy) if syy > 0 else nan
    return ControlVariateEstimate(
        estimate=theta,
        low=theta - half,
        high=theta + half,
        stderr=se,
        plain=base,
        beta=beta,
        correlation=rho,
        variance_reduction=reduction,
        expectation=float(expectation),
        bias_allowance=allowance,
        method="control variate",
    )


def _plain(base: cs.Interval, expectation: float) -> ControlVariateEstimate:
    nan = float("nan")
    return ControlVariateEstimate(
        estimate=base.estimate,
        low=base.low,
        high=base.high,
        stderr=base.stderr,
        plain=base,
        beta=nan,
        correlation=nan,
        variance_reduction=1.0,
        expectation=float(expectation),
        bias_allowance=0.0,
        method="plain",
    )


def clipped(
    e: ControlVariateEstimate, low: float = 0.0, high: float = 1.0
) -> ControlVariateEstimate:
    """``e`` with its interval clipped to [low, high] (a fraction cannot leave [0, 1])."""
    return ControlVariateEstimate(
        **{**asdict(e), "plain": e.plain, "low": max(low, e.low), "high": min(high, e.high)}
    )


def rms(mean_square: ControlVariateEstimate, plain_rms: cs.Interval) -> dict[str, Any]:
    """The RMS from a control-variate estimate of the mean square: √estimate, the
    interval's ends through the square root (monotone, so the coverage is kept), the
    delta-method standard error se/(2 RMS); ``plain_rms`` the plain RMS interval."""
    m = mean_square
    value = math.sqrt(m.estimate) if m.estimate >= 0 else float("nan")
    return {
        "estimate": value,
        "low": math.sqrt(max(0.0, m.low)),
        "high": math.sqrt(m.high) if m.high >= 0 else 0.0,
        "stderr": m.stderr / (2.0 * value) if value > 0 else float("nan"),
        "plain": plain_rms.to_dict(),
        "variance_reduction": m.variance_reduction,
        "method": m.method,
    }
