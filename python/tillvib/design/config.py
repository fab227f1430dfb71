"""Design-study files for ``tillvib sweep`` and ``tillvib optimize``: one TOML with the
implement, the field and a ``[sweep]`` or ``[optimize]`` table.

```toml
[implement]              # a preset and/or MODEL.md §2.6 parameters by path
preset = "row-unit"
l_ab = 0.5
"rollers.0.k" = 70000.0
[field]                  # ISO 8608 class, or gd0 (m^3) with w and band (cycles/m)
class = "C"
[sweep]
speed = 2.0              # m/s (or speed_kmh)
metric = ["rms_depth_deviation", "exceedance_probability"]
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

An unknown key or a value of the wrong kind is a :class:`tillvib.ParameterError` naming
the key and the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as the tomli package
    import tomli as tomllib  # type: ignore[no-redef]

from tillvib._core import ParameterError
from tillvib.design.paths import with_params
from tillvib.field import as_field
from tillvib.implement import Implement

__all__ = ["load_study"]

_MONTECARLO_KEYS = {"runs", "duration", "seed", "model", "dt", "shard_size"}
_SWEEP_KEYS = {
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
}
_OPTIMIZE_KEYS = {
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
}


def _unknown(where: str, table: Mapping[str, Any], allowed: set[str], source: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ParameterError(
            f"{source}: unknown key(s) {', '.join(f'{where}.{k}' for k in extra)}; allowed in "
            f"[{where}]: {', '.join(sorted(allowed))}"
        )


def _implement(table: Mapping[str, Any], source: str) -> Implement:
    spec = dict(table)
    preset = spec.pop("preset", None)
    if preset is None:
        if not spec:
            raise ParameterError(f"{source}: [implement] needs `preset` or the parameters")
        try:
            return Implement.from_dict(spec)
        except ParameterError as err:
            raise ParameterError(f"{source}: [implement]: {err}") from None
    try:
        base = Implement.preset(str(preset))
        return with_params(base, spec)
    except ParameterError as err:
        raise ParameterError(f"{source}: [implement]: {err}") from None


def _speed(table: Mapping[str, Any], where: str, source: str) -> float:
    if "speed" in table and "speed_kmh" in table:
        raise ParameterError(f"{source}: give [{where}] speed or speed_kmh, not both")
    if "speed_kmh" in table:
        value, name = table["speed_kmh"], "speed_kmh"
    else:
        value, name = table.get("speed"), "speed"
    try:
        v = float(value) / (3.6 if name == "speed_kmh" else 1.0)
    except (TypeError, ValueError):
        raise ParameterError(f"{source}: [{where}] {name} = {value!r}: need a number") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{source}: [{where}] {name} = {value!r}: must be > 0")
    return v


def _values(path: str, spec: Any, source: str) -> list[float]:
    if isinstance(spec, Mapping):
        _unknown(f"sweep.params.{path}", spec, {"start", "stop", "num"}, source)
        try:
            return np.linspace(float(spec["start"]), float(spec["stop"]), int(spec["num"])).tolist()
        except (KeyError, TypeError, ValueError):
            raise ParameterError(
                f"{source}: [sweep.params] {path} = {spec!r}: give a list of values or "
                "{ start = ..., stop = ..., num = ... }"
            ) from None
    if isinstance(spec, list):
        return spec
    raise ParameterError(f"{source}: [sweep.params] {path} = {spec!r}: give a list of values")


def load_study(path: str | Path, kind: str) -> dict[str, Any]:
    """Reads a design-study file; ``kind`` is ``"sweep"`` or ``"optimize"``. Returns the
    keyword arguments of :func:`tillvib.sweep` / :func:`tillvib.optimize` plus the output
    paths (``csv``, ``plot``, ``output``), resolved relative to the file."""
    path = Path(path)
    source = str(path)
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ParameterError(f"{source}: no such file") from None
    except tomllib.TOMLDecodeError as err:
        raise ParameterError(f"{source}: not valid TOML: {err}") from None
    extra = sorted(set(data) - {"implement", "field", kind})
    if extra:
        raise ParameterError(
            f"{source}: unknown table(s) {', '.join(f'[{k}]' for k in extra)}; a {kind} file "
            f"has [implement], [field] and [{kind}]"
        )
    for name in ("implement", "field", kind):
        if not isinstance(data.get(name), Mapping):
            raise ParameterError(f"{source}: missing table [{name}]")
    field = dict(data["field"])
    if "band" in field:
        field["band"] = tuple(field["band"])
    try:
        field = as_field(field, base_dir=path.parent)
    except ParameterError as err:
        raise ParameterError(f"{source}: [field]: {err}") from None
    out: dict[str, Any] = {"implement": _implement(data["implement"], source), "field": field}
    table = data[kind]
    base = path.parent
    if kind == "sweep":
        _unknown("sweep", table, _SWEEP_KEYS, source)
        params = table.get("params")
        if not isinstance(params, Mapping) or not params:
            raise ParameterError(f"{source}: [sweep.params] is missing: give path = [values]")
        out["params"] = {p: _values(p, v, source) for p, v in params.items()}
        out["speed"] = _speed(table, "sweep", source)
        for key in ("metric", "method", "tolerance", "workers", *sorted(_MONTECARLO_KEYS)):
            if key in table:
                out[key] = table[key]
        out["csv"] = base / table["csv"] if "csv" in table else None
        out["plot"] = base / table["plot"] if "plot" in table else None
    elif kind == "optimize":
        _unknown("optimize", table, _OPTIMIZE_KEYS, source)
        bounds = table.get("bounds")
        if not isinstance(bounds, Mapping) or not bounds:
            raise ParameterError(f"{source}: [optimize.bounds] is missing: give path = [lo, hi]")
        out["bounds"] = {p: tuple(v) if isinstance(v, list) else v for p, v in bounds.items()}
        constraints = dict(table.get("constraints", {}))
        if "frequency_outside" in constraints:
            constraints["frequency_outside"] = tuple(constraints["frequency_outside"])
        out["constraints"] = constraints
        out["speed"] = _speed(table, "optimize", source)
        for key in ("objective", "tolerance", "starts", "seed", "maxiter"):
            if key in table:
                out[key] = table[key]
        out["output"] = base / table["output"] if "output" in table else None
    else:  # pragma: no cover - the CLI passes one of the two
        raise ParameterError(f"unknown study kind {kind!r}")
    return out
