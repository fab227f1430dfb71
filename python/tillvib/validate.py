"""Strict checks of the plain inputs every entry point takes — seeds, run indices and
selections, counts, thread numbers, flags, options — so that nothing is silently
coerced: a float is not an integer (``seed=1.7`` is refused, not truncated), a string is
not a run list, ``"no"`` is not ``False``. numpy integers and booleans are accepted as
what they are. Each rejection is a :class:`tillvib.ParameterError` naming the parameter,
the value and the range (docs/model.md §4.6 lists the ranges).
"""

from __future__ import annotations

import math
import numbers as _numbers
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib._core import STATISTICS, Implement, check_memory
from tillvib.errors import invalid

__all__ = [
    "MAX_INDEX",
    "MAX_SEED",
    "MAX_THREADS",
    "choice",
    "flag",
    "implement",
    "integer",
    "mapping",
    "names",
    "number",
    "numbers",
    "path",
    "run_selection",
    "seed",
    "tail_inputs",
    "tail_level_error",
    "tail_runs",
    "threads",
]

#: Largest seed: the engine's random streams are keyed by unsigned 64-bit integers.
MAX_SEED = 2**64 - 1
#: Largest run index: run selections travel as int64 arrays.
MAX_INDEX = 2**63 - 1
#: Most worker threads a call may ask for. More threads than cores only costs time.
MAX_THREADS = 1024


def _is_integer(value: Any) -> bool:
    return isinstance(value, _numbers.Integral) and not isinstance(value, (bool, np.bool_))


def integer(name: str, value: Any, minimum: int = 0, maximum: int = MAX_INDEX) -> int:
    """``value`` as an ``int`` if it is an integer (Python or numpy, not a bool or a
    float) in ``[minimum, maximum]``."""
    if not _is_integer(value):
        raise invalid(
            name,
            value,
            f"must be an integer from {minimum} to {maximum} (not {type(value).__name__})",
        )
    i = int(value)
    if not minimum <= i <= maximum:
        raise invalid(name, value, f"must be an integer from {minimum} to {maximum}")
    return i


def number(name: str, value: Any, *, positive: bool = False, minimum: float | None = None) -> float:
    """``value`` as a finite ``float`` (an int or float, Python or numpy; not a bool or
    a string), > 0 if ``positive``, ≥ ``minimum`` if given."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, _numbers.Real):
        raise invalid(name, value, f"must be a number (not {type(value).__name__})")
    x = float(value)
    if not math.isfinite(x):
        raise invalid(name, value, "must be a finite number")
    if positive and x <= 0.0:
        raise invalid(name, value, "must be greater than zero")
    if minimum is not None and x < minimum:
        raise invalid(name, value, f"must be at least {minimum}")
    return x


def numbers(
    name: str, value: Any, *, length: int | None = None, finite: bool = True
) -> npt.NDArray[np.float64]:
    """``value`` — a number, a sequence of numbers or a numeric array (not a bool, a
    string, bytes or a mapping) — as a float64 array of its shape; every entry finite
    if ``finite``, and ``length`` entries (1-D) if given."""
    shown = value if not isinstance(value, np.ndarray) else f"an array of {value.dtype}"
    if isinstance(value, (str, bytes, bool, np.bool_, Mapping)) or value is None:
        raise invalid(name, shown, f"must be numbers (not {type(value).__name__})")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as err:  # ragged nesting
        raise invalid(name, shown, "must be numbers (a number, a list or an array)") from err
    if arr.dtype.kind not in "iuf" and not (arr.size == 0 and arr.dtype.kind in "O"):
        raise invalid(name, shown, f"must be numbers (not {arr.dtype.name} values)")
    out = arr.astype(np.float64)
    if finite and not np.isfinite(out).all():
        raise invalid(name, shown, "must be finite numbers")
    if length is not None and out.shape != (length,):
        raise invalid(name, shown, f"must be {length} numbers")
    return out


def path(name: str, value: Any) -> str | os.PathLike[str]:
    """``value`` if it is a file path: a non-empty ``str`` or ``os.PathLike`` (not an
    integer, which ``open`` would take for a file descriptor, nor bytes)."""
    if isinstance(value, os.PathLike):
        fs = os.fspath(value)
        if isinstance(fs, str) and fs:
            return value
    elif isinstance(value, str) and value:
        return value
    raise invalid(
        name, value, f"must be a file path (a str or pathlib.Path, not {type(value).__name__})"
    )


def mapping(name: str, value: Any) -> Mapping[str, Any]:
    """``value`` if it is a mapping (a dict or a TOML table)."""
    if not isinstance(value, Mapping):
        raise invalid(name, value, f"must be a mapping (dict), not {type(value).__name__}")
    return value


def names(name: str, value: Any, *, allow_one: bool = False) -> list[str]:
    """``value`` as a list of names: a sequence (or set) of strings; one string on its
    own if ``allow_one``."""
    if isinstance(value, str) and allow_one:
        return [value]
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise invalid(name, value, "must be a list of names (strings)")
    out = list(value)
    for i, item in enumerate(out):
        if not isinstance(item, str):
            raise invalid(f"{name}[{i}]", item, "must be a name (a string)")
    return out


def implement(name: str, value: Any) -> Any:
    """``value`` if it is a :class:`tillvib.Implement`."""

    if not isinstance(value, Implement):
        raise invalid(
            name, value, "must be a tillvib.Implement (e.g. tillvib.Implement.preset('row-unit'))"
        )
    return value


def flag(name: str, value: Any) -> bool:
    """``value`` if it is a ``bool`` (or numpy bool): ``"no"`` or ``0`` are refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise invalid(name, value, "must be True or False")
    return bool(value)


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise invalid(name, value, "must be one of " + ", ".join(repr(c) for c in choices))
    return value


