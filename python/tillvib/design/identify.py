"""Least-squares identification of implement parameters (e.g. roller contact stiffness
and damping, the soil's c3 and k3; docs/model.md §2.6) from a measured depth-deviation time
series under a measured profile at a known speed — the identification the paper asks
for, soil by soil.

Forward model: by default the engine (:func:`tillvib.simulate`) on the measured profile,
with its linear model (or the nonlinear one); alternatively, and as its cross-check,
the exact linear model about the flat-soil equilibrium (docs/model.md §2.4) integrated
exactly for first-order-hold inputs (:func:`scipy.signal.cont2discrete`, run as
recursive filters). Both start from the static equilibrium under the first sample's
heights (docs/model.md §2.5). The points O, O₁, W read the profile at
X_P(t) = V₀ t + X_P,ref. To avoid differentiating the measured profile, the filter's
state is (Δq, Δq̇ − M₀⁻¹B_d u), in which the input-rate term B_d u̇ disappears.

Standard errors come from the Jacobian J (central differences) and the residual
variance s² = RSS/(N − p): cov = s² (JᵀJ)⁻¹, valid for independent measurement noise.
A request is refused (:class:`tillvib.ParameterError`, naming the parameters) when a
parameter has no effect on the depth deviation or when the column-normalised Jacobian's
condition number exceeds :data:`MAX_CONDITION` = 1e6: a combination of parameters whose
effect is a millionth of their separate effects is below what the data can separate
(its standard error would be ~1e6 times a single parameter's) and near the accuracy of
the finite-difference Jacobian itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib import fitting
from tillvib import validate as check
from tillvib._core import ParameterError, TillvibError
from tillvib.errors import invalid, missing, unknown
from tillvib.field import Field
from tillvib.implement import Implement
from tillvib.paths import get_param, parameter_unit, with_params
from tillvib.results import Result, Table, Variable, Variables, facts
from tillvib.simulate import simulate

__all__ = [
    "IdentificationResult",
    "Measurement",
    "engine_depth_response",
    "identify",
    "linear_depth_response",
    "state_space",
]

FloatArray = npt.NDArray[np.float64]

#: Largest accepted condition number of the column-normalised Jacobian.
MAX_CONDITION = 1e6
#: Relative step of the central-difference Jacobian: the forward model is deterministic
#: to round-off (~1e-15), so the error is the O(h²) truncation, ~1e-8.
JACOBIAN_STEP = 1e-4


@dataclass(frozen=True)
class Measurement:
    """A measured run: times ``t`` (s, uniform), the depth deviation Δh(t) (m), the
    travel ``speed`` (m/s), and either the measured profile ``x``, ``z`` (m; X the ground
    coordinate along travel with the hitch point A at X = V₀ t) or the soil heights under
    O, O₁ and W at each time, ``heights`` (n, 3)."""

    t: FloatArray
    """Sample times, s (uniform, at least 8)."""
    depth_deviation: FloatArray
    """Measured Δh at each time, m."""
    speed: float
    """Travel speed, m/s."""
    x: FloatArray | None = None
    """Measured profile positions along travel, m (with ``z``)."""
    z: FloatArray | None = None
    """Measured profile heights at ``x``, m."""
    heights: FloatArray | None = None
    """Or the soil heights under O, O₁ and W at each time, m; shape (n, 3)."""

    @classmethod
    def coerce(cls, m: Any) -> Measurement:
        """A :class:`Measurement` from itself or from a mapping with the same keys."""
        if isinstance(m, Measurement):
            return m
        if not isinstance(m, Mapping):
            raise invalid(
                "measurement",
                m,
                "give a tillvib.design.Measurement or a dict with t, depth_deviation, speed "
                "and x, z or heights",
            )
        keys = ("t", "depth_deviation", "speed", "x", "z", "heights")
        extra = sorted(str(k) for k in m if k not in keys)
        if extra:
            raise unknown(f"measurement.{extra[0]}", keys)
        absent = [k for k in ("t", "depth_deviation", "speed") if k not in m]
        if absent:
            raise missing(f"measurement.{absent[0]}", "t, depth_deviation and speed are needed")
        arr = {
            k: check.numbers(f"measurement.{k}", v, finite=False)
            for k, v in m.items()
            if k != "speed"
        }
        speed = check.number("measurement.speed", m["speed"], positive=True)
        return cls(speed=speed, **arr)

    def validate(self) -> None:
        """Raises :class:`tillvib.ParameterError` unless the measurement is usable (uniform times,
        matching shapes, a profile or heights).
        """
        t, dh = np.asarray(self.t), np.asarray(self.depth_deviation)
        if t.ndim != 1 or t.size < 8:
            raise invalid("measurement.t", f"shape {t.shape}", "must be 1-D, at least 8 samples")
        if dh.shape != t.shape:
            raise invalid(
                "measurement.depth_deviation",
                f"shape {dh.shape}",
                f"must have the shape of t, {t.shape}",
            )
        steps = np.diff(t)
        given = [
            (n, getattr(self, n)) for n in ("x", "z", "heights") if getattr(self, n) is not None
        ]
        for name, values in (("t", t), ("depth_deviation", dh), *given):
            if not np.all(np.isfinite(values)):
                raise invalid(f"measurement.{name}", "non-finite values", "must be finite")
        if np.any(steps <= 0) or np.ptp(steps) > 1e-6 * steps.mean():
            raise invalid(
                "measurement.t", "uneven steps", "must be uniformly spaced and increasing"
            )
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise invalid("measurement.speed", self.speed, "must be > 0 m/s")
        if (self.heights is None) == (self.x is None or self.z is None):
            raise missing("measurement.x", "give either x and z (a profile) or heights")
        if self.heights is not None and np.shape(self.heights) != (t.size, 3):
            raise invalid(
                "measurement.heights",
                f"shape {np.shape(self.heights)}",
                f"need ({t.size}, 3) (O, O1, W at each time)",
            )


def track_heights(implement: Implement, measurement: Measurement) -> FloatArray:
    """Soil heights under O, O₁, W at the measured times, (n, 3)."""
    if measurement.heights is not None:
        return np.asarray(measurement.heights, dtype=float)
    x, z = np.asarray(measurement.x, dtype=float), np.asarray(measurement.z, dtype=float)
    if x.shape != z.shape or x.ndim != 1 or np.any(np.diff(x) <= 0):
        raise invalid(
            "measurement.x", f"shape {x.shape}", "must increase and have the shape of `z`"
        )
    offsets = np.asarray(implement.track_offsets())
    at = measurement.speed * np.asarray(measurement.t)[:, None] + offsets[None, :]
    if at.min() < x[0] or at.max() > x[-1]:
        raise invalid(
            "measurement.x",
            f"[{x[0]:.3f}, {x[-1]:.3f}] m",
            f"the run reads X = [{at.min():.3f}, {at.max():.3f}] m (A at X = speed * t): "
            "extend the profile",
        )
    return np.stack([np.interp(at[:, j], x, z) for j in range(3)], axis=1)


def state_space(lin: Any) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(A, B, C, D, M₀⁻¹B_d) of the linear model in the state x = (Δq, Δq̇ − M₀⁻¹B_d u)
    with input u = (ξ_O, ξ_O₁, ξ_W) and output Δh: ẋ = A x + B u, Δh = C x + D u."""
    n = lin.dof
    minv_bd = np.linalg.solve(lin.m, lin.bd)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(lin.m, lin.k)
    a[n:, n:] = -np.linalg.solve(lin.m, lin.c)
    b = np.vstack([minv_bd, np.linalg.solve(lin.m, lin.b - lin.c @ minv_bd)])
    c = np.hstack([-np.asarray(lin.depth_q)[None, :], np.zeros((1, n))])
    d = np.array([[0.0, 0.0, 1.0]])
    return a, b, c, d, minv_bd


