"""The exceptions of tillvib, and how Python code raises them with their facts.

Every :class:`tillvib.TillvibError` carries what went wrong as attributes, so that no
caller parses a message: ``parameter`` (the input's name as the user spells it, e.g.
``"rollers[0].k"`` or ``"field.band"``), ``value`` (the offending value as shown),
``fix`` (what to give instead), and ``path`` and ``line`` for configuration files.
An :class:`tillvib.IntegrationError` adds ``run``, ``time`` and ``safe_dt``. Whatever
does not apply is ``None``. The Rust core sets the same attributes on the exceptions
it raises (``crates/tillvib-py/src/errors.rs``); the messages have one form on both
sides: ``parameter `name` = value is invalid: fix``.
"""

from __future__ import annotations

import os
from typing import Any, TypeVar

from tillvib._core import (
    ConvergenceError,
    IntegrationError,
    ParameterError,
    TillvibError,
    UnstableError,
)

__all__ = [
    "ConvergenceError",
    "EstimatorWarning",
    "IntegrationError",
    "ModelWarning",
    "ParameterError",
    "TillvibError",
    "UnstableError",
    "invalid",
    "located",
    "missing",
    "unknown",
]

E = TypeVar("E", bound=TillvibError)


class ModelWarning(UserWarning):
    """The model is used near the edge of what it describes: a roller lifted at the
    static equilibrium (it carries no load and the linear model ignores it). Results are
    computed; the warning says what to look at. Filter it like any warning
    (``warnings.simplefilter("error", tillvib.ModelWarning)`` makes it an error)."""


class EstimatorWarning(UserWarning):
    """An estimator does worse than the plain one it is meant to improve on: importance
    sampling whose variance at some threshold is not below plain Monte-Carlo's from the
    same number of runs (``TailPoint.efficiency`` ≤ 1, docs/model.md §4.10). The
    estimate stays unbiased and its interval honest; the warning says that plain runs
    would have done as well. Filter it like any warning."""


def warn_equilibrium(warnings_list: Any, stacklevel: int = 3) -> None:
    """Issues a :class:`ModelWarning` for each of an equilibrium's warnings."""
    import warnings

    for message in warnings_list:
        warnings.warn(str(message), ModelWarning, stacklevel=stacklevel)


def invalid(
    parameter: str,
    value: Any,
    fix: str,
    *,
    path: str | os.PathLike[str] | None = None,
    line: int | None = None,
) -> ParameterError:
    """A :class:`ParameterError` for ``parameter`` = ``value``, saying how to ``fix`` it."""
    shown = repr(value) if not isinstance(value, (int, float)) or isinstance(value, bool) else value
    err = ParameterError(f"parameter `{parameter}` = {shown} is invalid: {fix}")
    return _facts(err, parameter=parameter, value=str(shown), fix=fix, path=path, line=line)


def unknown(
    parameter: str,
    known: Any,
    *,
    path: str | os.PathLike[str] | None = None,
    line: int | None = None,
) -> ParameterError:
    """A :class:`ParameterError` for a name tillvib does not know, listing the known ones."""
    names = ", ".join(str(k) for k in known)
    fix = f"known parameters: {names}"
    err = ParameterError(f"unknown parameter `{parameter}`; {fix}")
    return _facts(err, parameter=parameter, fix=fix, path=path, line=line)


def missing(
    parameter: str,
    hint: str,
    *,
    path: str | os.PathLike[str] | None = None,
    line: int | None = None,
) -> ParameterError:
    """A :class:`ParameterError` for a required input that was not given."""
    err = ParameterError(f"parameter `{parameter}` is required: {hint}")
    return _facts(err, parameter=parameter, fix=hint, path=path, line=line)


def located(err: E, path: str | os.PathLike[str], line: int | None, *, key: str | None = None) -> E:
    """``err`` with the configuration file ``path`` and ``line`` (and the full ``key``)
    attached, and the location put in front of its message."""
    where = f"{os.fspath(path)}" + (f", line {line}" if line is not None else "")
    if key is not None and getattr(err, "parameter", None) not in (None, key):
        where += f", key {key}"
    located_err = type(err)(f"{where}: {err}")
    for name in ("parameter", "value", "fix", "run", "time", "safe_dt"):
        if getattr(err, name, None) is not None:
            setattr(located_err, name, getattr(err, name))
    if key is not None:
        located_err.parameter = key
    located_err.path = os.fspath(path)
    located_err.line = line
    return located_err


def _facts(err: E, **facts: Any) -> E:
    for name, value in facts.items():
        if value is not None:
            setattr(err, name, os.fspath(value) if name == "path" else value)
    return err
