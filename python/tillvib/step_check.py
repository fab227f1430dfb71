"""The discretisation error of a Monte-Carlo campaign's headline figures (issue 21):
a paired check at half the step on the campaign's first runs.

Every run's surface depends only on (seed, run), not on the step (docs/model.md §3.5),
so the first m = min(runs, :data:`STEP_CHECK_RUNS`) runs of a campaign, run again at
dt/2 (the same warm-up, no controls, no threshold crossings), differ from the
campaign's own only by the step. For each headline figure F — the campaign's RMS depth
deviation (through its mean square), the time outside the tolerance and each roller's
lift-off time — the per-run differences d_i = s_i(dt) − s_i(dt/2) of the statistic the
figure averages give, with a Student t interval over the m runs, the mean change D of
halving the step. Richardson's extrapolation with an error c·dt^p then gives the bias of
the figure at dt,

    bias(dt) = E[F(dt)] − F(0) = D / (1 − 2^(−p))

(the RMS's bias is the mean square's divided by 2·RMS, the delta method). The order is
*assumed*, not observed (that would take a third step). The estimate takes p from
:data:`ORDERS`: 2 for the mean square (the stage-exact input and the trapezoid mean of
a nonlinear run are second order or better; a linear run keeps the first-order hold,
docs/model.md §4.2), 1 for the time fractions (a linear run counts them per sample, at
first order; a nonlinear run's, located on the quadratic with its landings sub-stepped,
converge at about 2 over a campaign, §4.1, where the point estimate 2D overstates the
bias by 3/2, inside the interval). The
interval assumes only p ≥ 1 (:data:`MIN_ORDER`: the error shrinks at least as fast as
the step), so that bias lies between D and 2D: it is the hull of D's 95 % t interval
times 1 and times 2. Measured before the stage-exact input (32 runs of 10 s, dt from 4
to 0.125 ms against 0.125 ms; row-unit on class C at 12 km/h, both models, and on class
E at 2 m/s, cultivator on class C): the mean square's error does not follow one power of
dt (its ratio over D is 1.4-1.5 at 4 ms and 1.04-1.08 at 2 ms, local orders 1 to 5), the
lift-off fractions' local orders are 0.4-2.4, and the ratio of the error at dt over D
lies in [1, 2] for every figure at 4 and 2 ms except the time outside the tolerance on
class E (0.9 and 0.4: few crossings, a change within its noise).

When \\|bias\\| exceeds :data:`BIAS_SHARE` (a fifth) of the figure's half-width (the
control-variate interval where the campaign has one, else the plain one), the report
says so and names the largest step of the 1-2-5 series whose predicted bias,
bias·(h/dt)^p, is below that share. The check's wall time is reported as a share of the
campaign's. ``Campaign(step_error=False)`` (TOML ``step_error = false``, CLI
``--no-step-error``) turns it off. Not done (the reason is reported): for Dormand–Prince
(its error is set by ``rtol``, not by the output step), under importance sampling (the
runs are weighted), or with fewer than two runs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tillvib import _core
from tillvib import campaign_stats as cs

__all__ = [
    "BIAS_SHARE",
    "MIN_ORDER",
    "ORDERS",
    "STEP_CHECK_RUNS",
    "FigureStepError",
    "HalfStep",
    "StepError",
    "half_step_campaign",
    "nice_step",
    "step_error",
]

#: The check reruns the first min(runs, STEP_CHECK_RUNS) runs at half the step.
STEP_CHECK_RUNS = 64
#: A bias beyond this share of a figure's half-width is reported, with a step that would do.
BIAS_SHARE = 0.2
#: The assumed order p of each headline figure's step error (c·dt^p).
ORDERS: Mapping[str, int] = {
    "rms_depth_deviation": 2,
    "exceedance_fraction": 1,
    "liftoff_fraction": 1,
}
#: The order the interval assumes at least: bias between D and D/(1 − 2^−MIN_ORDER).
MIN_ORDER = 1
#: The per-run statistics the half-step runs keep (those the headline figures average).
STATISTICS = ("rms_depth_deviation", "exceedance_fraction", "liftoff_fraction")
#: What the report calls each headline figure.
LABELS: Mapping[str, str] = {
    "rms_depth_deviation": "RMS depth deviation",
    "exceedance_fraction": "time outside the tolerance",
    "liftoff_fraction_front": "front roller lifted",
    "liftoff_fraction_rear": "rear roller lifted",
}
ORDER_SOURCE = "assumed"


def half_step_campaign(campaign: Any, dt: float, warmup: float) -> Any:
    """The campaign of the check: the first runs of ``campaign`` at ``dt``/2 with its
    warm-up, without controls, threshold crossings or a check of its own; or a string,
    why there is none."""
    if campaign.method == "dopri5" and campaign.model == "nonlinear":
        return "Dormand–Prince's error is set by rtol, not by the step"
    if campaign.importance_levels is not None:
        return "an importance-sampled campaign's runs are weighted"
    if campaign.runs < 2:
        return "a paired interval needs at least two runs"
    return campaign.replace(
        runs=min(campaign.runs, STEP_CHECK_RUNS),
        dt=0.5 * dt,
        warmup=warmup,
        control=False,
        thresholds=(),
        step_error=False,
    )


@dataclass(frozen=True)
class HalfStep:
    """The check's runs: their statistics at half the step (``table``, in run order from
    run 0), the step of the campaign, and the check's and the campaign's wall times."""

    dt: float
    table: Mapping[str, np.ndarray]
    wall_time: float
    campaign_wall_time: float

    @property
    def runs(self) -> int:
        return int(np.asarray(self.table["rms_depth_deviation"]).shape[0])

    @property
    def cost(self) -> float:
        """The check's wall time over the campaign's (NaN if either is unknown)."""
        if not (self.campaign_wall_time > 0 and math.isfinite(self.wall_time)):
            return math.nan
        return self.wall_time / self.campaign_wall_time

    def metadata(self) -> dict[str, float]:
        """What a saved result records beside the arrays of :meth:`arrays`."""
        return {
            "dt": self.dt,
            "wall_time": self.wall_time,
            "campaign_wall_time": self.campaign_wall_time,
        }

    def arrays(self) -> dict[str, np.ndarray]:
        return {f"half_step.{k}": np.asarray(v) for k, v in self.table.items()}

    @classmethod
    def from_saved(
        cls, meta: Mapping[str, Any] | None, arrays: Mapping[str, Any]
    ) -> HalfStep | None:
        """Back from :meth:`metadata` and :meth:`arrays` (None when the file has none)."""
        if not meta:
            return None
        table = {
            k.removeprefix("half_step."): np.asarray(v)
            for k, v in arrays.items()
            if k.startswith("half_step.")
        }
        if set(table) != set(STATISTICS):
            raise ValueError(f"half-step columns {sorted(table)}, expected {list(STATISTICS)}")
        return cls(
            float(meta["dt"]),
            table,
            float(meta["wall_time"]),
            float(meta["campaign_wall_time"]),
        )


@dataclass(frozen=True)
class FigureStepError:
    """One headline figure's discretisation error at the campaign's step."""

    name: str
    figure: float
    """The figure as the campaign reports it (at dt)."""
    half_width: float
    """Half the width of its reported 95 % interval."""
    unit: str
    order: int
    """The order p of its point estimate (:data:`ORDERS`)."""
    change: cs.Interval
    """The mean change of the figure's per-run statistic, dt − dt/2, over the check's
    runs (for the RMS: of the mean square, in its unit squared)."""
    bias: float
    """Richardson's estimate of E[F(dt)] − F(0) with the order :attr:`order`."""
    low: float
    high: float
    """Its 95 % interval for any order ≥ :data:`MIN_ORDER` (the hull of D's t interval
    times 1 and times 1/(1 − 2^−MIN_ORDER))."""
    step: float | None
    """The largest 1-2-5 step whose predicted bias is below a fifth of the half-width,
    when the bias at dt is not (else None)."""

    @property
    def share(self) -> float:
        """\\|bias\\| over the half-width."""
        if not self.half_width > 0:
            return math.inf if self.bias != 0.0 else 0.0
        return abs(self.bias) / self.half_width

    @property
    def exceeds(self) -> bool:
        """Whether \\|bias\\| exceeds :data:`BIAS_SHARE` of the half-width."""
        return self.share > BIAS_SHARE

    def to_dict(self) -> dict[str, Any]:
        return {
            "figure": self.figure,
            "half_width": self.half_width,
            "unit": self.unit,
            "order": self.order,
            "bias": self.bias,
            "low": self.low,
            "high": self.high,
            "share_of_half_width": self.share,
            "exceeds": self.exceeds,
            "step": self.step,
        }