def seed(name: str, value: Any) -> int:
    """A campaign seed: an integer from 0 to :data:`MAX_SEED`."""
    return integer(name, value, 0, MAX_SEED)


def threads(name: str, value: Any) -> int | None:
    """``None`` (every core) or an integer from 1 to :data:`MAX_THREADS`."""
    return None if value is None else integer(name, value, 1, MAX_THREADS)


def run_selection(
    name: str, value: Any, *, maximum_runs: int | None = None
) -> npt.NDArray[np.int64]:
    """Run indices from a count ``n`` (runs 0 … n−1), a ``range`` with a positive step,
    or a sequence/1-D array of integers; ascending, distinct, from 0 to
    :data:`MAX_INDEX`. ``maximum_runs`` bounds how many (for memory budgets)."""
    if _is_integer(value):
        n = integer(name, value, 1, MAX_INDEX)
        if maximum_runs is not None and n > maximum_runs:
            raise invalid(name, value, f"is more than the {maximum_runs} runs this call can hold")
        _run_list_memory(name, value, n)
        return np.arange(n, dtype=np.int64)
    if isinstance(value, range):
        if value.step <= 0 or len(value) == 0 or value.start < 0 or value[-1] > MAX_INDEX:
            raise invalid(
                name, value, f"must be a non-empty ascending range of run indices 0 … {MAX_INDEX}"
            )
        if maximum_runs is not None and len(value) > maximum_runs:
            raise invalid(name, value, f"is more than the {maximum_runs} runs this call can hold")
        _run_list_memory(name, value, len(value))
        return np.arange(value.start, value.stop, value.step, dtype=np.int64)
    if isinstance(value, (str, bytes)) or not isinstance(value, (Iterable, np.ndarray)):
        raise invalid(name, value, "must be a count, a range or a sequence of integer run indices")
    items = np.asarray(value) if isinstance(value, np.ndarray) else list(value)
    if isinstance(items, np.ndarray):
        if items.ndim != 1 or not (np.issubdtype(items.dtype, np.integer)):
            raise invalid(
                name,
                f"an array of {items.dtype} with shape {items.shape}",
                "must be a 1-D array of integer run indices",
            )
        idx = items.astype(np.int64)
        if items.size and (
            np.issubdtype(items.dtype, np.unsignedinteger) and items.max() > MAX_INDEX
        ):
            raise invalid(name, int(items.max()), f"run indices go up to {MAX_INDEX}")
    else:
        if maximum_runs is not None and len(items) > maximum_runs:
            raise invalid(
                name, f"{len(items)} runs", f"is more than the {maximum_runs} this call can hold"
            )
        idx = np.asarray([integer(f"{name}[{i}]", v) for i, v in enumerate(items)], dtype=np.int64)
    if idx.size == 0:
        raise invalid(name, value, "must select at least one run")
    if (idx < 0).any() or (np.diff(idx) <= 0).any():
        raise invalid(
            name,
            value,
            "run indices must be non-negative, distinct and ascending (e.g. range(1000, 2000))",
        )
    if maximum_runs is not None and idx.size > maximum_runs:
        raise invalid(
            name, f"{idx.size} runs", f"is more than the {maximum_runs} this call can hold"
        )
    return idx


def _run_list_memory(name: str, value: Any, n: int) -> None:
    """Refuses a run count whose run list and per-run statistics (the engine's
    ``STATISTICS``, two columns each per roller) would not fit the memory budget,
    before anything is allocated."""

    per_run = 8.0 * (1 + sum(2 if s.per_roller else 1 for s in STATISTICS))
    check_memory(name, value, per_run * n, "the run list and its per-run statistics")


