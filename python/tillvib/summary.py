"""Typed summaries of a Monte-Carlo campaign (:meth:`tillvib.MonteCarloResult.summary`).

Every figure is an :class:`Estimate`: a point estimate, its 95 % interval, standard
error, the method that made the interval and the figure's unit, the units taken from
where each figure is defined (the per-run statistics' from ``tillvib._core.STATISTICS``,
the campaign settings' from :data:`tillvib.montecarlo.CAMPAIGN_UNITS`). ``to_dict()``
gives the JSON of ``report.json`` (its ``statistics`` section). Reading a summary like
a dict (``summary()["exceedance"]``) still works for one release, with a
:class:`DeprecationWarning`; the renamed keys (:mod:`tillvib.names`) too.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tillvib import _core
from tillvib import campaign_stats as cs
from tillvib.names import RENAMED_SUMMARY_KEYS, deprecated
from tillvib.step_check import StepError

__all__ = [
    "BOUNDED",
    "DELTA_RMS",
    "STUDENT_T",
    "WILSON",
    "ControlVariates",
    "Estimate",
    "Exceedance",
    "FigureSummary",
    "LinearReference",
    "MonteCarloSummary",
    "RollerSummary",
    "unit_of",
]

#: The methods an :class:`Estimate`'s interval comes from.
STUDENT_T = "Student t over runs"
WILSON = "Wilson score over runs"
BOUNDED = "Wilson bound of the share of runs with the event (no run showed it)"
DELTA_RMS = "Student t over runs on the mean squares, through the square root"
CLIPPED_T = "Student t over runs, clipped to [0, 1]"

_UNITS: dict[str, str] = {s.name: s.unit for s in _core.STATISTICS}


def unit_of(name: str) -> str:
    """The unit of the per-run statistic ``name`` (``tillvib._core.STATISTICS``)."""
    return _UNITS[name]


@dataclass(frozen=True)
class Estimate:
    """A point estimate with its 95 % interval [low, high], its standard error, the
    method of the interval and the unit of all four."""

    estimate: float
    low: float
    high: float
    stderr: float
    method: str
    unit: str

    @classmethod
    def of(cls, interval: Any, method: str, unit: str) -> Estimate:
        """From a :class:`tillvib.campaign_stats.Interval` (or anything with its four
        fields, a mapping included)."""
        get = interval.__getitem__ if isinstance(interval, Mapping) else interval.__getattribute__
        return cls(
            float(get("estimate")), float(get("low")), float(get("high")), float(get("stderr")),
            method, unit,
        )  # fmt: skip

    @classmethod
    def fraction(cls, interval: cs.Interval, unit: str) -> Estimate:
        """A pooled time fraction of :func:`tillvib.campaign_stats.fraction_with_bound`:
        the Wilson bound where no run showed the event, else the clipped t interval."""
        return cls.of(interval, BOUNDED if interval.estimate == 0.0 else CLIPPED_T, unit)

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimate": self.estimate,
            "low": self.low,
            "high": self.high,
            "stderr": self.stderr,
            "method": self.method,
            "unit": self.unit,
        }


@dataclass(frozen=True)
class FigureSummary:
    """A per-run figure over the runs: its mean with the Student t interval, the
    standard deviation, extremes and quantiles of the per-run values."""

    name: str
    mean: Estimate
    std: float
    min: float
    max: float
    quantiles: Mapping[str, float]

    @property
    def unit(self) -> str:
        return self.mean.unit

    @classmethod
    def of(cls, name: str, values: np.ndarray, unit: str | None = None) -> FigureSummary:
        d = cs.figure_summary(values)
        mean = Estimate(
            float(d["mean"]),  # type: ignore[arg-type]
            float(d["ci_low"]),  # type: ignore[arg-type]
            float(d["ci_high"]),  # type: ignore[arg-type]
            float(d["stderr"]),  # type: ignore[arg-type]
            STUDENT_T,
            unit_of(name) if unit is None else unit,
        )
        q: Mapping[str, float] = d["quantiles"]  # type: ignore[assignment]
        return cls(name, mean, float(d["std"]), float(d["min"]), float(d["max"]), dict(q))  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mean": self.mean.estimate,
            "ci_low": self.mean.low,
            "ci_high": self.mean.high,
            "stderr": self.mean.stderr,
            "std": self.std,
            "min": self.min,
            "max": self.max,
            "quantiles": dict(self.quantiles),
            "unit": self.unit,
        }


@dataclass(frozen=True)
class RollerSummary:
    """One roller's figures: its pooled lift-off time fraction, the share of runs with a
    lift-off, and its per-roller per-run figures by name."""

    roller: str
    liftoff_fraction: Estimate
    runs_with_liftoff: Estimate
    figures: Mapping[str, FigureSummary]

    def __getattr__(self, name: str) -> FigureSummary:
        figures = self.__dict__.get("figures", {})
        if name in figures:
            return figures[name]  # type: ignore[no-any-return]
        raise AttributeError(name)

    @property
    def per_run(self) -> FigureSummary:
        """The per-run lift-off fractions over the runs (as :attr:`Exceedance.per_run`)."""
        return self.figures["liftoff_fraction"]

    def to_dict(self) -> dict[str, Any]:
        """The pooled ``liftoff_fraction``, ``runs_with_liftoff``, the per-run lift-off
        fractions as ``per_run`` and every other per-roller figure by name."""
        return {
            "liftoff_fraction": self.liftoff_fraction.to_dict(),
            "runs_with_liftoff": self.runs_with_liftoff.to_dict(),
            "per_run": self.per_run.to_dict(),
            **{k: f.to_dict() for k, f in self.figures.items() if k != "liftoff_fraction"},
        }

    def _legacy(self) -> dict[str, Any]:
        """The section as the nested-dict summary had it: ``liftoff_fraction`` the per-run
        figure, the pooled fraction under its old name ``liftoff_share``."""
        out = _untyped(
            {
                "runs_with_liftoff": self.runs_with_liftoff.to_dict(),
                **{k: f.to_dict() for k, f in self.figures.items()},
            }
        )
        return _Renamed(out, {"liftoff_share": ("liftoff_fraction", self.liftoff_fraction)})


@dataclass(frozen=True)
class Exceedance:
    """|Δh| beyond the tolerance: the pooled time fraction, the share of runs ever
    beyond it, and the per-run fractions over the runs."""

    tolerance: float
    exceedance_fraction: Estimate
    runs_exceeding: Estimate
    per_run: FigureSummary

    def to_dict(self) -> dict[str, Any]:
        return {
            "tolerance": self.tolerance,
            "exceedance_fraction": self.exceedance_fraction.to_dict(),
            "runs_exceeding": self.runs_exceeding.to_dict(),
            "per_run": self.per_run.to_dict(),
        }


@dataclass(frozen=True)
class LinearReference:
    """The analytic σ of the linear model beside the campaign's pooled RMS, its variance
    split by source, the nonlinearity's paired share of the RMS (``same_surfaces``,
    with controls); or ``error``, why there is none."""

    analytic_sigma: float = math.nan
    pooled_rms: Estimate | None = None
    standard_errors_apart: float = math.nan
    comparable: bool = False
    split: Mapping[str, float] = field(default_factory=dict)
    same_surfaces: cs.PairedDifference | None = None
    error: str = ""

    def to_dict(self) -> dict[str, Any]:
        if self.error or self.pooled_rms is None:
            return {"error": self.error}
        r = self.pooled_rms
        out: dict[str, Any] = {
            "analytic_sigma": self.analytic_sigma,
            "monte_carlo_rms": r.estimate,
            "ci_low": r.low,
            "ci_high": r.high,
            "stderr": r.stderr,
            "standard_errors_apart": self.standard_errors_apart,
            "comparable": self.comparable,
            **self.split,
        }
        if self.same_surfaces is not None:
            out["same_surfaces"] = self.same_surfaces.to_dict()
        return out


@dataclass(frozen=True)
class ControlVariates:
    """The control-variate estimates (:mod:`tillvib.control_variates`) beside the plain
    ones, by figure; or, ``enabled`` False, the ``reason`` there are none."""

    enabled: bool
    reason: str = ""
    estimator: str = ""
    estimates: Mapping[str, Estimate] = field(default_factory=dict)
    liftoff_fraction: Mapping[str, Estimate] = field(default_factory=dict)
    variance_reduction: Mapping[str, float] = field(default_factory=dict)
    """(plain stderr / control-variate stderr)² of each of :attr:`estimates`."""
    raw: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, d: Mapping[str, Any], units: Mapping[str, str]) -> ControlVariates:
        """From :meth:`tillvib.MonteCarloResult.control_variates`' dict."""
        if not d.get("enabled"):
            return cls(False, reason=str(d.get("reason", "")), raw=dict(d))
        estimates = {
            k: Estimate.of(d[k], str(d[k].get("method", "")), units[k])
            for k in ("mean_square", "rms_depth_deviation", "exceedance_fraction")
        }
        lift = {
            r: Estimate.of(v, str(v.get("method", "")), units["liftoff_fraction"])
            for r, v in d["liftoff_fraction"].items()
        }
        reduction = {k: float(d[k]["variance_reduction"]) for k in estimates}
        return cls(True, "", str(d.get("estimator", "")), estimates, lift, reduction, dict(d))

    def to_dict(self) -> dict[str, Any]:
        return dict(self.raw)


