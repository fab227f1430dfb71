"""One name per quantity: the names renamed in 0.x and their deprecated aliases.

The per-run statistics' names are the engine's (``tillvib._core.STATISTICS``, owned by
crates/tillvib/src/engine/stats.rs); every other place that reports the same quantity
uses the same name: the pooled time fraction with |Δh| > tolerance is
``exceedance_fraction`` wherever it appears (per run, pooled in a summary, as a design
metric), a roller's lift-off time fraction is ``liftoff_fraction`` (per roller:
``liftoff_fraction_front``/``_rear``), and the larger of the two rollers' is
``liftoff_fraction_max``. The old names keep working for one release with a
:class:`DeprecationWarning` naming the new one (CHANGELOG.md lists every rename).
"""

from __future__ import annotations

import warnings

__all__ = [
    "RENAMED_METRICS",
    "RENAMED_SUMMARY_KEYS",
    "Metrics",
    "column_name",
    "deprecated",
    "metric_name",
]

#: Design metric columns (and groups) renamed: old name → new name.
RENAMED_METRICS: dict[str, str] = {
    "exceedance_probability": "exceedance_fraction",
    "liftoff_share": "liftoff_fraction_max",
    "liftoff_probability_front": "liftoff_fraction_front",
    "liftoff_probability_rear": "liftoff_fraction_rear",
    "liftoff_probability": "liftoff_fraction",
}

#: Keys of :meth:`tillvib.MonteCarloResult.summary`'s dictionary form renamed, by the
#: section they are in: section → {old key → new key}.
RENAMED_SUMMARY_KEYS: dict[str, dict[str, str]] = {
    "exceedance": {"probability": "exceedance_fraction"},
    "roller": {"liftoff_share": "liftoff_fraction"},
}


def deprecated(old: str, new: str, what: str, stacklevel: int = 3) -> None:
    """Warn that ``old`` (a ``what``) is deprecated in favour of ``new``."""
    warnings.warn(
        f"the {what} {old!r} is renamed {new!r} (one name per quantity); "
        f"the old name is deprecated and goes in the next release",
        DeprecationWarning,
        stacklevel=stacklevel,
    )


def metric_name(name: str, stacklevel: int = 4) -> str:
    """The current name of a design metric (or group): ``name`` itself, or, for a
    renamed one, its new name with a :class:`DeprecationWarning`."""
    new = RENAMED_METRICS.get(name) if isinstance(name, str) else None
    if new is None:
        return name
    deprecated(name, new, "design metric", stacklevel)
    return new


def column_name(name: str, columns: object, stacklevel: int = 4) -> str:
    """A table column's current name: ``name`` if it is one of ``columns``, else the
    column a renamed metric's old name (or its ``_ci_low``, ``_diff`` … column) now has,
    with a :class:`DeprecationWarning`; ``name`` unchanged if neither."""
    if not isinstance(name, str) or name in columns:  # type: ignore[operator]
        return name
    for old in sorted(RENAMED_METRICS, key=len, reverse=True):
        if name == old or name.startswith(old + "_"):
            new = RENAMED_METRICS[old] + name[len(old) :]
            if new in columns:  # type: ignore[operator]
                deprecated(name, new, "column", stacklevel)
                return new
    return name


class Metrics(dict[str, float]):
    """A dict of design metrics by name in which a renamed metric's old name still gives
    its value, with a :class:`DeprecationWarning` (one release)."""

    def __missing__(self, key: str) -> float:
        new = column_name(key, self, stacklevel=5)
        if new == key:
            raise KeyError(key)
        return self[new]
