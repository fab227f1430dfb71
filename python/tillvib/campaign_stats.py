"""Statistics over the runs of a Monte-Carlo campaign (docs/model.md §2.7, "over many runs").

The runs of a campaign are independent (each has its own profile, keyed on (seed, run)),
so every interval here treats the *run* as the independent unit: a figure's per-run
values are i.i.d. draws, and its mean gets a Student t interval. Samples inside one run
are correlated in time and are never counted as independent observations.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass

import numpy as np

#: Confidence level of every interval the campaign reports.
LEVEL = 0.95
#: Quantiles of the per-run values listed in a summary.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
INTERVAL_NAME = "95 % Student t confidence interval of the mean over runs"


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval and standard error."""

    estimate: float
    low: float
    high: float
    stderr: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


@functools.lru_cache(maxsize=256)
def _t_quantile(dof: int, level: float) -> float:
    from scipy.special import stdtrit  # scipy.special: a far lighter import than stats

    return float(stdtrit(dof, 0.5 + level / 2.0))


def mean_interval(values: np.ndarray, level: float = LEVEL) -> Interval:
    """Mean of per-run values with a Student t interval (n - 1 degrees of freedom).

    With a single run the interval is unbounded (nan stderr, infinite half-width): one
    run says nothing about the spread between runs.
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    n = x.size
    if n == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, nan)
    mean = float(np.mean(x))
    if n == 1:
        return Interval(mean, -math.inf, math.inf, float("nan"))
    stderr = float(np.std(x, ddof=1)) / math.sqrt(n)
    half = _t_quantile(n - 1, level) * stderr
    return Interval(mean, mean - half, mean + half, stderr)


def fraction_interval(fractions: np.ndarray, level: float = LEVEL) -> Interval:
    """A pooled time fraction (e.g. of |Δh| > tolerance) from per-run fractions.

    Every run has the same number of counted samples, so the pooled fraction is the mean
    of the per-run fractions; its interval is the t interval over runs, clipped to
    [0, 1] (a probability cannot leave it).
    """
    iv = mean_interval(fractions, level)
    return Interval(iv.estimate, max(0.0, iv.low), min(1.0, iv.high), iv.stderr)


def projected(iv: Interval, low: float = 0.0, high: float = 1.0) -> Interval:
    """``iv`` for a quantity known to lie in [low, high] (a probability, a fraction):
    the estimate projected onto [low, high] and the interval re-centred on it with its
    own half-widths, then clipped to [low, high]. The estimate stays inside its interval,
    and since the projection moves the estimate towards every admissible value
    (|proj(θ̂) − θ| ≤ |θ̂ − θ| for θ in [low, high]) the interval covers whenever the
    unprojected one did. (Clipping the ends alone could leave the estimate outside them,
    1.029 beside [0.976, 1], or collapse the interval to a point, [1, 1].)"""
    est = min(high, max(low, iv.estimate))
    below, above = iv.estimate - iv.low, iv.high - iv.estimate
    return Interval(
        est, min(high, max(low, est - below)), min(high, max(low, est + above)), iv.stderr
    )


def fraction_with_bound(fractions: np.ndarray, runs_with_any: Interval) -> Interval:
    """:func:`fraction_interval`, but honest when no run ever showed the event.

    If every run's fraction is 0, the t interval collapses to [0, 0], which would claim
    the event impossible. A run's fraction is at most 1 when the event occurs in it and 0
    otherwise, so the mean fraction is at most the share of runs where it occurs; the
    upper end of that share's Wilson interval (``runs_with_any``) then bounds it.
    """
    iv = fraction_interval(fractions)
    if iv.estimate == 0.0:
        return Interval(0.0, 0.0, runs_with_any.high, iv.stderr)
    return iv


def gamma_interval(values: np.ndarray, level: float = LEVEL) -> Interval:
    """The mean of non-negative per-run values that few runs make non-zero (the share of
    time of a rare event): Fay & Feuer's gamma interval (Statistics in Medicine 16 (1997)
    791–801) for a weighted sum of Poisson counts, the runs that see the event being the
    counts and their values the weights.

    With mean y = Σ v_i / n, v = Σ v_i² / n² and w = max v_i / n, the ends are the
    α/2 quantile of a gamma law with mean y and variance v, and the 1 − α/2 quantile of
    one with mean y + w and variance v + w² (the upper end as if one more run of the
    largest size had been seen, which makes it exact, Garwood's, when every value is the
    same). It needs no normal approximation, so it keeps its coverage with a handful of
    non-zero runs, where the t interval undercovers (docs/montecarlo.md, "Control
    variates"). With no non-zero run it is [0, 0]: give the share-of-runs bound then
    (:func:`fraction_with_bound`).
    """
    x = np.asarray(values, dtype=np.float64).ravel()
    n = x.size
    if n == 0:
        nan = float("nan")
        return Interval(nan, nan, nan, nan)
    if np.any(x < 0):
        raise ValueError("gamma_interval needs non-negative values")
    y = float(np.sum(x)) / n
    stderr = float(np.std(x, ddof=1)) / math.sqrt(n) if n > 1 else float("nan")
    if not y > 0.0:
        return Interval(0.0, 0.0, 0.0, stderr)
    from scipy.special import gammaincinv

    v = float(x @ x) / (n * n)
    w = float(np.max(x)) / n
    alpha = 1.0 - level
    low = float(gammaincinv(y * y / v, alpha / 2.0)) * v / y
    up_mean, up_var = y + w, v + w * w
    high = float(gammaincinv(up_mean * up_mean / up_var, 1.0 - alpha / 2.0)) * up_var / up_mean
    return Interval(y, low, high, stderr)


def rms_interval(rms_per_run: np.ndarray, level: float = LEVEL) -> Interval:
    """The campaign's RMS, sqrt(mean over runs of each run's mean square), with interval.

    Each run's mean square is an unbiased estimate of σ² = E[Δh²] (the average of
    per-run RMS values is not: Jensen), so the t interval is taken on the mean squares
    and mapped through the square root; the standard error is the delta-method one,
    se(mean square) / (2 RMS).
    """
    ms = np.square(np.asarray(rms_per_run, dtype=np.float64))
    iv = mean_interval(ms, level)
    rms = math.sqrt(iv.estimate) if iv.estimate >= 0 else float("nan")
    stderr = iv.stderr / (2.0 * rms) if rms > 0 else float("nan")
    return Interval(
        rms, math.sqrt(max(0.0, iv.low)), math.sqrt(iv.high) if iv.high >= 0 else 0.0, stderr
    )


def share_interval(successes: int, trials: int, level: float = LEVEL) -> Interval:
    """Share of runs with some property (e.g. at least one lift-off): Wilson score interval.

    Wilson rather than Wald because the shares of interest are often 0 or 1, where the
    Wald interval collapses to a point.
    """
    if trials <= 0:
        nan = float("nan")
        return Interval(nan, nan, nan, nan)
    from scipy.special import ndtri

    z = float(ndtri(0.5 + level / 2.0))
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    stderr = math.sqrt(p * (1 - p) / trials)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return Interval(p, low, high, stderr)


def quantiles(values: np.ndarray) -> dict[str, float]:
    """The per-run values' quantiles, keyed ``"q05"``, ``"q25"``, ``"q50"`` ..."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        return {f"q{round(q * 100):02d}": float("nan") for q in QUANTILES}
    qs = np.quantile(x, QUANTILES)
    return {f"q{round(q * 100):02d}": float(v) for q, v in zip(QUANTILES, qs, strict=True)}


