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

On a carrier (docs/model.md §2.11) both forward models are the implement and its vehicle
together: the filter steps the combined linear system the engine assembles
(:meth:`tillvib.LinearModel.carrier_system`, s = (Δq, z_c, θ_c)), with two more inputs,
the heights under the front and rear tyres, read at V₀ t + X_f and V₀ t + X_r.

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
    O, O₁ and W at each time, ``heights`` (n, 3) — (n, 5) on a carrier, the front and
    rear tyres' heights after them."""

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
    """Or the soil heights under O, O₁ and W at each time, m; shape (n, 3), or (n, 5) with
    the front and rear tyres' after them for an implement on a carrier."""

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
        if self.heights is not None and np.shape(self.heights) not in ((t.size, 3), (t.size, 5)):
            raise invalid(
                "measurement.heights",
                f"shape {np.shape(self.heights)}",
                f"need ({t.size}, 3) (O, O1, W at each time), or ({t.size}, 5) on a carrier "
                "(and the front and rear tyres)",
            )


def reading_offsets(implement: Implement) -> FloatArray:
    """X relative to A of every point that reads the soil: O, O₁, W, and on a carrier
    (docs/model.md §2.11) the front and rear tyres after them, m."""
    offsets = list(implement.track_offsets())
    if implement.carrier is not None:
        offsets += list(implement.tyre_offsets())
    return np.asarray(offsets, dtype=float)


def track_heights(implement: Implement, measurement: Measurement) -> FloatArray:
    """Soil heights under O, O₁, W (and on a carrier the front and rear tyres) at the
    measured times, (n, 3) or (n, 5)."""
    offsets = reading_offsets(implement)
    if measurement.heights is not None:
        heights = np.asarray(measurement.heights, dtype=float)
        if heights.shape[1] != offsets.size:
            raise invalid(
                "measurement.heights",
                f"shape {heights.shape}",
                f"this implement reads the soil at {offsets.size} points "
                + (
                    "(O, O1, W and the carrier's front and rear tyres): give (n, 5)"
                    if offsets.size == 5
                    else "(O, O1, W; it has no carrier): give (n, 3)"
                ),
            )
        return heights
    x, z = np.asarray(measurement.x, dtype=float), np.asarray(measurement.z, dtype=float)
    if x.shape != z.shape or x.ndim != 1 or np.any(np.diff(x) <= 0):
        raise invalid(
            "measurement.x", f"shape {x.shape}", "must increase and have the shape of `z`"
        )
    at = measurement.speed * np.asarray(measurement.t)[:, None] + offsets[None, :]
    if at.min() < x[0] or at.max() > x[-1]:
        raise invalid(
            "measurement.x",
            f"[{x[0]:.3f}, {x[-1]:.3f}] m",
            f"the run reads X = [{at.min():.3f}, {at.max():.3f}] m (A at X = speed * t): "
            "extend the profile",
        )
    return np.stack([np.interp(at[:, j], x, z) for j in range(offsets.size)], axis=1)


def second_order(
    lin: Any,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(M, C, K, B, B_d, depth) of M s̈ + C ṡ + K s = B u + B_d u̇, Δh = u_W − depth · s:
    the implement's linear model (s = Δq, u = (ξ_O, ξ_O₁, ξ_W)), or on a carrier the
    combined system the engine assembles (s = (Δq, z_c, θ_c), u with the front and rear
    tyres' heights after them; docs/model.md §2.11)."""
    combined = lin.carrier_system()
    if combined is not None:
        m, c, k, b, bd, depth, _ = combined
        return m, c, k, b, bd, depth
    return lin.m, lin.c, lin.k, lin.b, lin.bd, np.asarray(lin.depth_q)


def state_space(lin: Any) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """(A, B, C, D, M₀⁻¹B_d) of the linear model in the state x = (s, ṡ − M₀⁻¹B_d u)
    with input u and output Δh: ẋ = A x + B u, Δh = C x + D u. Without a carrier
    s = Δq and u = (ξ_O, ξ_O₁, ξ_W); on a carrier s = (Δq, z_c, θ_c) and u has the front
    and rear tyres' heights after them (:func:`second_order`)."""
    m, c, k, b, bd, depth = (np.asarray(x, dtype=np.float64) for x in second_order(lin))
    n = m.shape[0]
    minv_bd = np.asarray(np.linalg.solve(m, bd), dtype=np.float64)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(m, k)
    a[n:, n:] = -np.linalg.solve(m, c)
    bb: FloatArray = np.vstack([minv_bd, np.linalg.solve(m, b - c @ minv_bd)])
    cc: FloatArray = np.hstack([-depth[None, :], np.zeros((1, n))])
    d = np.zeros((1, b.shape[1]))
    d[0, 2] = 1.0  # Δh = u_W − depth · s
    return a, bb, cc, d, minv_bd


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
    # on a carrier the tyres read ahead of the implement: the run's profile reaches them
    offsets = reading_offsets(implement)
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
    lin = implement.linearize()
    if not all(lin.equilibrium.in_contact):
        raise ParameterError(
            "a roller lifts at equilibrium: " + "; ".join(lin.equilibrium.warnings)
        )
    u = track_heights(implement, m)
    a, b, c, d, minv_bd = state_space(lin)
    _, _, k, bu, _, _ = second_order(lin)
    q0 = np.linalg.solve(k, bu @ u[0])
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
    if implement.carrier is not None:
        # the combined system's transfer-function polynomials (degree 6-8, poles near 1)
        # lose digits at small steps: filter each mode of Φ instead
        modal = _modal_response(ad, bd, cd, dd, du)
        if modal is None:  # eigenvectors too ill-conditioned: step the state
            _, y, _ = lsim((a, b, c, d), u, t - t[0], X0=x0, interp=True)
            return np.asarray(y, dtype=float).reshape(-1)
        carried: FloatArray = out + modal
        return carried
    for j in range(u.shape[1]):
        num, den = ss2tf(ad, bd, cd, dd, input=j)
        out += lfilter(num[0], den, du[:, j])
    return out


#: Largest condition number of Φ's eigenvector matrix the modal filter accepts.
MODAL_CONDITION = 1e6


def _modal_response(
    ad: FloatArray, bd: FloatArray, cd: FloatArray, dd: FloatArray, du: FloatArray
) -> FloatArray | None:
    """The zero-state response y_k = C x_k + D u_k of x_{k+1} = Φ x_k + Γ u_k as one
    first-order recursive filter per eigenvalue λ of Φ = V Λ V⁻¹ (w_{k+1} = λ w_k +
    (V⁻¹Γ u_k)), at C speed; None when V's condition number exceeds
    :data:`MODAL_CONDITION`."""
    from scipy.signal import lfilter

    lam, v = np.linalg.eig(ad)
    if not np.linalg.cond(v) <= MODAL_CONDITION:
        return None
    drive = du @ np.linalg.solve(v, bd.astype(complex)).T  # (n, modes)
    weights = (cd @ v)[0]
    y = np.zeros(du.shape[0], dtype=complex)
    for i, li in enumerate(lam):
        y += weights[i] * lfilter([0.0, 1.0], [1.0, -li], drive[:, i])
    out: FloatArray = y.real + du @ dd[0]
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
