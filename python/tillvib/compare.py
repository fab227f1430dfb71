"""Paired comparisons: two campaigns over the same runs, and each figure's difference with
its own interval (common random numbers, docs/montecarlo.md "Paired comparisons").

Run ``r`` of seed ``s`` draws the same random numbers whatever the implement, the speed
or the field (docs/model.md §3.5), so two campaigns with the same ``runs`` and ``seed``
are *paired*: their run ``r`` rode related surfaces. The difference ``b − a`` of a
figure then gets its interval from the per-run paired differences
(:mod:`tillvib.campaign_stats`, ``paired_*``), which is narrower than the two sides'
intervals suggest whenever the per-run values are correlated; the unpaired interval and
the ratio of the widths are reported beside it.

The two campaigns are ordinary :func:`tillvib.monte_carlo` calls (shards, executors,
checkpoints and validation are its own); this module only pairs and reports them.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import _core
from tillvib import campaign_stats as cs
from tillvib import validate as check
from tillvib._core import TillvibError
from tillvib.campaign import Campaign
from tillvib.errors import _facts, invalid, missing, unknown
from tillvib.montecarlo import MonteCarloResult, monte_carlo
from tillvib.paths import flatten
from tillvib.results import Result, Table, Variable, Variables, facts
from tillvib.simulate import ROLLERS

__all__ = ["FIGURES", "Comparison", "Difference", "compare", "paired"]

#: The settings a side of a comparison may set: the fields of :class:`tillvib.Campaign`
#: a Monte-Carlo campaign uses.
SETTINGS = tuple(
    f.name
    for f in dataclasses.fields(Campaign)
    if f.name not in ("thresholds", "importance_levels", "importance_defensive")
)
#: Settings both sides must share: they select the random numbers.
COMMON = ("runs", "seed")

_POOLED_RMS = "rms_depth_deviation"
_FRACTIONS = ("exceedance_fraction", "liftoff_fraction")


@dataclass(frozen=True)
class _Figure:
    name: str  # e.g. "liftoff_fraction_front"
    statistic: str  # its column of the per-run table
    roller: int | None
    unit: str
    estimator: str


def _figures() -> tuple[_Figure, ...]:
    out = []
    for s in _core.STATISTICS:
        if s.name == _POOLED_RMS:
            how = "pooled RMS √(mean over runs of m), m each run's mean square; delta method"
        elif s.name in _FRACTIONS:
            how = "pooled time fraction (mean over runs); Wilson bound when no run shows it"
        else:
            how = "mean over runs"
        if s.per_roller:
            for j, roller in enumerate(ROLLERS):
                out.append(_Figure(f"{s.name}_{roller}", s.name, j, s.unit, how))
        else:
            out.append(_Figure(s.name, s.name, None, s.unit, how))
    return tuple(out)


_FIGURE_LIST = _figures()
#: The figures a comparison reports, from the engine's per-run statistics
#: (``_core.STATISTICS``; a per-roller one as ``<name>_front`` and ``<name>_rear``).
FIGURES: tuple[str, ...] = tuple(f.name for f in _FIGURE_LIST)
_BY_NAME = {f.name: f for f in _FIGURE_LIST}


@dataclass(frozen=True)
class Difference(cs.PairedDifference):
    """One figure of a :class:`Comparison`: the :class:`~tillvib.campaign_stats.PairedDifference`
    of its two sides — each side's estimate with its 95 % interval (as
    :meth:`MonteCarloResult.summary` reports it), the difference ``b − a`` with its
    paired interval, the interval it would have without pairing, their correlation and
    widths' ratio — with the figure's name, unit and estimator."""

    figure: str
    unit: str
    estimator: str

    @property
    def significant(self) -> bool:
        """Whether the paired interval excludes 0."""
        return not self.difference.contains(0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "figure": self.figure,
            "unit": self.unit,
            "estimator": self.estimator,
            **super().to_dict(),
        }


def figure_difference(a: MonteCarloResult, b: MonteCarloResult, name: str) -> Difference:
    """The :class:`Difference` of figure ``name`` (one of :data:`FIGURES`) between two
    campaigns over the same runs (checked by :func:`paired`)."""
    return table_difference(a.table, b.table, name, a.tolerance, b.tolerance)


def table_difference(
    a: Mapping[str, np.ndarray],
    b: Mapping[str, np.ndarray],
    name: str,
    tolerance_a: float,
    tolerance_b: float,
) -> Difference:
    """:func:`figure_difference` from two per-run tables (:attr:`MonteCarloResult.table`)
    of the same runs, each side's depth tolerance (m) deciding which runs count as
    exceeding it (the bound of an exceedance fraction no run shows)."""
    fig = _BY_NAME.get(name)
    if fig is None:
        raise _facts(unknown("figures", FIGURES), value=repr(name))

    def column(t: Mapping[str, np.ndarray]) -> np.ndarray:
        col = np.asarray(t[fig.statistic], dtype=np.float64)
        return col if fig.roller is None else col[:, fig.roller]

    x, y = column(a), column(b)
    if fig.statistic == _POOLED_RMS:
        p = cs.paired_rms_difference(x, y)
    elif fig.statistic in _FRACTIONS:

        def any_share(t: Mapping[str, np.ndarray], values: np.ndarray, tol: float) -> cs.Interval:
            # exactly the bound MonteCarloResult.summary() puts on the same figure
            if fig.statistic == "exceedance_fraction":
                hits = np.asarray(t["max_abs_depth_deviation"]) > tol
            else:
                hits = values > 0
            return cs.share_interval(int(np.count_nonzero(hits)), values.size)

        p = cs.paired_fraction_difference(
            x, y, any_share(a, x, tolerance_a), any_share(b, y, tolerance_b)
        )
    else:
        p = cs.paired_mean_difference(x, y)
    return Difference(
        p.a, p.b, p.difference, p.unpaired, p.correlation, name, fig.unit, fig.estimator
    )


def changed_settings(a: MonteCarloResult, b: MonteCarloResult) -> dict[str, tuple[Any, Any]]:
    """Every campaign parameter (implement, field, campaign; dotted paths) whose value
    differs between the two sides, as (a's, b's); a key one side lacks shows ``None``."""
    fa, fb = flatten(a.parameters), flatten(b.parameters)
    keys = list(dict.fromkeys([*fa, *fb]))
    return {k: (fa.get(k), fb.get(k)) for k in keys if fa.get(k) != fb.get(k)}


@dataclass(frozen=True)
class Comparison(Result):
    """The outcome of :func:`compare` (or :func:`paired`): two campaigns over the same
    ``runs`` of ``seed``, the settings where they differ, and a :class:`Difference` per
    figure (``comparison["rms_depth_deviation"]``). Differences are ``b − a``.

    Its table (``to_pandas``, ``to_xarray``) has one row per figure; ``save`` keeps both
    campaigns whole. It has no plot of its own: each side's campaign figure is
    ``comparison.a.plot()`` / ``comparison.b.plot()``, and the differences are a table."""

    no_plot = (
        "plot a side (comparison.a.plot(), comparison.b.plot()); the differences are its table"
    )

    a: MonteCarloResult = field(repr=False)
    b: MonteCarloResult = field(repr=False)
    differences: dict[str, Difference] = field(repr=False)
    changed: dict[str, tuple[Any, Any]]

    @property
    def runs(self) -> int:
        return self.a.runs

    @property
    def seed(self) -> int:
        return self.a.seed

    @property
    def figures(self) -> list[str]:
        return list(self.differences)

    def __getitem__(self, figure: str) -> Difference:
        if figure not in self.differences:
            raise unknown("figure", list(self.differences))
        return self.differences[figure]

    def __repr__(self) -> str:
        changed = ", ".join(f"{k}: {va!r} → {vb!r}" for k, (va, vb) in self.changed.items())
        head = f"Comparison(runs={self.runs}, seed={self.seed}, changed={{{changed}}}"
        if _POOLED_RMS in self.differences:
            d = self.differences[_POOLED_RMS]
            head += (
                f", Δ rms_depth_deviation={d.difference.estimate:.4g} m "
                f"[{d.difference.low:.4g}, {d.difference.high:.4g}], "
                f"width ratio {d.width_ratio:.3g}"
            )
        return head + ")"

    def to_dict(self) -> dict[str, Any]:
        """Everything as plain JSON-able values: the runs and seed, the changed settings,
        the interval's definition, each side's campaign and each figure's difference."""
        return {
            "runs": self.runs,
            "seed": self.seed,
            "interval": cs.PAIRED_INTERVAL_NAME,
            "changed": {k: [va, vb] for k, (va, vb) in self.changed.items()},
            "campaign_a": self.a.campaign,
            "campaign_b": self.b.campaign,
            "wall_time": self.a.wall_time + self.b.wall_time,
            "figures": {name: d.to_dict() for name, d in self.differences.items()},
        }

    def variables(self) -> Variables:
        """One row per figure: a's, b's and the paired difference's estimate and
        interval, the unpaired interval, the correlation, the widths' ratio."""
        diffs = list(self.differences.values())
        data: dict[str, Variable] = {}
        for side in ("a", "b", "difference", "unpaired"):
            for part in ("estimate", "low", "high", "stderr"):
                values = np.array([getattr(getattr(d, side), part) for d in diffs])
                data[f"{side}_{part}"] = Variable(("figure",), values)
        for name in ("correlation", "width_ratio", "significant"):
            data[name] = Variable(("figure",), np.array([getattr(d, name) for d in diffs]))
        data["unit"] = Variable(("figure",), np.array([d.unit for d in diffs]))
        return Variables(data, {"figure": np.array(self.figures)})

    def provenance(self) -> dict[str, str | int | float]:
        return {**super().provenance(), "runs": self.runs, "seed": self.seed}

    def html_tables(self) -> list[Table]:
        def iv(i: cs.Interval) -> str:
            return f"{i.estimate:.4g} [{i.low:.4g}, {i.high:.4g}]"

        changed = [[k, f"a = {va!r}, b = {vb!r}", ""] for k, (va, vb) in self.changed.items()]
        head = [["runs", self.runs, ""], ["seed", self.seed, ""], *changed]
        rows = [
            [d.figure, iv(d.a), iv(d.b), iv(d.difference), d.width_ratio, d.unit]
            for d in self.differences.values()
        ]
        header = ["figure", "a", "b", "b − a (paired)", "width ratio", "unit"]
        return [facts("paired comparison", head), Table("differences (95 %)", header, rows)]

    def summary(self) -> str:
        """A plain-text report: what differs, then per figure a's and b's estimates with
        their intervals, b − a with its paired interval, the unpaired half-width and the
        ratio of the widths."""
        lines = [
            f"paired comparison over runs 0 … {self.runs - 1} of seed {self.seed} "
            "(differences are b − a; 95 % intervals)"
        ]
        for k, (va, vb) in self.changed.items():
            lines.append(f"  {k}: a = {va!r}, b = {vb!r}")
        if not self.changed:
            lines.append("  the two sides are the same campaign")

        def iv(i: cs.Interval) -> str:
            return f"{i.estimate:.4g} [{i.low:.4g}, {i.high:.4g}]"

        rows = [["figure", "unit", "a", "b", "b − a (paired)", "unpaired ±", "ratio"]]
        for d in self.differences.values():
            half = (d.unpaired.high - d.unpaired.low) / 2
            rows.append(
                [
                    d.figure,
                    d.unit,
                    iv(d.a),
                    iv(d.b),
                    iv(d.difference) + (" *" if d.significant else ""),
                    f"{half:.3g}",
                    f"{d.width_ratio:.3g}",
                ]
            )
        widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
        for r in rows:
            lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        lines.append(
            "* the paired interval excludes 0. ratio: paired / unpaired interval width. "
            "RMS: delta method on the paired mean squares."
        )
        return "\n".join(lines)