def _untyped(value: Any) -> Any:
    """``value`` with the ``method`` and ``unit`` the typed intervals and figures added
    removed (the nested-dict summary had neither)."""
    if isinstance(value, dict):
        typed = "estimate" in value or "quantiles" in value
        return {k: _untyped(v) for k, v in value.items() if not (typed and k in ("method", "unit"))}
    return value


def _dict_access(what: str) -> None:
    warnings.warn(
        f"{what}: reading a summary as a dict is deprecated and goes in the next release; "
        "use its attributes (summary().pooled_rms, .exceedance_fraction, .rollers[...]) "
        "or summary().to_dict()",
        DeprecationWarning,
        stacklevel=3,
    )


class _Renamed(dict):  # type: ignore[type-arg]
    """A deprecated dict view of a summary section: a renamed key (``old → (new,
    estimate)``) gives the figure under its new name with a :class:`DeprecationWarning`."""

    def __init__(self, data: Mapping[str, Any], renamed: Mapping[str, tuple[str, Estimate]]):
        super().__init__(data)
        self._renamed = dict(renamed)

    def __missing__(self, key: str) -> Any:
        if key not in self._renamed:
            raise KeyError(key)
        new, value = self._renamed[key]
        deprecated(key, new, "summary key")
        return _untyped(value.to_dict())