def probe_directory(directory: os.PathLike[str] | str) -> None:
    """Makes ``directory`` if it is missing and writes and removes a probe file in it,
    so that an unwritable output place is found before any computing; raises the
    ``OSError`` that says why it cannot be written."""
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    probe = folder / f".tillvib-write-test-{os.getpid()}"
    probe.write_bytes(b"")
    probe.unlink()


_implement = implement
_seed = seed

#: Smallest tail probability :func:`tillvib.tail_campaign` estimates: its threshold is
#: 8 σ of the linear model, where the importance weights still fit a double.
MIN_TAIL_PROBABILITY = 1e-15
#: Most importance-sampling runs one tail campaign takes.
MAX_TAIL_RUNS = 10**8


def tail_runs(name: str, runs: Any, count: int = 5) -> int:
    """A tail campaign's run count: 2 … :data:`MAX_TAIL_RUNS`, and its table of
    ``count`` thresholds within the memory budget (checked before any run)."""

    n = integer(name, runs, 2, MAX_TAIL_RUNS)
    # per run: a fraction per threshold, the maximum, the log weight and the level
    check_memory(name, n, 8.0 * n * (count + 3), "the tail runs' table")
    return n


def tail_inputs(
    implement: Any,
    speed: Any,
    duration: Any,
    runs: Any,
    seed: Any,
    thresholds: Any,
    probabilities: Any,
    levels: Any,
    defensive: Any,
    progress: Any,
) -> dict[str, Any]:
    """The plain inputs of :func:`tillvib.tail_campaign`, checked before any run: the
    implement, a speed and a duration in m/s and s, 2 … :data:`MAX_TAIL_RUNS` runs
    within the memory budget, a seed, positive thresholds (m) or probabilities in
    [:data:`MIN_TAIL_PROBABILITY`, 1), levels as numbers (their range is the core's), a
    defensive share in (0, 1), a progress flag. Returns them normalised."""
    out: dict[str, Any] = {
        "implement": _implement("implement", implement),
        "speed": number("speed", speed, positive=True),
        "duration": number("duration", duration, positive=True),
        "runs": integer("runs", runs, 2, MAX_TAIL_RUNS),  # the budget: below
        "seed": _seed("seed", seed),
        "progress": flag("progress", progress),
    }
    if thresholds is None:
        ps = numbers("probabilities", probabilities).ravel()
        if ps.size == 0:
            raise invalid("probabilities", probabilities, "give at least one probability")
        for p in ps:
            if not MIN_TAIL_PROBABILITY <= p < 1.0:
                raise invalid(
                    "probabilities",
                    float(p),
                    f"each must be a probability in [{MIN_TAIL_PROBABILITY:g}, 1) (smaller tails "
                    "lie beyond 8 σ, where the importance weights underflow)",
                )
        out["probabilities"] = [float(p) for p in ps]
        out["thresholds"] = None
    else:
        ts = numbers("thresholds", thresholds).ravel()
        if ts.size == 0:
            raise invalid("thresholds", thresholds, "give at least one threshold")
        for x in ts:
            if x <= 0.0:
                raise invalid(
                    "thresholds", float(x), "each threshold must be a positive depth deviation, m"
                )
        out["thresholds"] = [float(x) for x in ts]
        out["probabilities"] = probabilities
    if levels is not None:
        lv = numbers("levels", levels).ravel()
        if lv.size == 0:  # their range is the core's (tail_level_error)
            raise invalid("levels", levels, "give at least one level in standard deviations of Δh")
        out["levels"] = [float(x) for x in lv]
    else:
        out["levels"] = None
    d = number("defensive", defensive)
    if not 0.0 < d < 1.0:
        raise invalid("defensive", defensive, "the plain share must be in (0, 1), e.g. 0.1")
    out["defensive"] = d
    tail_runs("runs", out["runs"], len(out["thresholds"] or out["probabilities"]))
    return out


def tail_level_error(err: Any, given: bool, thresholds: Sequence[float], sigma: float) -> Any:
    """The core's refusal of the importance levels (``importance_levels``, a name the
    caller of :func:`tillvib.tail_campaign` never gave) as the error of what the levels
    came from: ``levels`` if given, else the ``thresholds`` (a threshold of metres over
    a σ of millimetres). Any other error is returned as it is."""
    if getattr(err, "parameter", None) != "importance_levels":
        return err
    if given:
        return invalid("levels", err.value, err.fix or str(err))
    worst = max(thresholds)
    return invalid(
        "thresholds",
        worst,
        f"is {worst / sigma:.3g} σ of the linear model's depth deviation (σ = {sigma:.3g} m), "
        f"beyond what importance sampling reaches ({err.fix}): give thresholds in m, a few σ",
    )
