"""The Monte-Carlo method of :func:`tillvib.sweep`: at each grid point a campaign of
:func:`tillvib.monte_carlo` (the engine's runs over synthesised profiles, MODEL.md §2.5,
§2.7, sharded over an optional executor), reported through the campaign's own pooled
statistics (:meth:`tillvib.MonteCarloResult.summary`), each with its 95 % interval over
runs:

- ``rms_depth_deviation``: the pooled RMS √(mean over runs of the per-run mean square);
- ``exceedance_probability``: the pooled time fraction with |Δh| > tolerance;
- ``liftoff_probability_front``/``_rear``: each roller's pooled lift-off time share,
  ``liftoff_share`` the larger;
- ``natural_frequency_1``/``_2``: of the linear model (a property of the implement, not
  of the runs).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from tillvib._core import ParameterError, TillvibError
from tillvib.design.paths import with_params
from tillvib.field import as_field
from tillvib.implement import Implement

__all__ = ["MONTECARLO_METRICS", "montecarlo_point"]

#: The metrics the Monte-Carlo method estimates.
MONTECARLO_METRICS = (
    "rms_depth_deviation",
    "exceedance_probability",
    "liftoff_share",
    "liftoff_probability_front",
    "liftoff_probability_rear",
    "natural_frequency_1",
    "natural_frequency_2",
)

_CAMPAIGN_KEYS = {"runs", "duration", "seed", "model", "dt", "executor", "shard_size"}


def montecarlo_point(
    implement: Implement,
    values: Mapping[str, float],
    field: Any,
    speed: float,
    tolerance: float,
    options: Mapping[str, Any],
) -> tuple[dict[str, float], str]:
    """One grid point of a Monte-Carlo sweep: (metrics, reason)."""
    from tillvib.montecarlo import monte_carlo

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
        imp = with_params(implement, values)
        eq = imp.equilibrium()
        if not all(eq.in_contact):
            raise ParameterError("roller lifted at equilibrium: " + "; ".join(eq.warnings))
        result = monte_carlo(
            imp, as_field(field), speed, tolerance=tolerance, progress=False, **options
        )
        modes = [m.natural_frequency for m in imp.modes() if not m.overdamped]
    except TillvibError as err:
        return {}, f"{type(err).__name__}: {err}"
    summary = result.summary()
    out: dict[str, float] = {}

    def put(name: str, interval: Mapping[str, float]) -> None:
        out[name] = float(interval["estimate"])
        out[f"{name}_ci_low"] = float(interval["low"])
        out[f"{name}_ci_high"] = float(interval["high"])

    put("rms_depth_deviation", summary["depth_deviation"]["pooled_rms"])
    put("exceedance_probability", summary["exceedance"]["probability"])
    for roller in ("front", "rear"):
        put(f"liftoff_probability_{roller}", summary["rollers"][roller]["liftoff_share"])
    out["liftoff_share"] = max(out["liftoff_probability_front"], out["liftoff_probability_rear"])
    freq = [*modes, math.nan, math.nan]
    out["natural_frequency_1"], out["natural_frequency_2"] = freq[0], freq[1]
    out["runs"] = float(result.runs)
    return out, ""