@dataclass(frozen=True, eq=False)
class MonteCarloSummary:
    """What :meth:`tillvib.MonteCarloResult.summary` returns: every figure of a campaign
    over its runs (runs as the independent units), typed."""

    tillvib_version: str
    interval: str
    campaign: Mapping[str, Any]
    dt: float
    warmup: float
    samples_per_run: int
    mean_depth_deviation: FigureSummary
    rms_depth_deviation: FigureSummary
    max_abs_depth_deviation: FigureSummary
    pooled_rms: Estimate
    exceedance: Exceedance
    rollers: Mapping[str, RollerSummary]
    linear_reference: LinearReference
    control_variates: ControlVariates
    spectrum_freq: np.ndarray
    mean_psd: np.ndarray
    spectrum_runs: int
    histogram_edges: np.ndarray
    histogram_counts: np.ndarray
    wall_time: float
    throughput: float
    step_error: StepError = field(default_factory=lambda: StepError(False, "not computed"))
    """The discretisation error of the headline figures (:mod:`tillvib.step_check`)."""

    @property
    def exceedance_fraction(self) -> Estimate:
        """The pooled time fraction with |Δh| > tolerance."""
        return self.exceedance.exceedance_fraction

    def to_dict(self) -> dict[str, Any]:
        """The dict of ``report.json``'s ``statistics`` (numpy arrays as they are)."""
        return {
            "tillvib_version": self.tillvib_version,
            "interval": self.interval,
            "campaign": dict(self.campaign),
            "dt": self.dt,
            "warmup": self.warmup,
            "samples_per_run": self.samples_per_run,
            "depth_deviation": {
                "mean": self.mean_depth_deviation.to_dict(),
                "rms": self.rms_depth_deviation.to_dict(),
                "max_abs": self.max_abs_depth_deviation.to_dict(),
                "pooled_rms": self.pooled_rms.to_dict(),
            },
            "exceedance": self.exceedance.to_dict(),
            "rollers": {r: s.to_dict() for r, s in self.rollers.items()},
            "linear_reference": self.linear_reference.to_dict(),
            "control_variates": self.control_variates.to_dict(),
            "spectrum": {
                "freq": self.spectrum_freq,
                "mean_psd": self.mean_psd,
                "runs": self.spectrum_runs,
            },
            "histogram": {"edges": self.histogram_edges, "counts": self.histogram_counts},
            "wall_time": self.wall_time,
            "throughput": self.throughput,
            "step_error": self.step_error.to_dict(),
        }

    # --- the deprecated dict access of the nested-dict summary (one release)
    def _legacy(self) -> dict[str, Any]:
        """The nested dicts :meth:`summary` returned before it was typed, exactly."""
        d = {k: _untyped(v) if k != "control_variates" else v for k, v in self.to_dict().items()}
        e = {k: v for k, v in d["exceedance"].items() if k != "exceedance_fraction"}
        renamed = RENAMED_SUMMARY_KEYS["exceedance"]
        d["exceedance"] = _Renamed(
            e, {old: (new, self.exceedance_fraction) for old, new in renamed.items()}
        )
        d["rollers"] = {r: s._legacy() for r, s in self.rollers.items()}
        return d

    def __getitem__(self, key: str) -> Any:
        _dict_access(f'summary()["{key}"]')
        return self._legacy()[key]

    def get(self, key: str, default: Any = None) -> Any:
        _dict_access(f"summary().get({key!r})")
        return self._legacy().get(key, default)

    def keys(self) -> list[str]:
        return list(self.to_dict())

    def __contains__(self, key: object) -> bool:
        return key in self.to_dict()

    def __iter__(self) -> Iterator[str]:
        _dict_access("iterating a summary")
        return iter(self.to_dict())
