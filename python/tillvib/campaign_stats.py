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