def figure_summary(values: np.ndarray) -> dict[str, object]:
    """Mean with interval, standard deviation over runs, and quantiles of one figure."""
    x = np.asarray(values, dtype=np.float64).ravel()
    iv = mean_interval(x)
    std = float(np.std(x, ddof=1)) if x.size > 1 else float("nan")
    return {
        "mean": iv.estimate,
        "ci_low": iv.low,
        "ci_high": iv.high,
        "stderr": iv.stderr,
        "std": std,
        "min": float(np.min(x)) if x.size else float("nan"),
        "max": float(np.max(x)) if x.size else float("nan"),
        "quantiles": quantiles(x),
    }


# ---------------------------------------------------------------- paired differences
#
# Two campaigns over the same (seed, run) indices (common random numbers) are *paired*:
# run r of side a and run r of side b share their random numbers, so their per-run
# values are correlated, and the run — now the pair — is still the independent unit.
# The difference b − a then gets its interval from the spread of the per-run paired
# differences (Student t, R − 1 degrees of freedom), which is narrower than the
# unpaired interval by √(1 − ρ) when both sides have the same spread and correlation ρ.

PAIRED_INTERVAL_NAME = (
    "95 % Student t interval of the mean over runs of the paired per-run differences "
    "(b − a); the pooled RMS by the delta method on the paired mean squares"
)


@dataclass(frozen=True)
class PairedDifference:
    """Two sides' estimates over common runs and their difference ``b − a``.

    ``difference``: the paired interval (from the per-run differences); ``unpaired``: the
    same estimate with the interval it would have if the two sides' runs were
    independent (Welch); ``correlation``: between the sides' per-run values (those the
    estimator averages: the mean squares for an RMS), NaN when a side is constant."""

    a: Interval
    b: Interval
    difference: Interval
    unpaired: Interval
    correlation: float

    @property
    def width_ratio(self) -> float:
        """Width of the paired interval over that of the unpaired one (< 1: pairing helps)."""
        paired = self.difference.high - self.difference.low
        unpaired = self.unpaired.high - self.unpaired.low
        if not unpaired > 0 or not math.isfinite(unpaired):
            return float("nan")
        return paired / unpaired

    def to_dict(self) -> dict[str, object]:
        return {
            "a": self.a.to_dict(),
            "b": self.b.to_dict(),
            "difference": self.difference.to_dict(),
            "unpaired": self.unpaired.to_dict(),
            "correlation": self.correlation,
            "width_ratio": self.width_ratio,
        }


