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

**Few runs see the event** (issue 21). For a figure that is the share of time of an
event (non-negative, zero in the runs that never see it) the residual variance s² rests
on the m runs whose figure is non-zero, not on all n: with a handful of them it is
itself a poor estimate and, over such skewed values, the t interval on n − 2 degrees of
freedom undercovers (87–88 % at a true P of 3e-6 from 1000 runs of 30 s); with none it
has no width at all (β̂ = 0, s = 0) while the control saw the event. So:

- fewer than :data:`MIN_EVENTS` runs with a non-zero figure (and not all of them
  non-zero): the control is not used, and the interval is the plain small-count one,
  Fay & Feuer's gamma interval (:func:`tillvib.campaign_stats.gamma_interval`), or,
  with no run seeing the event, the plain bound given (the share of runs that see it);
  ``method`` is ``"plain (few events)"``;
- otherwise the regression estimate with the t quantile on min(n − 2, m − 1) degrees
  of freedom (for a figure every run makes non-zero, the mean square, m = n and nothing
  changes).

Ten is the usual count from which a Poisson count's normal approximation is trusted.
Measured on repeated linear campaigns with a known truth (docs/montecarlo.md, "Control
variates"): coverage 93–97 % from a true P of 3e-6 with 1000 runs of 30 s (96.0 % of 300
campaigns; the t interval on n − 2 dof: 86.7 %) to a median of 18 runs seeing the event.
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
    "n - 2 degrees of freedom (Lavenberg & Welch 1981; Glasserman 2004, sec. 4.1); for "
    "an event m runs see, min(n - 2, m - 1), and below 10 such runs the plain "
    "small-count interval (Fay & Feuer 1997)"
)


#: Below this many runs with a non-zero figure, the control-variate figure is the plain
#: small-count interval (module docstring, "Few runs see the event").
MIN_EVENTS = 10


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
    three runs, or a control without spread): the interval is then the plain one; or
    ``"plain (few events)"`` where fewer than :data:`MIN_EVENTS` runs see the event
    (the plain small-count interval); ``events``: the runs with a non-zero figure,
    whose number sets the t quantile's degrees of freedom, min(n − 2, events − 1).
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
    events: int = -1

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
    events = int(np.count_nonzero(y))
    if n < 3 or not np.all(np.isfinite(x)) or not math.isfinite(expectation):
        return _plain(base, expectation, events)
    if events < min(MIN_EVENTS, n) and np.all(y >= 0.0):
        # few runs see the event: the plain small-count interval (module docstring)
        if events == 0:
            return _plain(base, expectation, events, "plain (few events)")
        g = cs.gamma_interval(y, level)
        few = cs.Interval(g.estimate, g.low, g.high, base.stderr)
        return _plain(few, expectation, events, "plain (few events)", base)
    dx = x - x.mean()
    dy = y - y.mean()
    sxx = float(dx @ dx)
    syy = float(dy @ dy)
    if not sxx > 0.0:
        return _plain(base, expectation, events)
    beta = float(dx @ dy) / sxx
    theta = float(y.mean()) - beta * (float(x.mean()) - expectation)
    resid = dy - beta * dx
    s2 = float(resid @ resid) / (n - 2)
    se = math.sqrt(s2 * (1.0 / n + (float(x.mean()) - expectation) ** 2 / sxx))
    allowance = abs(beta) * bound if math.isfinite(bound) else 0.0
    dof = min(n - 2, events - 1) if np.all(y >= 0.0) else n - 2
    half = cs._t_quantile(max(1, dof), level) * se + allowance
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
        events=events,
    )


def _plain(
    base: cs.Interval,
    expectation: float,
    events: int,
    method: str = "plain",
    plain: cs.Interval | None = None,
) -> ControlVariateEstimate:
    nan = float("nan")
    return ControlVariateEstimate(
        estimate=base.estimate,
        low=base.low,
        high=base.high,
        stderr=base.stderr,
        plain=base if plain is None else plain,
        beta=nan,
        correlation=nan,
        variance_reduction=1.0,
        expectation=float(expectation),
        bias_allowance=0.0,
        method=method,
        events=events,
    )


def clipped(
    e: ControlVariateEstimate, low: float = 0.0, high: float = 1.0
) -> ControlVariateEstimate:
    """``e`` for a figure in [low, high] (a fraction cannot leave [0, 1]): the estimate
    projected onto it and the interval re-centred and clipped
    (:func:`tillvib.campaign_stats.projected`), so the estimate stays inside its interval
    (θ̂ = Ȳ − β̂ (X̄ − μ) can fall below 0 when few runs see the event) and the coverage
    is kept."""
    iv = cs.projected(cs.Interval(e.estimate, e.low, e.high, e.stderr), low, high)
    return ControlVariateEstimate(
        **{**asdict(e), "plain": e.plain, "estimate": iv.estimate, "low": iv.low, "high": iv.high}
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