def engine_depth_response(
    implement: Implement, measurement: Any, model: str = "linear"
) -> FloatArray:
    """Δh(t) for the measured run from the engine (:func:`tillvib.simulate`, docs/model.md
    §2.5) on the measured profile: ``model="linear"`` (its exact discretisation of the
    linear model, the same as :func:`linear_depth_response`) or ``"nonlinear"``."""

    m = Measurement.coerce(measurement)
    m.validate()
    if m.heights is not None:
        raise ParameterError(
            "the engine forward model needs the measured profile (x, z), not heights per "
            "track; use forward='filter' for heights"
        )
    track_heights(implement, m)  # checks that the profile covers the run
    t = np.asarray(m.t, dtype=float)
    dt = float(t[1] - t[0])
    offsets = np.asarray(implement.track_offsets())
    # The engine's profile starts under the rearmost point at the run's start and is
    # read every V dt: resample the measurement onto exactly that grid.
    x0 = m.speed * t[0] + offsets.min()
    # (a few samples of margin at the end: the engine asks for slightly more than it reads)
    count = math.ceil((m.speed * (t[-1] - t[0]) + np.ptp(offsets)) / (m.speed * dt)) + 16
    grid = x0 + m.speed * dt * np.arange(count)
    heights = np.interp(grid, np.asarray(m.x, dtype=float), np.asarray(m.z, dtype=float))
    trace = simulate(
        implement,
        Field.measured(grid - grid[0], heights),
        m.speed,
        (t.size - 1) * dt,
        dt=dt,
        model=model,
        warmup=0.0,
    )
    out = np.asarray(trace.depth_deviation, dtype=float)
    if out.size < t.size:
        raise ParameterError(
            f"the engine returned {out.size} samples for {t.size} measured ones"
        )  # pragma: no cover - the engine counts (duration/dt + 1) steps
    return out[: t.size]