def paired(
    a: MonteCarloResult, b: MonteCarloResult, figures: Sequence[str] | None = None
) -> Comparison:
    """The :class:`Comparison` of two finished campaigns, which must cover the same runs
    of the same seed (else a :class:`tillvib.ParameterError` naming ``b.runs`` or
    ``b.seed``). ``figures``: a subset of :data:`FIGURES` (default all)."""
    for name, side in (("a", a), ("b", b)):
        if not isinstance(side, MonteCarloResult):
            raise invalid(name, side, "must be a tillvib.MonteCarloResult (of tillvib.monte_carlo)")
    if b.seed != a.seed:
        raise invalid(
            "b.seed",
            b.seed,
            f"side a used seed {a.seed}: a paired comparison needs the same (seed, run) "
            f"indices on both sides; run both with seed={a.seed}",
        )
    if b.runs != a.runs or not np.array_equal(a.table["run"], b.table["run"]):
        raise invalid(
            "b.runs",
            b.runs,
            f"side a has runs 0 … {a.runs - 1}: a paired comparison needs the same runs on "
            f"both sides; run both with runs={a.runs}",
        )
    names = _figure_names(figures)
    if figures is not None:  # a figure asked for by name must exist on both sides
        for name in names:
            for label, side in (("a", a), ("b", b)):
                fig = _BY_NAME[name]
                col = np.asarray(side.table[fig.statistic], dtype=np.float64)
                if col.size and np.isnan(col).all():
                    raise invalid(
                        "figures",
                        name,
                        f"side {label} has no {name} (NaN in every run): the control "
                        "statistics exist only for nonlinear runs with control=True; "
                        "leave it out or run that side so",
                    )
    diffs = {name: figure_difference(a, b, name) for name in names}
    return Comparison(a, b, diffs, changed_settings(a, b))


