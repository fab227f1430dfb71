"""Design metrics of an implement at a travel speed over a random field (docs/model.md §2.4,
§2.7), from the exact linear model: what sweeps, optimisation and sensitivities compare.

Analytic means Gaussian: the linear model driven by a stationary Gaussian profile
(docs/model.md §3) gives a zero-mean Gaussian depth deviation with σ² from
:meth:`tillvib.Implement.depth_variance`, and Gaussian roller forces about their static
loads with σ_F² = ∫ |H_F|² G_d dn, H_F the transfer from the track to the linear roller
force F_i = F_i* + k_t,i (u_i − ∂Z_i/∂q·Δq) + c_i (u̇_i − ∂Z_i/∂q·Δq̇) (docs/model.md §2.8).
So:

- ``exceedance_fraction`` = P(|Δh| > tolerance) = erfc(tolerance / (σ√2)), the expected
  time fraction outside the tolerance (the engine's per-run ``exceedance_fraction``);
- ``liftoff_fraction_front``/``_rear`` = P(F_i < 0) = ½ erfc(F_i* / (σ_F,i √2)), the
  expected time fraction with a negative linear force (the linear model's lift-off, the
  engine's per-run ``liftoff_fraction``); ``liftoff_fraction_max`` is the larger of the two.

(Names before 0.x: ``exceedance_probability``, ``liftoff_probability_front``/``_rear``,
``liftoff_share``; deprecated aliases for one release, :mod:`tillvib.names`.)

Also the static roller loads, ``load_share`` (the smaller roller's share of the total
static roller load), the natural frequencies and damping ratios of the oscillating
modes (slowest first; NaN where there is no second one) and each roller's RMS dynamic
force σ_F.

These are the linear model's answers; the nonlinear ones (unilateral contact, clipped
forces) come from the Monte-Carlo method of :func:`tillvib.sweep`.
"""

from __future__ import annotations

import math
from typing import Any

from tillvib._core import ParameterError
from tillvib.campaign import DEFAULT_TOLERANCE
from tillvib.errors import invalid
from tillvib.field import FieldLike, as_field
from tillvib.implement import Implement, at_speed
from tillvib.names import Metrics, metric_name
from tillvib.validate import names as name_list

__all__ = ["METRICS", "linear_metrics"]

#: Metric columns of :func:`linear_metrics`, with their units.
METRICS: dict[str, str] = {
    "rms_depth_deviation": "m",
    "exceedance_fraction": "1",
    "liftoff_fraction_max": "1",
    "liftoff_fraction_front": "1",
    "liftoff_fraction_rear": "1",
    "natural_frequency_1": "Hz",
    "natural_frequency_2": "Hz",
    "damping_ratio_1": "1",
    "damping_ratio_2": "1",
    "roller_load_front": "N",
    "roller_load_rear": "N",
    "load_share": "1",
    "rms_roller_force_front": "N",
    "rms_roller_force_rear": "N",
}
#: Groups a user may name instead of single columns.
METRIC_GROUPS: dict[str, tuple[str, ...]] = {
    "natural_frequency": ("natural_frequency_1", "natural_frequency_2"),
    "damping_ratio": ("damping_ratio_1", "damping_ratio_2"),
    "liftoff_fraction": ("liftoff_fraction_front", "liftoff_fraction_rear"),
    "roller_load": ("roller_load_front", "roller_load_rear"),
    "rms_roller_force": ("rms_roller_force_front", "rms_roller_force_rear"),
}


def linear_metrics(
    implement: Implement, field: FieldLike, speed: float, tolerance: float = DEFAULT_TOLERANCE
) -> dict[str, float]:
    """Every column of :data:`METRICS` for one implement, from its linear model (one
    quadrature in the core for σ_h and both σ_F: :meth:`Implement.variance`).

    Raises :class:`tillvib.TillvibError` (e.g. :class:`tillvib.UnstableError`) if the
    implement has no equilibrium, and :class:`tillvib.ParameterError` if a roller is
    lifted at equilibrium (the linear model would ignore it)."""
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise invalid("tolerance", tolerance, "must be a finite depth tolerance > 0 m")
    lin = at_speed(implement, speed).linearize()
    eq = lin.equilibrium
    lifted = [name for name, c in zip(("front", "rear"), eq.in_contact, strict=True) if not c]
    if lifted:
        err = ParameterError(
            f"{' and '.join(lifted)} roller lifted at equilibrium: " + "; ".join(eq.warnings)
        )
        err.parameter = "rollers"
        raise err
    v = lin.variance(speed, as_field(field))
    p_lift = [float(p) for p in v.liftoff_probability]
    load = [float(f) for f in v.roller_load]
    sigma_f = [float(s) for s in v.roller_force_rms]
    oscillating = [m for m in lin.modes() if not m.overdamped]
    freq = [m.natural_frequency for m in oscillating] + [math.nan, math.nan]
    zeta = [m.damping_ratio for m in oscillating] + [math.nan, math.nan]
    return Metrics(
        {
            "rms_depth_deviation": v.depth_rms,
            "exceedance_fraction": v.exceedance_probability(tolerance),
            "liftoff_fraction_max": max(p_lift),
            "liftoff_fraction_front": p_lift[0],
            "liftoff_fraction_rear": p_lift[1],
            "natural_frequency_1": freq[0],
            "natural_frequency_2": freq[1],
            "damping_ratio_1": zeta[0],
            "damping_ratio_2": zeta[1],
            "roller_load_front": load[0],
            "roller_load_rear": load[1],
            "load_share": min(load) / sum(load),
            "rms_roller_force_front": sigma_f[0],
            "rms_roller_force_rear": sigma_f[1],
        }
    )


def metric_columns(metric: Any) -> list[str]:
    """Column names for a metric request: a name, a group name, or a list of them."""

    out: list[str] = []
    for given in name_list("metric", metric, allow_one=True):
        name = metric_name(given)
        if name in METRIC_GROUPS:
            out.extend(METRIC_GROUPS[name])
        elif name in METRICS:
            out.append(name)
        else:
            raise invalid(
                "metric",
                name,
                f"choose from {', '.join([*METRICS, *METRIC_GROUPS])} or pass a callable",
            )
    return out


def metric_or_callable(parameter: str, metric: Any) -> Any:
    """What a design tool takes as its ``parameter`` (``objective``, ``metric``): a
    column of :data:`METRICS` (an old name warns, :func:`tillvib.names.metric_name`) or
    a callable ``(implement, field, speed) -> float``; anything else is a
    :class:`tillvib.ParameterError` naming ``parameter``."""
    if isinstance(metric, str):
        metric = metric_name(metric, stacklevel=4)  # the design tool's caller
    if not callable(metric) and not (isinstance(metric, str) and metric in METRICS):
        raise invalid(parameter, metric, f"a metric of {', '.join(METRICS)} or a callable")
    return metric
