"""Rare depth excursions: P(|Δh| > a) and P(max |Δh| > a) down to 1e-6 by importance
sampling around the linear model's design points (docs/model.md §4.10).

A plain campaign of 1000 runs sees no exceedance of a level the depth leaves once in a
million samples, and can only bound it (``tillvib run``'s ``0 % [0 %, 0.383 %]``). Here
each run's surface is drawn from a *defensive mixture* (the core's
``Simulation(importance_levels=..., importance_defensive=...)``): with probability
``defensive`` the field's own surface, else the surface shifted to the linear model's
design point of {Δh_k = ±β σ} at a random counted step k, for a level β among
``levels``. Every run carries its likelihood ratio w (``Batch.log_weights``), computed
in the core from the linear model over the run's own heights, and for any run figure f
the weighted mean of w·f is an unbiased estimate of E[f] over the field's own surface
(Au & Beck 2001's ISEE; the defensive share after Hesterberg 1995 bounds w by
1/defensive). The figures here:

- ``exceedance``: P(|Δh| > a) at a random counted time — the mean of w·f_r(a), f_r the
  run's time fraction above a; Student t interval over runs;
- ``max_exceedance``: P(max over a run's counted time of |Δh| > a) — the mean of
  w·1{max_r > a};
- beside them the plain estimates from the runs of the plain share alone (``plain_*``:
  t interval, with the Wilson bound of the share of runs when none exceeded) and, for
  reference, the linear model's exact Gaussian answer at the same set-up
  (``Simulation.control_expectations``).

The method assumes what makes it efficient: that the linear model's design points are
near the nonlinear model's (true while the rollers stay on the ground; the report says
the effective sample size, which falls when they are not). The estimate stays unbiased
either way; only its interval widens.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import runner
from tillvib._core import TillvibError
from tillvib.campaign import Campaign
from tillvib.campaign_stats import (
    Interval,
    fraction_with_bound,
    mean_interval,
    projected,
    share_interval,
)
from tillvib.errors import EstimatorWarning, invalid
from tillvib.plotting.tails import plot_tails
from tillvib.results import Result, Table, Variable, Variables, facts
from tillvib.validate import tail_inputs, tail_level_error

#: The Gaussian two-sided probabilities whose thresholds a = σ z(p) are estimated by
#: default.
DEFAULT_PROBABILITIES: tuple[float, ...] = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
#: What a tail campaign's checkpoint records as its kind.
KIND = "tillvib.tail_campaign/1"
ESTIMATOR = (
    "defensive-mixture importance sampling around the linear model's design points "
    "(Au & Beck 2001; Hesterberg 1995); 95 % Student t interval of the weighted mean over runs"
)


#: The scales of the levels an adaptive tail campaign's pilot tries (``adapt=True``,
#: docs/model.md §4.10): each level β becomes c·β, the design points move towards the
#: plain surface, where a nonlinear response that exceeds a at a smaller linear one
#: (rollers lifting on a rough field) is found.
ADAPT_SCALES: tuple[float, ...] = (0.5, 0.65, 0.8, 1.0)


def _z(p: float) -> float:
    from scipy.special import ndtri

    return float(-ndtri(p / 2.0))


@dataclass(frozen=True)
class TailPoint:
    """The estimates at one threshold ``a`` (m)."""

    threshold: float
    #: P(|Δh| > a) at a random counted time: importance-sampling estimate.
    exceedance: Interval
    #: P(max |Δh| > a over a run's counted time): importance-sampling estimate.
    max_exceedance: Interval
    #: The same from the plain-surface runs alone.
    plain_exceedance: Interval
    plain_max_exceedance: Interval
    #: The linear model's exact P(|Δh_lin| > a) at the same set-up.
    linear_exact: float
    #: How many plain runs one importance-sampled run is worth for ``exceedance``: the
    #: plain estimator's per-run variance E[f²] − E[f]² over the weighted one's
    #: Var(w f), both estimated from the same runs (:func:`efficiency`); < 1: plain
    #: sampling would have done better. NaN when neither varies.
    efficiency: float = float("nan")
    #: The same for ``max_exceedance`` (plain variance p(1 − p) at the estimate p).
    max_efficiency: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        return {
            "threshold": self.threshold,
            "exceedance": self.exceedance.to_dict(),
            "max_exceedance": self.max_exceedance.to_dict(),
            "plain_exceedance": self.plain_exceedance.to_dict(),
            "plain_max_exceedance": self.plain_max_exceedance.to_dict(),
            "linear_exact": self.linear_exact,
            "efficiency": self.efficiency,
            "max_efficiency": self.max_efficiency,
        }


@dataclass
class TailResult(Result):
    """A tail campaign: the exceedance curve with intervals and how it was sampled.

    Its table (``to_pandas``, ``to_xarray``) has one row per threshold; ``save``/``load``,
    ``_repr_html_`` and ``plot`` are :class:`tillvib.results.Result`'s."""

    points: list[TailPoint]
    runs: int
    seed: int
    speed: float
    duration: float
    model: str
    #: σ of the stationary linear Δh, m: the unit of the levels.
    sigma: float
    levels: tuple[float, ...]
    defensive: float
    #: (Σw)²/Σw²: how many plain runs the weighted ones are worth for the mean weight.
    effective_sample_size: float
    #: Runs over the plain surface.
    plain_runs: int
    log_weights: np.ndarray = field(repr=False)
    extra: dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimator": ESTIMATOR,
            "runs": self.runs,
            "seed": self.seed,
            "speed": self.speed,
            "duration": self.duration,
            "model": self.model,
            "sigma_linear": self.sigma,
            "levels": list(self.levels),
            "defensive": self.defensive,
            "effective_sample_size": self.effective_sample_size,
            "plain_runs": self.plain_runs,
            "points": [p.to_dict() for p in self.points],
        }

    def summary(self) -> str:
        def iv(i: Interval) -> str:
            return f"{i.estimate:.3e} [{i.low:.3e}, {i.high:.3e}]"

        lines = [
            f"tail campaign: {self.runs} runs ({self.plain_runs} over the plain surface), "
            f"{self.model}, {self.speed:g} m/s, {self.duration:g} s; "
            f"σ_lin = {self.sigma * 1e3:.4f} mm, "
            f"levels β = {', '.join(f'{b:.2f}' for b in self.levels)}, "
            f"effective sample size {self.effective_sample_size:.1f} (of the weights alone; "
            "'vs plain': the variance plain sampling would have from as many runs over "
            "importance sampling's, from the same runs)",
            f"{'a (mm)':>8}  {'a/σ':>5}  {'P(|Δh|>a), importance':>36}  {'vs plain':>8}  "
            f"{'plain':>36}  {'linear exact':>12}  {'P(max|Δh|>a), importance':>36}  "
            f"{'vs plain':>8}",
        ]
        for p in self.points:
            lines.append(
                f"{p.threshold * 1e3:8.3f}  {p.threshold / self.sigma:5.2f}  "
                f"{iv(p.exceedance):>36}  {_times(p.efficiency):>8}  "
                f"{iv(p.plain_exceedance):>36}  {p.linear_exact:12.3e}  "
                f"{iv(p.max_exceedance):>36}  {_times(p.max_efficiency):>8}"
            )
        return "\n".join(lines)

    def inefficient(self) -> list[float]:
        """The thresholds (m) at which importance sampling's P(|Δh| > a) is not better
        than plain sampling from as many runs (``efficiency`` ≤ 1)."""
        return [p.threshold for p in self.points if p.efficiency <= 1.0]

    def __repr__(self) -> str:
        return (
            f"TailResult(runs={self.runs}, model={self.model!r}, thresholds="
            f"{[round(p.threshold * 1e3, 3) for p in self.points]} mm)"
        )

    def _figure(self, path: str | os.PathLike[str] | None, **options: Any) -> Any:
        """The exceedance curve: P(|Δh| > a) and P(max |Δh| > a) against a, with intervals,
        beside the plain estimates and the linear model's exact answer."""
        return plot_tails(self, None if path is None else Path(path), **options)

    def variables(self) -> Variables:
        """One row per threshold (m): each estimate with its interval, and the linear
        model's exact probability."""
        data = {
            "linear_exact": Variable(
                ("threshold",), np.array([p.linear_exact for p in self.points]), "1"
            )
        }
        for name in ("exceedance", "max_exceedance", "plain_exceedance", "plain_max_exceedance"):
            for part in ("estimate", "low", "high", "stderr"):
                values = np.array([getattr(getattr(p, name), part) for p in self.points])
                data[f"{name}_{part}"] = Variable(("threshold",), values, "1")
        for name in ("efficiency", "max_efficiency"):
            values = np.array([getattr(p, name) for p in self.points])
            data[name] = Variable(("threshold",), values, "1")
        thresholds = np.array([p.threshold for p in self.points])
        return Variables(data, {"threshold": ("threshold", thresholds, {"units": "m"})})

    def provenance(self) -> dict[str, str | int | float]:
        return {
            **super().provenance(),
            **{k: v for k, v in self.to_dict().items() if isinstance(v, (str, int, float))},
        }

    def html_tables(self) -> list[Table]:
        def iv(i: Interval) -> str:
            return f"{i.estimate:.4g} [{i.low:.4g}, {i.high:.4g}]"

        settings = [
            ["runs", self.runs, ""], ["plain runs", self.plain_runs, ""],
            ["seed", self.seed, ""], ["model", self.model, ""],
            ["speed", self.speed, "m/s"], ["duration", self.duration, "s"],
            ["σ of the linear Δh", self.sigma, "m"],
            ["effective sample size", self.effective_sample_size, ""],
        ]  # fmt: skip
        rows = [
            [p.threshold, iv(p.exceedance), _times(p.efficiency), iv(p.plain_exceedance),
             p.linear_exact, iv(p.max_exceedance), _times(p.max_efficiency)]
            for p in self.points
        ]  # fmt: skip
        header = ["a [m]", "P(|Δh|>a)", "vs plain", "plain", "linear exact", "P(max|Δh|>a)",
                  "vs plain"]  # fmt: skip
        return [facts("tail campaign", settings), Table("exceedance (95 %)", header, rows)]