def linear_depth_response(
    implement: Implement, measurement: Any, exact_loop: bool = False
) -> FloatArray:
    """The linear model's depth deviation Δh(t) for the measured run, m: exact for
    inputs linear between samples (first-order hold). ``exact_loop`` steps the state
    with :func:`scipy.signal.lsim` instead of the equivalent recursive filters (slower;
    a cross-check)."""
    from scipy.signal import cont2discrete, lfilter, lsim, ss2tf

    m = Measurement.coerce(measurement)
    m.validate()
    if implement.carrier is not None:
        raise invalid(
            "carrier",
            "a carrying vehicle",
            "the filter forward model does not include a carrier yet (docs/model.md §2.11): "
            "identify the implement with A held fixed (remove the carrier)",
        )
    lin = implement.linearize()
    if not all(lin.equilibrium.in_contact):
        raise ParameterError(
            "a roller lifts at equilibrium: " + "; ".join(lin.equilibrium.warnings)
        )
    u = track_heights(implement, m)
    a, b, c, d, minv_bd = state_space(lin)
    q0 = np.linalg.solve(lin.k, lin.b @ u[0])
    x0 = np.concatenate([q0, -minv_bd @ u[0]])
    t = np.asarray(m.t, dtype=float)
    if exact_loop:
        _, y, _ = lsim((a, b, c, d), u, t - t[0], X0=x0, interp=True)
        return np.asarray(y, dtype=float).reshape(-1)
    # x0 is the steady state under u[0]: the response is that constant plus the
    # zero-state response to u - u[0], which a recursive filter computes at C speed.
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), float(t[1] - t[0]), method="foh")
    out = np.full(t.size, float((c @ x0 + d @ u[0])[0]))
    du = u - u[0]
    for j in range(3):
        num, den = ss2tf(ad, bd, cd, dd, input=j)
        out += lfilter(num[0], den, du[:, j])
    return out


@dataclass(frozen=True)
class IdentificationResult(Result):
    """Estimates with standard errors (from the Jacobian and the residual variance).
    Its table (``to_pandas``, ``to_xarray``) has one row per parameter, the correlation
    matrix as ``correlation_<path>`` columns; it has no plot of its own (the fit's
    residual is ``residual``, one number a sample, to plot against the measurement's
    times)."""

    no_plot = "plot its residual against the measurement's times (result.residual)"

    params: list[str]
    """The identified parameter paths."""
    estimate: dict[str, float]
    """Path → estimate."""
    standard_error: dict[str, float]
    """Path → standard error of the estimate."""
    start: dict[str, float]
    """Path → the start value (the implement's own)."""
    correlation: FloatArray
    """Correlation matrix of the estimates, in the order of ``params``."""
    residual_rms: float
    """RMS of the fit residual, m."""
    residual: FloatArray
    """Model minus measurement at each sample, m."""
    condition: float
    """Condition number of the column-normalised Jacobian at the estimate."""
    implement: Implement
    """The implement with the estimates."""

    def variables(self) -> Variables:
        """One row per parameter: estimate, standard error, start, unit, and the
        correlation with every other estimate (dimension ``with``)."""
        dims = ("parameter",)
        units = [parameter_unit(p) for p in self.params]
        data = {
            name: Variable(dims, np.array([getattr(self, name)[p] for p in self.params]))
            for name in ("estimate", "standard_error", "start")
        }
        data["unit"] = Variable(dims, np.array(units))
        data["correlation"] = Variable(("parameter", "with"), np.asarray(self.correlation), "1")
        names = np.array(self.params)
        return Variables(data, {"parameter": names, "with": names})

    def provenance(self) -> dict[str, str | int | float]:
        return {
            **super().provenance(),
            "residual_rms": self.residual_rms,
            "condition": self.condition,
        }

    def html_tables(self) -> list[Table]:
        head = [["fit residual RMS", self.residual_rms, "m"],
                ["condition number", self.condition, ""],
                ["samples", len(self.residual), ""]]  # fmt: skip
        rows = [
            [p, self.estimate[p], self.standard_error[p], self.start[p], parameter_unit(p)]
            for p in self.params
        ]
        header = ["parameter", "estimate", "standard error", "start", "unit"]
        return [facts("identification", head), Table("estimates", header, rows)]

    def __str__(self) -> str:
        lines = [f"identified (fit residual RMS {self.residual_rms:.4g} m):"]
        for p in self.params:
            lines.append(
                f"  {p} = {self.estimate[p]:.6g} ± {self.standard_error[p]:.3g} "
                f"(start {self.start[p]:.6g})"
            )
        return "\n".join(lines)