def _figure_names(figures: Sequence[str] | None) -> list[str]:
    if figures is None:
        return list(FIGURES)
    if isinstance(figures, str):
        figures = [figures]
    if not isinstance(figures, Sequence) or not figures:
        raise invalid("figures", figures, f"give a list of names from {', '.join(FIGURES)}")
    for name in figures:
        if not isinstance(name, str) or name not in _BY_NAME:
            raise _facts(unknown("figures", FIGURES), value=repr(name))
    return list(dict.fromkeys(figures))


def _sets(side: Any, key: str) -> bool:
    """Whether a side given as a mapping sets ``key`` itself (it is then the one to blame)."""
    return isinstance(side, Mapping) and key in side


def _settings_of(result: MonteCarloResult) -> dict[str, Any]:
    spec = result.spec
    return {k: getattr(spec, k) for k in SETTINGS}


def _side(name: str, spec: Any) -> dict[str, Any] | MonteCarloResult:
    if isinstance(spec, MonteCarloResult):
        return spec
    if isinstance(spec, Campaign):  # every setting of the side, as a mapping
        return {k: getattr(spec, k) for k in SETTINGS}
    if not isinstance(spec, Mapping):
        raise invalid(
            name,
            spec,
            "give a mapping of the campaign settings of this side, e.g. {'speed': 3.33}, "
            "a tillvib.Campaign, or a finished tillvib.MonteCarloResult",
        )
    for key in spec:
        if key not in SETTINGS:
            raise unknown(f"{name}.{key}", SETTINGS)
    return dict(spec)