def _times(x: float) -> str:
    return f"{x:.3g}×" if math.isfinite(x) else ("∞" if x > 0 else "—")


def probability(iv: Interval) -> Interval:
    """``iv`` of a probability: the estimate projected onto [0, 1], the interval
    re-centred on it and clipped (:func:`tillvib.campaign_stats.projected`: the estimate
    stays inside its interval, the coverage is kept). An importance-sampling mean of
    w·1{max > a} exceeds 1 when the runs' weights happen to average above 1."""
    return projected(iv, 0.0, 1.0)


def efficiency(weighted: np.ndarray, w: np.ndarray, f: np.ndarray) -> float:
    """Importance sampling's efficiency against plain sampling for E[f], from the same
    runs: the plain estimator's per-run variance under the field's own surface,
    E[f²] − E[f]², estimated by the weighted means of w·f² and w·f, over the weighted
    estimator's per-run variance, the sample variance of ``weighted`` = w·f. Both
    estimators average as many runs, so the ratio is how many plain runs one weighted run
    is worth (the runs cost the same: the weight is one scalar linear pass). It uses the
    figure itself, unlike the effective sample size of the weights alone, which depends
    only on the linear response and cannot see the nonlinear model leave it. For an
    indicator (f² = f) the plain variance is p(1 − p) at the estimate p. NaN when
    neither estimator varies; infinite when only the plain one does."""
    if weighted.size < 2:
        return float("nan")
    p = float(np.mean(weighted))
    plain = max(0.0, float(np.mean(w * f * f)) - p * p)
    var = float(np.var(weighted, ddof=1))
    if var > 0.0:
        return plain / var
    return math.inf if plain > 0.0 else float("nan")


