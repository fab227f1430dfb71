"""Normalised local sensitivities S_p = ∂ln M / ∂ln p of a design metric M to every
numeric implement parameter p (docs/model.md §2.6), ranked by |S_p|: "a 1 % change in p
changes M by S_p %".

Central differences in ln p with a relative step h (default 1e-3):
S ≈ (ln M(p(1+h)) − ln M(p(1−h))) / (ln(1+h) − ln(1−h)), exact for a power law, with a
truncation error O(h²) otherwise. The step balances that against the metrics' own noise:
they are spectral integrals converged to a relative ε ≈ 1e-9…1e-8, which puts an error
of about ε/h into S, so the total error h² + ε/h is smallest near h = ε^(1/3) ≈ 1e-3.
A parameter whose nominal value is 0 has no logarithmic sensitivity (NaN, with that
reason); so has one whose perturbed implement is invalid.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tillvib import validate as check
from tillvib._core import ParameterError, TillvibError
from tillvib.campaign import DEFAULT_TOLERANCE
from tillvib.design.metrics import METRICS, linear_metrics, metric_or_callable
from tillvib.errors import invalid
from tillvib.field import Field, FieldLike, as_field, soil_to_dict
from tillvib.implement import Implement
from tillvib.paths import get_param, numeric_paths, parameter_unit, with_params
from tillvib.results import Result, Table, Variable, Variables, facts

__all__ = ["SOIL_PATHS", "SensitivityResult", "sensitivity"]

#: The field's soil-variability parameters (docs/model.md §3.8) that :func:`sensitivity`
#: ranks beside the implement's when the field has soil variability.
SOIL_PATHS: tuple[str, ...] = ("field.soil.cv", "field.soil.correlation_length")


def _with_soil_value(field: Field, path: str, value: float) -> Field:
    """``field`` with its soil variability's parameter ``path`` set to ``value``."""
    assert field.soil is not None
    return field.with_soil({**soil_to_dict(field.soil), path.split(".")[-1]: value})


@dataclass(frozen=True)
class SensitivityResult(Result):
    """Sensitivities ranked by magnitude (NaN entries last). Its table (``to_pandas``,
    ``to_xarray``) has one row per parameter, in rank order; it has no plot (a ranked
    list reads best as its table)."""

    no_plot = "the ranked sensitivities are a table (to_pandas(), or its HTML)"

    metric: str
    """The metric differentiated."""
    nominal: float
    """The metric at the nominal implement."""
    params: list[str]
    """The parameter paths, ranked by the magnitude of their sensitivity."""
    values: list[float]
    """Nominal parameter values."""
    sensitivity: list[float]
    """∂ln M/∂ln p, in the order of ``params``."""
    note: list[str]
    """Why a sensitivity is NaN, or that it is one-sided ("" otherwise)."""
    step: float
    """The relative step h of the central differences in ln p."""

    def as_dict(self) -> dict[str, float]:
        """Path → sensitivity."""
        return dict(zip(self.params, self.sensitivity, strict=True))

    def __getitem__(self, path: str) -> float:
        try:
            return self.sensitivity[self.params.index(path)]
        except ValueError:
            raise ParameterError(
                f"no sensitivity for {path!r}; have {', '.join(self.params)}"
            ) from None

    def variables(self) -> Variables:
        """One row per parameter, ranked: its nominal value, unit, sensitivity, note."""
        dims = ("parameter",)
        data = {
            "value": Variable(dims, np.array(self.values, dtype=np.float64)),
            "unit": Variable(dims, np.array([parameter_unit(p) for p in self.params])),
            "sensitivity": Variable(dims, np.array(self.sensitivity, dtype=np.float64), "1"),
            "note": Variable(dims, np.array(self.note)),
        }
        return Variables(data, {"parameter": np.array(self.params)})

    def provenance(self) -> dict[str, str | int | float]:
        return {**super().provenance(), "metric": self.metric, "nominal": self.nominal}

    def html_tables(self) -> list[Table]:
        head = [["metric", self.metric, METRICS.get(self.metric, "")],
                ["nominal", self.nominal, METRICS.get(self.metric, "")],
                ["step (in ln p)", self.step, ""]]  # fmt: skip
        rows = [
            [p, v, parameter_unit(p), s, n]
            for p, v, s, n in zip(
                self.params, self.values, self.sensitivity, self.note, strict=True
            )
        ]
        header = ["parameter", "value", "unit", "d ln M / d ln p", "note"]
        return [facts("sensitivity", head), Table("ranked", header, rows)]

    def to_text(self) -> str:
        """A ranked text table: path, nominal value, sensitivity, note."""
        lines = [
            f"sensitivity of {self.metric} = {self.nominal:.6g} "
            f"(d ln M / d ln p, step {self.step:g})"
        ]
        width = max(len(p) for p in self.params)
        for p, v, s, r in zip(self.params, self.values, self.sensitivity, self.note, strict=True):
            lines.append(f"  {p.ljust(width)}  {v:>12.6g}  {s:>+10.4f}  {r}")
        return "\n".join(lines)