def identify(
    implement: Implement,
    measurement: Any,
    params: Sequence[str],
    forward: str = "engine",
    model: str = "linear",
    max_nfev: int = 200,
) -> IdentificationResult:
    """Fits ``params`` (docs/model.md §2.6 paths, starting from ``implement``'s values, which
    must be non-zero) to the measured depth deviation by least squares.

    ``forward="engine"`` simulates the run with :func:`tillvib.simulate` on the measured
    profile (``model`` "linear" or "nonlinear"); ``"filter"`` uses
    :func:`linear_depth_response` (linear only; accepts heights per track)."""
    check.implement("implement", implement)
    m = Measurement.coerce(measurement)
    m.validate()
    dh = np.asarray(m.depth_deviation)
    if np.ptp(dh) == 0.0:
        raise invalid(
            "measurement.depth_deviation",
            f"constant {float(dh[0]):g} m",
            "holds no response to identify parameters from (every sample equal): "
            "check the sensor's channel and units",
        )
    params = check.names("params", params)
    if not params or len(set(params)) != len(params):
        raise invalid("params", params, "give distinct paths")
    max_nfev = check.integer("max_nfev", max_nfev, 1, 10**6)
    start = {p: float(get_param(implement, p)) for p in params}
    zero = [p for p, v in start.items() if v == 0.0]
    if zero:
        raise invalid(
            zero[0],
            0.0,
            f"cannot identify {', '.join(zero)} from a start value of 0: set a "
            "non-zero value in the implement as the guess",
        )
    check.choice("forward", forward, ("engine", "filter"))
    if model not in ("linear", "nonlinear") or (forward == "filter" and model != "linear"):
        raise invalid("model", model, "'linear', or 'nonlinear' with forward='engine'")
    if forward == "engine" and m.heights is not None:
        forward = "filter"  # the engine reads a profile; heights per track need the filter

    def response(imp: Implement) -> FloatArray:
        if forward == "engine":
            return engine_depth_response(imp, m, model)
        return linear_depth_response(imp, m)

    measured = np.asarray(m.depth_deviation, dtype=float)
    if len(params) >= measured.size:
        raise ParameterError("more parameters than samples: nothing to fit")
    scale = float(np.sqrt(np.mean(measured**2))) or 1.0

    def residual(s: FloatArray) -> FloatArray:
        try:
            imp = with_params(
                implement, {p: start[p] * float(v) for p, v in zip(params, s, strict=True)}
            )
            misfit: FloatArray = response(imp) - measured
            return misfit
        except TillvibError:
            return np.full(measured.size, 1e3 * scale)

    s0 = np.ones(len(params))
    r0 = residual(s0)
    if np.all(r0 == 1e3 * scale):
        response(implement)  # raises the real reason
    fit = fitting.least_squares_fit(
        residual,
        s0,
        params,
        lower=np.full(len(params), 1e-3),
        upper=np.full(len(params), 1e3),
        rel_step=JACOBIAN_STEP,
        parameter="params",
        max_condition=MAX_CONDITION,
        options=dict(x_scale="jac", max_nfev=max_nfev),
    )
    s, r, se, condition = fit.x, fit.residual, fit.standard_error, fit.condition
    corr = fit.correlation
    estimate = {p: start[p] * float(v) for p, v in zip(params, s, strict=True)}
    return IdentificationResult(
        params=params,
        estimate=estimate,
        standard_error={p: abs(start[p]) * float(e) for p, e in zip(params, se, strict=True)},
        start=start,
        correlation=corr,
        residual_rms=float(np.sqrt(np.mean(r**2))),
        residual=r,
        condition=condition,
        implement=with_params(implement, estimate),
    )