@dataclass(frozen=True)
class TailCrossings:
    """The kind of :func:`tail_campaign` (a :class:`tillvib.runner.Kind`): each run's
    likelihood ratio, level, largest |Δh| and counted samples above each of the
    campaign's thresholds."""

    thresholds: int
    threads: int | None = None
    name: str = "tail_campaign"

    @property
    def row_bytes(self) -> int:
        return 8 * (4 + self.thresholds)

    def parameters(self, campaign: Campaign) -> dict[str, Any]:
        return {**campaign.parameters(), "kind": KIND}

    def shard(
        self,
        campaign: Campaign,
        start: int,
        stop: int,
        progress: Callable[[int], object] | None,
    ) -> dict[str, np.ndarray]:
        # the engine counts each run's samples above each threshold (its statistics):
        # no trace is recorded
        b = campaign.engine(self.threads).batch(
            campaign.seed, list(range(start, stop)), progress=progress
        )
        return {
            "run": np.asarray(b.runs, dtype=np.int64),
            "crossings": np.asarray(b.threshold_crossings, dtype=np.int64),
            "max_abs_depth_deviation": np.asarray(b.statistics["max_abs_depth_deviation"]),
            "log_weight": np.asarray(b.log_weights),
            "level": np.asarray(b.levels),
        }