def sensitivity(
    implement: Implement,
    field: FieldLike,
    speed: float,
    metric: str | Callable[[Implement, Any, float], float] = "rms_depth_deviation",
    params: Sequence[str] | None = None,
    step: float = 1e-3,
    tolerance: float = DEFAULT_TOLERANCE,
) -> SensitivityResult:
    """Normalised sensitivities of ``metric`` (a column of
    :data:`tillvib.design.metrics.METRICS` or a callable ``(implement, field, speed) ->
    float``) to ``params`` (default: every numeric parameter, and with soil variability
    in the field its :data:`SOIL_PATHS`), ranked."""
    check.implement("implement", implement)
    step = check.number("step", step)
    if not 0.0 < step < 0.1:
        raise invalid("step", step, "need 0 < step < 0.1")
    metric = metric_or_callable("metric", metric)
    speed = check.number("speed", speed, positive=True)
    tolerance = check.number("tolerance", tolerance, positive=True)
    field = as_field(field)
    if params is not None:
        paths = check.names("params", params)
    else:
        paths = numeric_paths(implement) + (list(SOIL_PATHS) if field.soil is not None else [])
    for p in paths:
        if p in SOIL_PATHS:
            if field.soil is None:
                raise invalid("params", p, "the field has no soil variability (docs/model.md §3.8)")
        else:
            get_param(implement, p)

    def evaluate(imp: Implement, fld: Field = field) -> float:
        if callable(metric):
            return float(metric(imp, fld, speed))
        return linear_metrics(imp, fld, speed, tolerance)[metric]

    def perturbed(path: str, value: float) -> float:
        if path in SOIL_PATHS:
            return evaluate(implement, _with_soil_value(field, path, value))
        return evaluate(with_params(implement, {path: value}))

    nominal = evaluate(implement)
    name = metric if isinstance(metric, str) else getattr(metric, "__name__", "metric")
    rows: list[tuple[str, float, float, str]] = []
    for path in paths:
        p0 = (
            float(getattr(field.soil, path.split(".")[-1]))
            if path in SOIL_PATHS
            else float(get_param(implement, path))
        )
        if p0 == 0.0:
            rows.append((path, p0, math.nan, "nominal value 0: no logarithmic sensitivity"))
            continue
        note = ""
        try:
            up = perturbed(path, p0 * (1 + step))
        except TillvibError as err:
            rows.append((path, p0, math.nan, f"perturbed implement invalid: {err}"))
            continue
        try:
            down = perturbed(path, p0 * (1 - step))
            span = math.log1p(step) - math.log1p(-step)
        except TillvibError:
            # p sits at the edge of its valid range (e.g. a contact exponent of 1):
            # a one-sided difference, first order in the step.
            down, span, note = nominal, math.log1p(step), "one-sided (p at its limit)"
        if up > 0 and down > 0 and nominal > 0:
            s = (math.log(up) - math.log(down)) / span
        elif nominal != 0.0:
            s = (up - down) / (span * nominal)
        else:
            rows.append((path, p0, math.nan, "metric is 0 at the nominal point"))
            continue
        rows.append((path, p0, s, note))
    rows.sort(key=lambda r: (math.isnan(r[2]), -abs(r[2]) if not math.isnan(r[2]) else 0.0))
    return SensitivityResult(
        metric=name,
        nominal=nominal,
        params=[r[0] for r in rows],
        values=[r[1] for r in rows],
        sensitivity=[r[2] for r in rows],
        note=[r[3] for r in rows],
        step=step,
    )
