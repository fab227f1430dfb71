"""Implement parameters named by their docs/model.md §2.6 path.

A path is a parameter name from :meth:`tillvib.Implement.to_dict`, with dots into the
nested entries: ``"l_ab"``, ``"rollers.0.k"`` (front roller's contact stiffness),
``"rollers.1.x"``, ``"e.0"`` (the x offset of the centre of mass E from B; ``e`` and
``w`` are (x, z) pairs). Every design tool (sweep, optimisation, sensitivity,
identification) changes an implement through these functions, so a misspelt path fails
the same way everywhere: :class:`tillvib.ParameterError` whose ``parameter`` is the
path and whose ``fix`` says what is valid there.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator, Mapping
from typing import Any, TypeVar

from tillvib import _core
from tillvib._core import Implement, ParameterError
from tillvib.errors import _facts, invalid

ImplementT = TypeVar("ImplementT", bound=Implement)

__all__ = [
    "canonical_path",
    "flatten",
    "get_param",
    "indexed_path",
    "numeric_paths",
    "parameter_unit",
    "parse",
    "set_params",
    "with_params",
]


def parse(path: str) -> list[str]:
    """The parts of a parameter path, either spelling: ``"rollers.1.k"`` and
    ``"rollers[1].k"`` both give ``["rollers", "1", "k"]`` (a bracketed number is an
    index, ``[1]`` read as ``.1``; any other bracket is part of a name)."""
    out = ""
    i = 0
    while i < len(path):
        close = path.find("]", i + 1) if path[i] == "[" else -1
        if close > i + 1 and path[i + 1 : close].isdecimal():
            out += "." + path[i + 1 : close]
            i = close + 1
        else:
            out += path[i]
            i += 1
    return out.split(".")


def canonical_path(path: str) -> str:
    """A path in the canonical (dotted) spelling: ``"rollers[1].k"`` → ``"rollers.1.k"``."""
    return ".".join(parse(path))


def indexed_path(path: str) -> str:
    """A path in the indexed spelling of TOML array tables and the core's messages:
    ``"rollers.1.k"`` → ``"rollers[1].k"``."""
    out = ""
    for part in parse(path):
        out += f"[{part}]" if part.isdigit() and out else (f".{part}" if out else part)
    return out


def flatten(value: Any, prefix: str = "", lists: bool = True) -> dict[str, Any]:
    """Every leaf of nested mappings (and lists, unless ``lists`` is False: a list is
    then a leaf) by its canonical path (``{"rollers": [{"k": 1}]}`` →
    ``{"rollers.0.k": 1}``), in order."""
    out: dict[str, Any] = {}

    def walk(node: Any, here: str) -> None:
        if isinstance(node, Mapping):
            for k, v in node.items():
                walk(v, f"{here}.{k}" if here else str(k))
        elif lists and isinstance(node, (list, tuple)):
            for i, v in enumerate(node):
                walk(v, f"{here}.{i}" if here else str(i))
        else:
            out[here] = node

    walk(value, prefix)
    return out


def _bad_path(path: Any, fix: str) -> ParameterError:
    err = ParameterError(f"parameter path {path!r} is invalid: {fix}")
    return _facts(err, parameter=str(path), value=repr(path), fix=fix)


def _walk(params: Any, path: str) -> tuple[Any, str | int]:
    """The container holding the leaf named by ``path``, and the leaf's key in it."""
    if not isinstance(path, str) or not path:
        raise _bad_path(path, "give a name such as 'l_ab'")
    parts = parse(path)
    node = params
    for depth, part in enumerate(parts):
        here = ".".join(parts[: depth + 1])
        if isinstance(node, Mapping):
            if part not in node:
                raise _bad_path(
                    path,
                    f"no parameter {here!r}; valid names here: {', '.join(sorted(map(str, node)))}",
                )
            key: str | int = part
        elif isinstance(node, list):
            try:
                key = int(part)
            except ValueError:
                key = -1
            if not 0 <= key < len(node):
                raise _bad_path(path, f"{here!r} needs an index 0..{len(node) - 1}")
        else:
            raise _bad_path(path, f"{'.'.join(parts[:depth])!r} is a number and has no entries")
        if depth == len(parts) - 1:
            leaf = node[key]
            if isinstance(leaf, (Mapping, list)):
                raise _bad_path(path, f"it names a group, not a number; e.g. {path}.0")
            return node, key
        node = node[key]
    raise AssertionError("unreachable")  # pragma: no cover


def get_param(implement: Implement | Mapping[str, Any], path: str) -> Any:
    """The value of one parameter of an implement (or of its ``to_dict()``)."""
    params = implement.to_dict() if isinstance(implement, Implement) else implement
    node, key = _walk(params, path)
    return node[key]


def set_params(params: dict[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of the parameter dict with each path set to its value."""
    out = copy.deepcopy(params)
    for path, value in values.items():
        node, key = _walk(out, path)
        if path == "hitch":
            node[key] = value
            continue
        if isinstance(value, (bool, str)):
            raise invalid(path, value, "must be a number")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise invalid(path, value, "must be a number") from None
        node[key] = number
    return out


def with_params(implement: ImplementT, values: Mapping[str, Any]) -> ImplementT:
    """A new implement with the given paths changed; validated by the implement itself
    (:class:`tillvib.ParameterError` for an invalid value)."""
    if not values:
        return implement
    return type(implement).from_dict(set_params(implement.to_dict(), values))


def numeric_paths(implement: Implement) -> list[str]:
    """Every numeric parameter's path, in ``to_dict()`` order (``hitch`` excluded)."""

    def leaves(node: Any, prefix: str) -> Iterator[str]:
        if isinstance(node, Mapping):
            for k, v in node.items():
                yield from leaves(v, f"{prefix}{k}.")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from leaves(v, f"{prefix}{i}.")
        elif isinstance(node, (int, float)) and not isinstance(node, bool):
            if math.isfinite(float(node)):
                yield prefix[:-1]

    return list(leaves(implement.to_dict(), ""))


def parameter_unit(path: str) -> str:
    """The SI unit of the parameter at ``path`` (``"l_ab"`` → ``"m"``, ``"rollers.0.k"``
    → ``"N/m^p"``, ``"e.1"`` → ``"m"``), from the core's tables
    (``_core.IMPLEMENT_PARAMETER_UNITS``, ``_core.ROLLER_PARAMETER_UNITS``); ``""`` for a
    path that names no number with a unit."""
    parts = str(path).split(".")
    if parts[0] == "soil_force":
        return str(_core.SOIL_FORCE_PARAMETER_UNITS.get(parts[1], "")) if len(parts) == 2 else ""
    if parts[0] == "rollers":
        return str(_core.ROLLER_PARAMETER_UNITS.get(parts[2], "")) if len(parts) == 3 else ""
    if parts[0] == "carrier":  # docs/model.md §2.11
        return str(_core.CARRIER_PARAMETER_UNITS.get(parts[1], "")) if len(parts) == 2 else ""
    if len(parts) > 2 or (len(parts) == 2 and parts[0] not in ("e", "w")):
        return ""
    return str(_core.IMPLEMENT_PARAMETER_UNITS.get(parts[0], ""))