def _paired_arrays(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired values need the same runs on both sides ({x.size} vs {y.size})")
    return x, y


def _correlation(x: np.ndarray, y: np.ndarray) -> float:
    if x.size < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def _interval(estimate: float, stderr: float, dof: float, level: float) -> Interval:
    """estimate ± t(dof) · stderr (dof may be fractional); unbounded without a spread."""
    if not dof > 0 or not math.isfinite(stderr):
        return Interval(estimate, -math.inf, math.inf, float("nan"))
    from scipy.special import stdtrit

    half = float(stdtrit(dof, 0.5 + level / 2.0)) * stderr
    return Interval(estimate, estimate - half, estimate + half, stderr)


def _welch(se_a: float, se_b: float, runs: int, estimate: float, level: float) -> Interval:
    """The interval of a difference of two independent means of ``runs`` values each:
    standard error √(se_a² + se_b²), Welch–Satterthwaite degrees of freedom."""
    se = math.hypot(se_a, se_b)
    if runs < 2 or not math.isfinite(se):
        return Interval(estimate, -math.inf, math.inf, float("nan"))
    if se == 0:
        return Interval(estimate, estimate, estimate, 0.0)
    dof = se**4 / ((se_a**4 + se_b**4) / (runs - 1))
    return _interval(estimate, se, dof, level)


def paired_mean_difference(a: np.ndarray, b: np.ndarray, level: float = LEVEL) -> PairedDifference:
    """The mean over runs on each side and the difference of the means, b − a, with the
    t interval of the mean of the per-run differences b_r − a_r."""
    x, y = _paired_arrays(a, b)
    ia, ib = mean_interval(x, level), mean_interval(y, level)
    diff = mean_interval(y - x, level)
    estimate = ib.estimate - ia.estimate  # = mean(y − x) up to rounding; one value for both
    diff = Interval(estimate, diff.low, diff.high, diff.stderr)
    unpaired = _welch(ia.stderr, ib.stderr, x.size, estimate, level)
    return PairedDifference(ia, ib, diff, unpaired, _correlation(x, y))


def paired_fraction_difference(
    a: np.ndarray, b: np.ndarray, any_a: Interval, any_b: Interval, level: float = LEVEL
) -> PairedDifference:
    """:func:`paired_mean_difference` of two pooled time fractions (each side as
    :func:`fraction_with_bound` reports it, ``any_a``/``any_b`` the Wilson intervals of
    the share of runs where the event occurs), the difference clipped to [−1, 1]. When
    neither side ever shows the event, every per-run difference is 0 and the t interval
    would collapse to [0, 0]; the honest statement is then that each side's fraction is
    at most its Wilson bound, so the difference lies in [−upper_a, upper_b]."""
    x, y = _paired_arrays(a, b)
    out = paired_mean_difference(x, y, level)
    ia, ib = fraction_with_bound(x, any_a), fraction_with_bound(y, any_b)
    if ia.estimate == 0.0 and ib.estimate == 0.0:
        bound = Interval(0.0, -any_a.high, any_b.high, 0.0)
        return PairedDifference(ia, ib, bound, bound, out.correlation)

    def clip(iv: Interval) -> Interval:
        return Interval(iv.estimate, max(-1.0, iv.low), min(1.0, iv.high), iv.stderr)

    return PairedDifference(ia, ib, clip(out.difference), clip(out.unpaired), out.correlation)


def paired_rms_difference(
    rms_a: np.ndarray, rms_b: np.ndarray, level: float = LEVEL
) -> PairedDifference:
    """The pooled RMS of each side (:func:`rms_interval`) and their difference
    D = √m̄_b − √m̄_a, m the per-run mean squares, by the delta method on the paired
    means: D's standard error is that of the mean over runs of the linearised per-run
    values m_b,r/(2√m̄_b) − m_a,r/(2√m̄_a), with a t interval of R − 1 degrees of freedom.
    The unpaired interval combines the two sides' delta-method standard errors."""
    x, y = _paired_arrays(rms_a, rms_b)
    ia, ib = rms_interval(x, level), rms_interval(y, level)
    ma, mb = np.square(x), np.square(y)
    estimate = ib.estimate - ia.estimate
    n = x.size
    if n < 2 or not (ia.estimate > 0 and ib.estimate > 0):
        nan = float("nan")
        unbounded = Interval(estimate, -math.inf, math.inf, nan)
        return PairedDifference(ia, ib, unbounded, unbounded, _correlation(ma, mb))
    z = mb / (2.0 * ib.estimate) - ma / (2.0 * ia.estimate)
    se = float(np.std(z, ddof=1)) / math.sqrt(n)
    diff = _interval(estimate, se, n - 1, level)
    unpaired = _welch(ia.stderr, ib.stderr, n, estimate, level)
    return PairedDifference(ia, ib, diff, unpaired, _correlation(ma, mb))
