"""Bounded design optimisation of implement parameters (named by docs/model.md §2.6 path)
against a design metric of :mod:`tillvib.design.metrics`, under constraints such as a
minimum load on each roller or natural frequencies kept out of a band.

SciPy's SLSQP on the parameters scaled to [0, 1] over their bounds, multi-started from
the implement's own values and a few seeded random points; the best feasible local
optimum wins. Gradients are forward differences with a step of 1e-5 of each bound's
width: the metrics are spectral integrals converged to a relative 1e-8…1e-9
(:meth:`tillvib.Implement.depth_variance`), so a step of 1e-5 keeps their noise in the
gradient near 1e-4 relative while the truncation error stays of the order of the step.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any

import numpy as np

from tillvib import validate as check
from tillvib._core import ParameterError, TillvibError
from tillvib.campaign import DEFAULT_TOLERANCE
from tillvib.design.metrics import METRIC_GROUPS, METRICS, linear_metrics, metric_or_callable
from tillvib.errors import invalid, unknown
from tillvib.field import as_field
from tillvib.implement import Implement
from tillvib.names import metric_name
from tillvib.paths import get_param, parameter_unit, with_params
from tillvib.results import Result, Table, Variable, Variables, facts

__all__ = ["OptimizationResult", "optimize"]

#: Scaled constraint values within this of zero count as active at the result.
ACTIVE_TOLERANCE = 1e-4
_FD_STEP = 1e-5


@dataclass
class OptimizationResult(Result):
    """What :func:`optimize` found. Its table (``to_pandas``, ``to_xarray``) is the
    optimum, one row per parameter, with the start's value and the bounds it reached;
    it has no plot (a point in the parameter space: its metrics are a table, the
    landscape around it a :func:`tillvib.design.sweep`)."""

    no_plot = "the optimum is a point: sweep the parameters around it to plot them"

    params: dict[str, float]
    """The optimum, path → value."""
    implement: Implement
    """The implement at the optimum."""
    objective: float
    """The objective at the optimum."""
    start_objective: float
    """The objective at the start (the implement as given, clipped into the bounds)."""
    improvement: float
    """Relative improvement 1 − objective / start_objective."""
    metrics: dict[str, float]
    """Every design metric at the optimum."""
    constraints: dict[str, float]
    """Each constraint's value at the optimum, scaled so that ≥ 0 is feasible."""
    active_constraints: list[str]
    """Constraints within :data:`ACTIVE_TOLERANCE` of their limit."""
    active_bounds: list[str]
    """Parameters at a bound ("l_ab (lower)")."""
    feasible: bool
    """Whether the optimum meets every constraint."""
    success: bool
    """Whether the local optimiser of the best start reported convergence."""
    message: str
    """The local optimiser's message for the best start."""
    starts: list[dict[str, Any]] = dc_field(default_factory=list)
    """Each start: its point, the local optimum's objective, feasibility, message."""

    def variables(self) -> Variables:
        """One row per optimised parameter: its value at the optimum (and its unit)."""
        names = list(self.params)
        data = {
            "value": Variable(("parameter",), np.array([self.params[n] for n in names])),
            "unit": Variable(("parameter",), np.array([parameter_unit(n) for n in names])),
        }
        return Variables(data, {"parameter": np.array(names)})

    def provenance(self) -> dict[str, str | int | float]:
        return {
            **super().provenance(),
            "objective": self.objective,
            "start_objective": self.start_objective,
            "feasible": int(self.feasible),
            "success": int(self.success),
        }

    def html_tables(self) -> list[Table]:
        head = [
            ["objective", self.objective, ""],
            ["start objective", self.start_objective, ""],
            ["improvement", self.improvement, ""],
            ["feasible", self.feasible, ""],
            ["active constraints", ", ".join(self.active_constraints) or "none", ""],
            ["active bounds", ", ".join(self.active_bounds) or "none", ""],
            ["optimiser", self.message, ""],
        ]
        optimum = [[p, v, parameter_unit(p)] for p, v in self.params.items()]
        metrics = [[m, v, METRICS.get(m, "")] for m, v in self.metrics.items()]
        return [
            facts("optimisation", head),
            Table("optimum", ["parameter", "value", "unit"], optimum),
            Table("metrics at the optimum", ["metric", "value", "unit"], metrics),
        ]

    def __str__(self) -> str:
        lines = ["optimum:"]
        lines += [f"  {p} = {v:.6g}" for p, v in self.params.items()]
        lines.append(
            f"objective {self.objective:.6g} (start {self.start_objective:.6g}, "
            f"improvement {100 * self.improvement:.2f} %)"
        )
        lines.append(f"active constraints: {', '.join(self.active_constraints) or 'none'}")
        lines.append(f"active bounds: {', '.join(self.active_bounds) or 'none'}")
        lines.append(f"feasible: {self.feasible}; {self.message}")
        return "\n".join(lines)


