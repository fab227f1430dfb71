"""Design-study files for ``tillvib sweep`` and ``tillvib optimize``: one TOML with the
implement, the field and a ``[sweep]`` or ``[optimize]`` table.

``[implement]`` and ``[field]`` are those of every tillvib file (:mod:`tillvib.config`,
read by the same functions): a preset and/or the ``Implement.to_dict()`` parameters,
``[[implement.rollers]]`` tables and dotted paths such as ``"rollers.0.k"``; a field's
class, gd0 or measured survey over :data:`tillvib.field.DEFAULT_BAND` unless ``band``
is given. This module adds the ``[sweep]`` and ``[optimize]`` tables.

```toml
[implement]              # a preset and/or docs/model.md §2.6 parameters (names or paths)
preset = "row-unit"
l_ab = 0.5
"rollers.0.k" = 70000.0
[field]                  # ISO 8608 class, or gd0 (m^3) with w and band (cycles/m)
class = "C"
[sweep]
speed = 2.0              # m/s (or speed_kmh)
metric = ["rms_depth_deviation", "exceedance_fraction"]
tolerance = 0.02         # m
workers = 2
# method = "montecarlo"  # with runs = 64, duration = 30.0 (s), seed, model, dt
csv = "sweep.csv"        # written relative to this file (optional)
plot = "sweep.png"       # heat map / line plot of the first metric (optional)
[sweep.params]
l_ab = [0.3, 0.4, 0.5]
"e.0" = { start = -0.5, stop = -0.1, num = 5 }

# or, instead of [sweep]:
[optimize]
speed = 2.0
objective = "rms_depth_deviation"
starts = 4
seed = 0
output = "optimum.toml"  # the optimised implement (optional)
[optimize.bounds]
l_ab = [0.2, 1.0]
[optimize.constraints]
min_load_share = 0.25
frequency_outside = [4.0, 6.0]
```

Every error is a :class:`tillvib.ParameterError` with the file as ``path``, the line as
``line`` and the full key (``sweep.params.l_ab``, ``implement.rollers[0].k``) as
``parameter``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tillvib.config import field_from_table, setting, speed
from tillvib.design.metrics import METRICS, metric_columns
from tillvib.design.optimize import _constraint_functions
from tillvib.document import (
    Document,
    check_sections,
    integer,
    number,
    read_document,
    string,
    too_deep,
)
from tillvib.errors import TillvibError, invalid
from tillvib.implement import implement_from_table
from tillvib.paths import get_param

__all__ = ["load_study"]

_MONTECARLO_KEYS = ("runs", "duration", "seed", "model", "dt", "shard_size")
_SWEEP_KEYS = (
    "speed",
    "speed_kmh",
    "metric",
    "method",
    "tolerance",
    "workers",
    "csv",
    "plot",
    "params",
    *_MONTECARLO_KEYS,
)
_OPTIMIZE_KEYS = (
    "speed",
    "speed_kmh",
    "objective",
    "tolerance",
    "starts",
    "seed",
    "maxiter",
    "output",
    "bounds",
    "constraints",
)
_METHODS = ("analytic", "montecarlo")
_RANGE_KEYS = ("start", "stop", "num")


def load_study(path: str | os.PathLike[str], kind: str) -> dict[str, Any]:
    """Reads a design-study file; ``kind`` is ``"sweep"`` or ``"optimize"``. Returns the
    keyword arguments of :func:`tillvib.sweep` / :func:`tillvib.optimize` plus the output
    paths (``csv``, ``plot``, ``output``), resolved relative to the file."""
    if kind not in ("sweep", "optimize"):
        raise invalid("kind", kind, "a study file is 'sweep' or 'optimize'")
    doc = read_document(path)
    try:
        return _study(doc, kind)
    except RecursionError:
        raise too_deep(doc.path) from None


def _study(doc: Document, kind: str) -> dict[str, Any]:
    check_sections(doc, ("implement", "carrier", "field", kind), f"{kind} file")
    if kind not in doc.data:
        raise doc.missing(kind, f"a {kind} file needs a [{kind}] table")
    implement = implement_from_table(
        doc, doc.data.get("implement"), carrier=doc.data.get("carrier")
    )
    out: dict[str, Any] = {
        "implement": implement,
        "field": field_from_table(doc, doc.data.get("field")),
    }
    table = doc.data[kind]
    allowed = _SWEEP_KEYS if kind == "sweep" else _OPTIMIZE_KEYS
    for key in table:
        if key not in allowed:
            raise doc.unknown(f"{kind}.{key}", allowed)
    v = speed(doc, table, kind)
    if v is None:
        raise doc.missing(f"{kind}.speed", "give speed (m/s) or speed_kmh")
    out["speed"] = v
    if "tolerance" in table:
        out["tolerance"] = number(doc, f"{kind}.tolerance", table["tolerance"], positive=True)
    if kind == "sweep":
        _sweep(doc, table, implement, out)
    else:
        _optimize(doc, table, implement, out)
    return out


def _output(doc: Document, key: str, table: Mapping[str, Any], name: str) -> Path | None:
    if name not in table:
        return None
    p = Path(string(doc, key, table[name]))
    return p if p.is_absolute() else doc.base_dir / p


def _check_path(doc: Document, implement: Any, path: str, key: str) -> None:
    if not isinstance(path, str) or path == "speed":
        return
    try:
        get_param(implement, path)
    except TillvibError as err:
        raise doc.error(err, key) from None


def _sweep(doc: Document, table: Mapping[str, Any], implement: Any, out: dict[str, Any]) -> None:
    params = table.get("params")
    if not isinstance(params, Mapping) or not params:
        raise doc.missing("sweep.params", "give [sweep.params] with path = [values, ...]")
    out["params"] = {}
    for p, spec in params.items():
        key = f"sweep.params.{p}"
        _check_path(doc, implement, p, key)
        out["params"][p] = _values(doc, key, spec)
    if "metric" in table:
        metric = table["metric"]
        names = [metric] if isinstance(metric, str) else metric
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise doc.invalid("sweep.metric", metric, "give a metric name or a list of them")
        try:
            metric_columns(names)
        except TillvibError as err:
            raise doc.error(err, "sweep.metric") from None
        out["metric"] = metric
    method = string(doc, "sweep.method", table.get("method", "analytic"), _METHODS)
    if "method" in table:
        out["method"] = method
    if "workers" in table:
        out["workers"] = integer(doc, "sweep.workers", table["workers"], 1)
    for key in _MONTECARLO_KEYS:
        if key not in table:
            continue
        full, value = f"sweep.{key}", table[key]
        if method != "montecarlo":
            raise doc.invalid(full, value, 'only with method = "montecarlo"')
        out[key] = setting(doc, full, key, value)
    out["csv"] = _output(doc, "sweep.csv", table, "csv")
    out["plot"] = _output(doc, "sweep.plot", table, "plot")


def _values(doc: Document, key: str, spec: Any) -> list[float]:
    if isinstance(spec, Mapping):
        for name in spec:
            if name not in _RANGE_KEYS:
                raise doc.unknown(f"{key}.{name}", _RANGE_KEYS)
        if set(spec) != set(_RANGE_KEYS):
            raise doc.invalid(key, dict(spec), "give { start = ..., stop = ..., num = ... }")
        start = number(doc, f"{key}.start", spec["start"])
        stop = number(doc, f"{key}.stop", spec["stop"])
        num = integer(doc, f"{key}.num", spec["num"], 1)
        return [float(v) for v in np.linspace(start, stop, num)]
    if isinstance(spec, list) and spec:
        return [number(doc, f"{key}[{i}]", v) for i, v in enumerate(spec)]
    raise doc.invalid(key, spec, "give a list of values or { start = ..., stop = ..., num = ... }")


def _optimize(doc: Document, table: Mapping[str, Any], implement: Any, out: dict[str, Any]) -> None:
    bounds = table.get("bounds")
    if not isinstance(bounds, Mapping) or not bounds:
        raise doc.missing("optimize.bounds", "give [optimize.bounds] with path = [lower, upper]")
    out["bounds"] = {}
    for p, v in bounds.items():
        key = f"optimize.bounds.{p}"
        _check_path(doc, implement, p, key)
        if not (isinstance(v, list) and len(v) == 2):
            raise doc.invalid(key, v, "give [lower, upper]")
        lo, hi = (number(doc, f"{key}[{i}]", x) for i, x in enumerate(v))
        if not lo < hi:
            raise doc.invalid(key, v, "need lower < upper")
        out["bounds"][p] = (lo, hi)
    constraints = table.get("constraints", {})
    if not isinstance(constraints, Mapping):
        raise doc.invalid("optimize.constraints", constraints, "must be a table name = limit")
    out["constraints"] = {}
    for name, value in constraints.items():
        key = f"optimize.constraints.{name}"
        if isinstance(value, list):
            value = tuple(value)
        try:  # the optimiser's own rules for a constraint, checked where it is written
            _constraint_functions({name: value})
        except TillvibError as err:
            raise doc.error(err, key) from None
        out["constraints"][name] = value
    if "objective" in table:
        out["objective"] = string(doc, "optimize.objective", table["objective"], tuple(METRICS))
    if "starts" in table:
        out["starts"] = integer(doc, "optimize.starts", table["starts"], 0)
    if "seed" in table:
        out["seed"] = integer(doc, "optimize.seed", table["seed"], 0)
    if "maxiter" in table:
        out["maxiter"] = integer(doc, "optimize.maxiter", table["maxiter"], 1)
    out["output"] = _output(doc, "optimize.output", table, "output")