def compare(
    a: Mapping[str, Any] | Campaign | MonteCarloResult,
    b: Mapping[str, Any] | Campaign | MonteCarloResult,
    *,
    figures: Sequence[str] | None = None,
    executor: concurrent.futures.Executor | None = None,
    shard_size: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    progress: bool = False,
    **shared: Any,
) -> Comparison:
    """Runs two campaigns over the same runs of the same seed and compares them.

    ``a``, ``b``: each side's campaign settings that differ (a mapping of
    :data:`SETTINGS`: ``implement``, ``field``, ``speed``, ``duration``, ``runs``,
    ``seed``, ``model``, ``dt``, ``tolerance`` …), a whole :class:`tillvib.Campaign`, or a
    finished :class:`MonteCarloResult`. ``shared`` (keyword arguments, the same names): the
    settings of both sides; a side's own mapping overrides them, and a side given as a
    mapping beside a finished result starts from that result's settings. ``runs`` must
    be given and, like ``seed`` (default 0), be the same on both sides: they select the
    random numbers. ``executor``, ``shard_size``, ``progress``: as for
    :func:`monte_carlo`, which runs each side; ``checkpoint``: a directory holding each
    side's checkpoint (``a/``, ``b/``), so that an interrupted comparison resumes.
    Returns a :class:`Comparison`; every difference is ``b − a``.

    >>> c = tillvib.compare({"speed": 2.0}, {"speed": 3.0}, implement=imp, field="C",
    ...                     duration=10.0, runs=32, seed=1)   # doctest: +SKIP
    """
    for key in shared:
        if key not in SETTINGS:
            raise unknown(
                key, [*SETTINGS, "figures", "executor", "shard_size", "checkpoint", "progress"]
            )
    side_a, side_b = _side("a", a), _side("b", b)
    _figure_names(figures)  # an unknown figure fails before any run
    progress = check.flag("progress", progress)
    results = [s for s in (side_a, side_b) if isinstance(s, MonteCarloResult)]
    if len(results) == 2 and shared:
        key = next(iter(shared))
        raise invalid(
            key,
            shared[key],
            "both sides are finished campaigns, whose settings cannot change: "
            "leave it out, or give a side as a mapping of its settings",
        )
    # a mapping side: the finished side's settings (if any), then shared, then its own
    base = {**(_settings_of(results[0]) if results else {}), **shared}
    settings = {
        name: _settings_of(side) if isinstance(side, MonteCarloResult) else {**base, **side}
        for name, side in (("a", side_a), ("b", side_b))
    }
    for key in COMMON:
        # each value checked where it was given, before the two are compared
        for name, side in (("", shared), ("a.", side_a), ("b.", side_b)):
            if isinstance(side, Mapping) and side.get(key) is not None:
                if key == "seed":
                    check.seed(f"{name}seed", side[key])
                else:
                    check.integer(f"{name}runs", side[key], 1)
        va, vb = settings["a"].get(key), settings["b"].get(key)
        if key == "runs" and va is None and vb is None:
            raise missing("runs", "give runs=N, the number of runs of both sides")
        if key == "seed":
            va = Campaign.seed if va is None else va
            vb = Campaign.seed if vb is None else vb
        if va != vb:
            where = "a" if _sets(side_a, key) and not _sets(side_b, key) else "b"
            other = vb if where == "a" else va
            blamed = side_a if where == "a" else side_b
            how = (
                f"run it again with {key}={other!r}"
                if isinstance(blamed, MonteCarloResult)
                else f"give {key}= once, as a keyword of compare()"
            )
            raise invalid(
                f"{where}.{key}",
                settings[where].get(key),
                f"the other side has {key}={other!r}: a paired comparison needs the same "
                f"{key} on both sides; {how}",
            )
        for name in ("a", "b"):
            settings[name][key] = va
    for name in ("a", "b"):
        for key in ("implement", "field", "speed", "duration"):
            if key not in settings[name]:
                raise missing(
                    f"{name}.{key}", f"give {key}= to compare() (both sides) or in side {name}"
                )
    out: dict[str, MonteCarloResult] = {}
    for name, side in (("a", side_a), ("b", side_b)):
        if isinstance(side, MonteCarloResult):
            out[name] = side
            continue
        try:
            campaign = Campaign.of(**settings[name])
            out[name] = monte_carlo(
                campaign,
                executor=executor,
                shard_size=shard_size,
                # each side its own checkpoint under the one given: resumes side by side
                checkpoint=None if checkpoint is None else Path(checkpoint) / name,
                progress=progress,
            )
        except TillvibError as err:
            raise _on_side(err, name) from None
    return paired(out["a"], out["b"], figures)  # None: every figure, NaN ones too


def _on_side(err: TillvibError, side: str) -> TillvibError:
    """``err`` of one side's campaign, its parameter prefixed with the side (``b.speed``)."""
    parameter = getattr(err, "parameter", None)
    if parameter is None or parameter.split(".")[0] not in SETTINGS or parameter in COMMON:
        return err  # not a setting of one side (shard_size, executor …), or both sides
    named = type(err)(f"side {side}: {err}")
    for attr in ("value", "fix", "path", "line", "run", "time", "safe_dt"):
        value = getattr(err, attr, None)
        if value is not None:
            setattr(named, attr, value)
    named.parameter = f"{side}.{parameter}"
    return named
