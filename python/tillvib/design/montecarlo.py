"""The Monte-Carlo method of :func:`tillvib.sweep`: at each grid point a campaign of
:func:`tillvib.monte_carlo` (the engine's runs over synthesised profiles, docs/model.md §2.5,
§2.7, sharded over an optional executor), reported through the campaign's own pooled
statistics (:meth:`tillvib.MonteCarloResult.summary`), each with its 95 % interval over
runs:

- ``rms_depth_deviation``: the pooled RMS √(mean over runs of the per-run mean square);
- ``exceedance_fraction``: the pooled time fraction with |Δh| > tolerance;
- ``liftoff_fraction_front``/``_rear``: each roller's pooled lift-off time fraction,
  ``liftoff_fraction_max`` the larger;
- ``natural_frequency_1``/``_2``: of the linear model (a property of the implement, not
  of the runs).

**Common random numbers.** Every grid point runs the same runs ``0 … runs − 1`` of the
same ``seed`` (default 0), so the points are paired: beside each point's own interval,
the sweep reports its difference from the *reference point* (the first valid grid
point, ``reference`` column) with the paired interval of :mod:`tillvib.compare`, the
interval from the per-run differences (:data:`PAIRED_METRICS`):
``<metric>_diff`` (point − reference), ``<metric>_diff_ci_low``/``_diff_ci_high`` and
``<metric>_diff_width_ratio`` (the paired interval's width over the width it would have
if the points' runs were independent; < 1 where the pairing narrows it). The reference
row itself has difference 0 with the interval [0, 0].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tillvib._core import ParameterError, TillvibError
from tillvib.compare import SETTINGS, table_difference
from tillvib.field import as_field
from tillvib.implement import Implement, at_speed
from tillvib.montecarlo import monte_carlo
from tillvib.paths import with_params
from tillvib.summary import Estimate

__all__ = ["MONTECARLO_METRICS", "PAIRED_METRICS", "montecarlo_point", "paired_columns"]

#: The metrics the Monte-Carlo method estimates.
MONTECARLO_METRICS = (
    "rms_depth_deviation",
    "exceedance_fraction",
    "liftoff_fraction_max",
    "liftoff_fraction_front",
    "liftoff_fraction_rear",
    "natural_frequency_1",
    "natural_frequency_2",
)

#: The metrics with a paired difference from the reference point, and the figure of
#: :data:`tillvib.compare.FIGURES` each one is.
PAIRED_METRICS = {
    "rms_depth_deviation": "rms_depth_deviation",
    "exceedance_fraction": "exceedance_fraction",
    "liftoff_fraction_front": "liftoff_fraction_front",
    "liftoff_fraction_rear": "liftoff_fraction_rear",
}
#: The columns a paired metric adds, in order (suffixes of the metric's name).
PAIRED_SUFFIXES = ("_diff", "_diff_ci_low", "_diff_ci_high", "_diff_width_ratio")

#: The options of a Monte-Carlo sweep: the campaign's own (every grid point's but the
#: implement, the field, the speed and the tolerance, which the sweep sets) and where its
#: shards run.
_CAMPAIGN_KEYS = {
    *(k for k in SETTINGS if k not in ("implement", "field", "speed", "tolerance")),
    "executor",
    "shard_size",
}


def montecarlo_point(
    implement: Implement,
    values: Mapping[str, float],
    field: Any,
    speed: float,
    tolerance: float,
    options: Mapping[str, Any],
) -> tuple[dict[str, float], str, Mapping[str, np.ndarray] | None]:
    """One grid point of a Monte-Carlo sweep: (metrics, reason, per-run table); the
    table (:attr:`tillvib.MonteCarloResult.table`) is ``None`` for an invalid point."""

    unknown = set(options) - _CAMPAIGN_KEYS
    if unknown:
        raise ParameterError(
            f"unknown Monte-Carlo option(s) {sorted(unknown)}; allowed: {sorted(_CAMPAIGN_KEYS)}"
        )
    if "runs" not in options or "duration" not in options:
        raise ParameterError("method='montecarlo' needs runs=... and duration=... (s per run)")
    values = dict(values)
    speed = values.pop("speed", speed)
    try:
        imp = at_speed(with_params(implement, values), speed)
        eq = imp.equilibrium()
        if not all(eq.in_contact):
            raise ParameterError("roller lifted at equilibrium: " + "; ".join(eq.warnings))
        # a sweep's point reports no step error: no half-step check (tillvib.step_check)
        result = monte_carlo(
            imp,
            as_field(field),
            speed,
            tolerance=tolerance,
            progress=False,
            **{"step_error": False, **options},
        )
        modes = [m.natural_frequency for m in imp.modes() if not m.overdamped]
    except TillvibError as err:
        return {}, f"{type(err).__name__}: {err}", None
    summary = result.summary()
    out: dict[str, float] = {}

    def put(name: str, interval: Estimate) -> None:
        out[name] = interval.estimate
        out[f"{name}_ci_low"] = interval.low
        out[f"{name}_ci_high"] = interval.high

    put("rms_depth_deviation", summary.pooled_rms)
    put("exceedance_fraction", summary.exceedance_fraction)
    for roller in ("front", "rear"):
        put(f"liftoff_fraction_{roller}", summary.rollers[roller].liftoff_fraction)
    out["liftoff_fraction_max"] = max(out["liftoff_fraction_front"], out["liftoff_fraction_rear"])
    freq = [*modes, math.nan, math.nan]
    out["natural_frequency_1"], out["natural_frequency_2"] = freq[0], freq[1]
    out["runs"] = float(result.runs)
    return out, "", result.table


def paired_columns(
    tables: Sequence[Mapping[str, np.ndarray] | None], tolerance: float, metrics: Sequence[str]
) -> tuple[dict[str, np.ndarray], int | None]:
    """The paired-difference columns of a Monte-Carlo sweep (see the module's
    documentation) for ``metrics`` (those of :data:`PAIRED_METRICS`), from each grid
    point's per-run table (``None``: an invalid point, NaN differences); and the index of
    the reference point (the first valid one; ``None`` if no point is valid)."""

    ref = next((i for i, t in enumerate(tables) if t is not None), None)
    columns: dict[str, np.ndarray] = {}
    for m in metrics:
        cols = {sfx: np.full(len(tables), math.nan) for sfx in PAIRED_SUFFIXES}
        for i, t in enumerate(tables):
            if t is None or ref is None:
                continue
            reference = tables[ref]
            assert reference is not None
            d = table_difference(reference, t, PAIRED_METRICS[m], tolerance, tolerance)
            cols["_diff"][i] = d.difference.estimate
            cols["_diff_ci_low"][i] = d.difference.low
            cols["_diff_ci_high"][i] = d.difference.high
            cols["_diff_width_ratio"][i] = d.width_ratio
        columns.update({f"{m}{sfx}": v for sfx, v in cols.items()})
    reference_column = np.zeros(len(tables), dtype=bool)
    if ref is not None:
        reference_column[ref] = True
    columns["reference"] = reference_column
    return columns, ref