def _outside_band(metrics: dict[str, float], column: str, mid: float, half: float) -> float:
    """Smooth: > 0 outside the band mid ± half, < 0 inside; a missing mode is no
    constraint."""
    f = metrics[column]
    return 1.0 if math.isnan(f) else ((f - mid) ** 2 - half**2) / half**2


def _bound(
    metrics: dict[str, float], column: str, sign: float, limit: float, scale: float
) -> float:
    return sign * (metrics[column] - limit) / scale


def _constraint_functions(
    constraints: Mapping[str, Any],
) -> list[tuple[str, Callable[[dict[str, float]], float]]]:
    """Named scalar functions g(metrics) ≥ 0 (scaled to O(1)) from the user's spec."""
    out: list[tuple[str, Callable[[dict[str, float]], float]]] = []
    for key, value in constraints.items():
        if key == "frequency_outside":
            band = "give (f_lo, f_hi) in Hz with 0 <= f_lo < f_hi"
            try:
                lo, hi = check.numbers("constraints.frequency_outside", value, length=2)
            except ParameterError:
                raise invalid("constraints.frequency_outside", value, band) from None
            if not 0 <= lo < hi:
                raise invalid("constraints.frequency_outside", value, band)
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            for col in METRIC_GROUPS["natural_frequency"]:
                out.append(
                    (
                        f"{col} outside [{lo:g}, {hi:g}] Hz",
                        functools.partial(_outside_band, column=col, mid=mid, half=half),
                    )
                )
            continue
        kind, _, name = key.partition("_") if isinstance(key, str) else ("", "", "")
        name = metric_name(name)
        columns = METRIC_GROUPS.get(name, (name,) if name in METRICS else ())
        if kind not in ("min", "max") or not columns:
            raise unknown(
                f"constraints.{key}",
                [
                    "frequency_outside",
                    *(f"min_/max_{m}" for m in [*METRICS, *METRIC_GROUPS]),
                ],
            )
        limit = check.number(f"constraints.{key}", value)
        scale = abs(limit) if limit != 0.0 else 1.0
        sign = 1.0 if kind == "min" else -1.0
        for col in columns:
            op = ">=" if kind == "min" else "<="
            out.append(
                (
                    f"{col} {op} {limit:g}",
                    functools.partial(_bound, column=col, sign=sign, limit=limit, scale=scale),
                )
            )
    return out