def tail_campaign(
    implement: Any,
    field_spec: Any = None,
    speed: float | None = None,
    duration: float = Campaign.duration,
    runs: int = Campaign.runs,
    seed: int = Campaign.seed,
    *,
    thresholds: Sequence[float] | None = None,
    probabilities: Sequence[float] = DEFAULT_PROBABILITIES,
    levels: Sequence[float] | None = None,
    defensive: float = Campaign.importance_defensive,
    model: str = Campaign.model,
    dt: float | None = Campaign.dt,
    warmup: float | None = Campaign.warmup,
    threads: int | None = None,
    progress: bool = False,
    executor: concurrent.futures.Executor | None = None,
    shard_size: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    adapt: bool = False,
) -> TailResult:
    """Estimate P(|Δh| > a) and P(max |Δh| > a) over ``runs`` importance-sampled runs
    of ``implement`` over ``field_spec`` at ``speed``; or of a :class:`tillvib.Campaign`
    given alone as ``implement`` (its runs, seed, model, step and warm-up; the other
    arguments then are the tails' own).

    ``thresholds`` in m, or by default σ_lin·z(p) for the Gaussian two-sided
    ``probabilities``; ``levels`` (in σ_lin) default to the thresholds' own a/σ_lin of
    2.5 and above. The warm-up defaults to 20 time constants of the slowest mode (the
    run's linear response must have forgotten its start for the weights to be exact).
    The runs go through the one runner (:mod:`tillvib.runner`): ``executor``,
    ``shard_size``, ``checkpoint`` and ``progress`` as for :func:`tillvib.monte_carlo`,
    the same bits whatever they are.

    ``adapt``: first a pilot of max(50, runs/10) runs per scale c of
    :data:`ADAPT_SCALES` (runs ``runs`` … of the same seed, independent of the
    campaign's own and not part of its estimates) measures each threshold's efficiency
    against plain sampling with the levels c·β; each level then takes the scale that did
    best for the threshold nearest to it in a/σ (``extra["adaptation"]`` keeps the
    pilot's figures). It costs 4·max(50, runs/10) runs more.
    """

    given_campaign = implement if isinstance(implement, Campaign) else None
    if given_campaign is not None:
        implement, speed, duration = (
            given_campaign.implement,
            given_campaign.speed,
            given_campaign.duration,
        )
        runs, seed = given_campaign.runs, given_campaign.seed
    given = tail_inputs(
        implement,
        speed,
        duration,
        runs,
        seed,
        thresholds,
        probabilities,
        levels,
        defensive,
        progress,
    )
    runs, thresholds, probabilities = given["runs"], given["thresholds"], given["probabilities"]
    levels, defensive, progress = given["levels"], given["defensive"], given["progress"]
    # the weights come from the core's own linear pass: the control statistics are not used
    if given_campaign is not None:
        base = given_campaign.replace(control=False, thresholds=(), importance_levels=None)
    else:
        base = Campaign.of(
            given["implement"],
            field_spec,
            given["speed"],
            given["duration"],
            runs=runs,
            seed=given["seed"],
            model=model,
            dt=dt,
            warmup=warmup,
            control=False,
        )
    if runs < 2:
        raise invalid("runs", runs, "give at least 2 runs (the interval needs two)")
    # σ_lin first: the levels and the default thresholds are in its units
    probe = base.replace(importance_levels=(1.0,)).engine(threads)
    sigma = float(probe.importance_sigma or float("nan"))
    if thresholds is None:
        for p in probabilities:
            if not (0.0 < p < 1.0):
                raise invalid("probabilities", p, "each must be a probability in (0, 1)")
        a = [sigma * _z(p) for p in probabilities]
    else:
        a = [float(x) for x in thresholds]
        for x in a:
            if not (math.isfinite(x) and x > 0.0):
                raise invalid(
                    "thresholds", x, "each threshold must be a positive depth deviation, m"
                )
    if not a:
        raise invalid("thresholds", thresholds, "give at least one threshold")
    a = sorted(a)
    lv = tuple(levels) if levels is not None else tuple(x / sigma for x in a if x / sigma >= 2.5)
    if not lv:
        lv = (a[-1] / sigma,)
    if not isinstance(adapt, bool):
        raise invalid("adapt", adapt, "give True (a pilot chooses the levels) or False")
    adaptation: dict[str, Any] | None = None
    if adapt:
        try:
            lv, adaptation = _adapt(base, lv, defensive, a, sigma, runs, threads)
        except TillvibError as err:
            raise tail_level_error(err, levels is not None, a, sigma) from None
    try:
        campaign = base.replace(
            importance_levels=lv, importance_defensive=defensive, thresholds=tuple(a)
        )
        sim = campaign.engine(threads)
    except TillvibError as err:
        raise tail_level_error(err, levels is not None, a, sigma) from None
    a = list(campaign.thresholds)
    kind = TailCrossings(thresholds=len(a), threads=threads)
    out = runner.run(
        campaign,
        kind,
        executor=executor,
        shard_size=shard_size,
        checkpoint=checkpoint,
        progress=progress,
    )
    counted = sim.counted_samples

    def column(key: str) -> np.ndarray:
        return np.concatenate([shard[key] for _, _, shard in out.shards])

    fractions = column("crossings") / counted
    maxima = column("max_abs_depth_deviation")
    log_w = column("log_weight")
    level = column("level")
    w = np.exp(log_w)
    plain = level == 0.0
    points = []
    for j, x in enumerate(a):
        f_j = fractions[:, j]
        above = (maxima > x).astype(np.float64)
        exc = mean_interval(w * f_j)
        mx = mean_interval(w * above)
        any_plain = int(np.sum(maxima[plain] > x))
        plain_runs = int(plain.sum())
        share = share_interval(any_plain, plain_runs)
        plain_exc = fraction_with_bound(fractions[plain, j], share)
        lin = (
            base.replace(model="linear", dt=sim.dt, warmup=sim.warmup, tolerance=x, control=True)
            .engine()
            .control_expectations()
        )
        points.append(
            TailPoint(
                threshold=x,
                exceedance=probability(exc),
                max_exceedance=probability(mx),
                plain_exceedance=plain_exc,
                plain_max_exceedance=share,
                linear_exact=lin.exceedance_fraction,
                efficiency=efficiency(w * f_j, w, f_j),
                max_efficiency=efficiency(w * above, w, above),
            )
        )
    ess = float(w.sum() ** 2 / np.square(w).sum())
    result = TailResult(
        points=points,
        runs=runs,
        seed=campaign.seed,
        speed=campaign.speed,
        duration=campaign.duration,
        model=campaign.model,
        sigma=sigma,
        levels=lv,
        defensive=campaign.importance_defensive,
        effective_sample_size=ess,
        plain_runs=int(plain.sum()),
        log_weights=log_w,
        extra={
            "dt": sim.dt,
            "warmup": sim.warmup,
            "counted_samples": counted,
            # per run: the time fraction above each threshold, the largest |Δh|
            "fractions": fractions,
            "maxima": maxima,
            "wall_time": out.wall_time,
            "computed_runs": out.computed_runs,
            **({} if adaptation is None else {"adaptation": adaptation}),
        },
    )
    worse = result.inefficient()
    if worse:
        warnings.warn(
            "importance sampling is not better than plain sampling from as many runs for "
            "P(|Δh| > a) at a = "
            + ", ".join(
                f"{p.threshold * 1e3:.3g} mm ({_times(p.efficiency)})"
                for p in result.points
                if p.threshold in worse
            )
            + ": the proposal, the linear model's design points at the levels "
            f"{', '.join(f'{b:.2f}' for b in result.levels)} σ, does not fit there (on a "
            "rough field the nonlinear response leaves the linear one; at a level the "
            "depth often leaves, plain runs see it anyway). The estimates stay unbiased "
            "and their intervals honest; plain runs (tillvib.monte_carlo) would have done "
            "as well there",
            EstimatorWarning,
            stacklevel=2,
        )
    return result