@dataclass(frozen=True)
class StepError:
    """The discretisation error of a campaign's headline figures (:func:`step_error`);
    or, ``enabled`` False, the ``reason`` there is none."""

    enabled: bool
    reason: str = ""
    dt: float = math.nan
    runs: int = 0
    order_source: str = ORDER_SOURCE
    figures: Mapping[str, FigureStepError] = field(default_factory=dict)
    wall_time: float = math.nan
    cost: float = math.nan
    """The check's wall time as a share of the campaign's."""

    @property
    def warnings(self) -> list[str]:
        """One line per figure whose bias exceeds a fifth of its half-width."""
        out = []
        for name, f in self.figures.items():
            if f.exceeds:
                step = f"dt = {f.step:g} s would do" if f.step else "no 1-2-5 step found"
                out.append(
                    f"the step's error in the {LABELS.get(name, name)} is "
                    f"{f.share:.2g} of its half-width (more than {BIAS_SHARE:g}): "
                    f"{step} (order {f.order}, {self.order_source})"
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        if not self.enabled:
            return {"enabled": False, "reason": self.reason}
        return {
            "enabled": True,
            "dt": self.dt,
            "half_dt": 0.5 * self.dt,
            "runs": self.runs,
            "order": self.order_source,
            "min_order": MIN_ORDER,
            "bias_share": BIAS_SHARE,
            "figures": {k: f.to_dict() for k, f in self.figures.items()},
            "warnings": self.warnings,
            "wall_time": self.wall_time,
            "cost": self.cost,
        }


def nice_step(limit: float) -> float | None:
    """The largest step of the engine's 1-2-5 series (…, 0.5, 1, 2, 5, 10, … ms,
    :func:`tillvib._core.round_down_125`) at most ``limit`` (a limit on a step of the series,
    to rounding, is that step), in its decimal spelling; None unless ``limit`` > 0."""
    step = _core.round_down_125(limit * (1 + 1e-12)) if math.isfinite(limit) else None
    return None if step is None else float(f"{step:.12g}")


def _figure(
    name: str,
    at_dt: np.ndarray,
    at_half: np.ndarray,
    figure: float,
    half_width: float,
    unit: str,
    order: int,
    dt: float,
    rms: float | None = None,
) -> FigureStepError:
    change = cs.mean_interval(np.asarray(at_dt, float) - np.asarray(at_half, float))
    root = 1.0
    if rms is not None:  # the mean square's change to the RMS's, through the square root
        root = 1.0 / (2.0 * rms) if rms > 0 else math.inf
    bias = root * change.estimate / (1.0 - 2.0 ** (-order))
    widest = 1.0 / (1.0 - 2.0 ** (-MIN_ORDER))
    ends = [root * x * f for x in (change.low, change.high) for f in (1.0, widest)]
    low, high = min(ends), max(ends)
    step = None
    if half_width > 0 and abs(bias) > BIAS_SHARE * half_width:
        step = nice_step(dt * (BIAS_SHARE * half_width / abs(bias)) ** (1.0 / order))
    return FigureStepError(name, figure, half_width, unit, order, change, bias, low, high, step)


def step_error(
    half: HalfStep | None,
    table: Mapping[str, np.ndarray],
    headline: Mapping[str, Any],
    units: Mapping[str, str],
    reason: str = "",
) -> StepError:
    """The step error of each headline figure: ``table`` the campaign's per-run table,
    ``half`` the check's runs, ``headline`` each figure's reported estimate (with
    ``estimate``, ``low``, ``high``) by name (``rms_depth_deviation``,
    ``exceedance_fraction``, ``liftoff_fraction_front``, ``liftoff_fraction_rear``)."""
    if half is None:
        return StepError(False, reason or "not computed")
    m = half.runs
    h = half.table

    def hw(name: str) -> float:
        e = headline[name]
        return 0.5 * (float(e.high) - float(e.low))

    rms = float(headline["rms_depth_deviation"].estimate)
    figures = {
        "rms_depth_deviation": _figure(
            "rms_depth_deviation",
            np.asarray(table["rms_depth_deviation"][:m]) ** 2,
            np.asarray(h["rms_depth_deviation"]) ** 2,
            rms,
            hw("rms_depth_deviation"),
            units["rms_depth_deviation"],
            ORDERS["rms_depth_deviation"],
            half.dt,
            rms=rms,
        ),
        "exceedance_fraction": _figure(
            "exceedance_fraction",
            table["exceedance_fraction"][:m],
            h["exceedance_fraction"],
            float(headline["exceedance_fraction"].estimate),
            hw("exceedance_fraction"),
            units["exceedance_fraction"],
            ORDERS["exceedance_fraction"],
            half.dt,
        ),
    }
    for j, roller in enumerate(("front", "rear")):
        name = f"liftoff_fraction_{roller}"
        figures[name] = _figure(
            name,
            np.asarray(table["liftoff_fraction"])[:m, j],
            np.asarray(h["liftoff_fraction"])[:, j],
            float(headline[name].estimate),
            hw(name),
            units["liftoff_fraction"],
            ORDERS["liftoff_fraction"],
            half.dt,
        )
    return StepError(
        True,
        dt=half.dt,
        runs=m,
        figures=figures,
        wall_time=half.wall_time,
        cost=half.cost,
    )