def optimize(
    implement: Implement,
    bounds: Mapping[str, tuple[float, float]],
    field: Any,
    speed: float,
    objective: str | Callable[[Implement, Any, float], float] = "rms_depth_deviation",
    constraints: Mapping[str, Any] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    starts: int = 4,
    seed: int = 0,
    maxiter: int = 100,
) -> OptimizationResult:
    """Minimises ``objective`` over the parameters in ``bounds`` (path → (lower, upper)).

    ``objective``: a metric column name (see :data:`tillvib.design.metrics.METRICS`) or
    a callable ``(implement, field, speed) -> float``. ``constraints``: a mapping of
    ``min_<metric>`` / ``max_<metric>`` → limit (a group such as ``min_roller_load``
    applies to both rollers) and ``frequency_outside`` → (f_lo, f_hi) Hz for every
    natural frequency. ``starts``: seeded random starts besides the given point.
    A point where the implement is invalid (no equilibrium, a lifted roller) counts as
    infeasible."""
    from scipy.optimize import minimize

    check.implement("implement", implement)
    check.mapping("bounds", bounds)
    if not bounds:
        raise invalid("bounds", bounds, "is empty: give {'path': (lower, upper), ...}")
    paths = list(bounds)
    lower, upper = np.empty(len(paths)), np.empty(len(paths))
    for i, path in enumerate(paths):
        get_param(implement, path)
        pair = "need finite (lower, upper) with lower < upper"
        try:
            lo, hi = check.numbers(f"bounds.{path}", bounds[path], length=2)
        except ParameterError:
            raise invalid(f"bounds.{path}", bounds[path], pair) from None
        if not lo < hi:
            raise invalid(f"bounds.{path}", bounds[path], pair)
        lower[i], upper[i] = lo, hi
    objective = metric_or_callable("objective", objective)
    speed = check.number("speed", speed, positive=True)
    tolerance = check.number("tolerance", tolerance, positive=True)
    starts = check.integer("starts", starts, 0, 10_000)
    seed = check.seed("seed", seed)
    maxiter = check.integer("maxiter", maxiter, 1, 10**6)
    field = as_field(field)
    if constraints is not None:
        check.mapping("constraints", constraints)
    cons = _constraint_functions(constraints or {})
    width = upper - lower
    cache: dict[tuple[float, ...], tuple[float, dict[str, float] | None]] = {}
    failures: dict[str, int] = {}  # why evaluations failed, and how often

    def evaluate(s: np.ndarray) -> tuple[float, dict[str, float] | None]:
        key = tuple(np.round(np.clip(s, 0.0, 1.0), 14))
        if key not in cache:
            x = lower + np.asarray(key) * width
            try:
                imp = with_params(implement, dict(zip(paths, map(float, x), strict=True)))
                metrics = linear_metrics(imp, field, speed, tolerance)
                f = (
                    float(objective(imp, field, speed))
                    if callable(objective)
                    else metrics[objective]
                )
                cache[key] = (f, metrics) if math.isfinite(f) else (math.nan, None)
                if not math.isfinite(f):
                    why = f"the objective is {f} (not a finite number)"
                    failures[why] = failures.get(why, 0) + 1
            except TillvibError as err:
                cache[key] = (math.nan, None)
                why = f"{type(err).__name__}: {err}"
                failures[why] = failures.get(why, 0) + 1
        return cache[key]

    x0 = np.array([float(get_param(implement, p)) for p in paths])
    s_start = np.clip((x0 - lower) / width, 0.0, 1.0)
    rng = np.random.default_rng(seed)
    candidates = [s_start, *rng.uniform(0.0, 1.0, size=(max(0, int(starts)), len(paths)))]
    f_start, _ = evaluate(s_start)
    finite = [evaluate(s)[0] for s in candidates]
    finite = [abs(f) for f in finite if math.isfinite(f) and f != 0.0]
    scale = min(finite) if finite else 1.0
    penalty = 1e3

    def fun(s: np.ndarray) -> float:
        f, _ = evaluate(s)
        return f / scale if math.isfinite(f) else penalty

    def con(s: np.ndarray, j: int) -> float:
        _, metrics = evaluate(s)
        return cons[j][1](metrics) if metrics is not None else -1.0

    def valid(s: np.ndarray) -> float:
        # An invalid implement is infeasible: this constraint is -1 there, +1 elsewhere.
        return 1.0 if evaluate(s)[1] is not None else -1.0

    slsqp_cons = [{"type": "ineq", "fun": con, "args": (j,)} for j in range(len(cons))]
    slsqp_cons.append({"type": "ineq", "fun": valid})
    runs: list[dict[str, Any]] = []
    for s0 in candidates:
        res = minimize(
            fun,
            s0,
            method="SLSQP",
            bounds=[(0.0, 1.0)] * len(paths),
            constraints=slsqp_cons,
            options={"maxiter": maxiter, "ftol": 1e-10, "eps": _FD_STEP},
        )
        s = np.clip(res.x, 0.0, 1.0)
        f, metrics = evaluate(s)
        g = [c(metrics) for _, c in cons] if metrics is not None else [-1.0] * len(cons)
        runs.append(
            {
                "start": dict(zip(paths, (lower + s0 * width).tolist(), strict=True)),
                "params": dict(zip(paths, (lower + s * width).tolist(), strict=True)),
                "objective": f,
                "feasible": metrics is not None and all(v >= -1e-6 for v in g),
                "success": bool(res.success),
                "message": str(res.message),
                "_s": s,
            }
        )
    feasible = [r for r in runs if r["feasible"] and math.isfinite(r["objective"])]
    pool = feasible or [r for r in runs if math.isfinite(r["objective"])]
    if not pool:
        common = sorted(failures, key=lambda k: -failures[k])[:2]
        reasons = "; ".join(common) if common else "no start was evaluated"
        raise ParameterError(
            f"optimize found no valid implement within the bounds {dict(bounds)}: every start "
            f"failed ({reasons}); fix the objective or widen or move the bounds"
        )
    best = min(pool, key=lambda r: r["objective"])
    s_best = best.pop("_s")
    for r in runs:
        r.pop("_s", None)
    f_best, metrics_best = evaluate(s_best)
    assert metrics_best is not None
    values = {name: c(metrics_best) for name, c in cons}
    active_bounds = [f"{p} (lower)" for p, s in zip(paths, s_best, strict=True) if s <= 1e-6]
    active_bounds += [f"{p} (upper)" for p, s in zip(paths, s_best, strict=True) if s >= 1 - 1e-6]
    return OptimizationResult(
        params=best["params"],
        implement=with_params(implement, best["params"]),
        objective=f_best,
        start_objective=f_start,
        improvement=1.0 - f_best / f_start if math.isfinite(f_start) and f_start != 0 else math.nan,
        metrics=metrics_best,
        constraints=values,
        active_constraints=[n for n, v in values.items() if abs(v) <= ACTIVE_TOLERANCE],
        active_bounds=active_bounds,
        feasible=bool(best["feasible"]),
        success=bool(best["success"]),
        message=best["message"],
        starts=runs,
    )