def _adapt(
    base: Campaign,
    levels: tuple[float, ...],
    defensive: float,
    thresholds: list[float],
    sigma: float,
    runs: int,
    threads: int | None,
) -> tuple[tuple[float, ...], dict[str, Any]]:
    """The pilot of ``tail_campaign(adapt=True)``: the levels scaled by each of
    :data:`ADAPT_SCALES`, max(50, runs/10) runs each (run indices from ``runs`` on),
    each threshold's :func:`efficiency` of P(|Δh| > a). Each level β then takes the
    scale that did best for the threshold nearest to it in a/σ."""
    pilot = max(50, runs // 10)
    table: list[list[float]] = []
    for c in ADAPT_SCALES:
        campaign = base.replace(
            importance_levels=tuple(c * b for b in levels),
            importance_defensive=defensive,
            thresholds=tuple(thresholds),
        )
        sim = campaign.engine(threads)
        b = sim.batch(campaign.seed, list(range(runs, runs + pilot)))
        w = np.exp(np.asarray(b.log_weights))
        fr = np.asarray(b.threshold_crossings) / sim.counted_samples
        table.append([efficiency(w * fr[:, j], w, fr[:, j]) for j in range(fr.shape[1])])
    effs = np.nan_to_num(np.asarray(table), nan=0.0, posinf=1e300)
    best = [ADAPT_SCALES[int(np.argmax(effs[:, j]))] for j in range(len(thresholds))]
    z = np.asarray(thresholds) / sigma
    scales = [best[int(np.argmin(np.abs(z - b)))] for b in levels]
    chosen = tuple(c * b for c, b in zip(scales, levels, strict=True))
    return chosen, {
        "scales": list(ADAPT_SCALES),
        "pilot_runs": pilot,
        "efficiencies": table,
        "best_scale": best,
        "levels": list(chosen),
    }
