"""Reading tillvib's NPZ files (saved campaign results, checkpoint shards) so that a
damaged or foreign file is explained, not met with a zip or pickle traceback.

:func:`read_npz` checks, before any array is inflated, that the file exists, is a zip
archive, holds the members asked for, that each member is a plain ``.npy`` array (no
Python objects: nothing is ever unpickled) and that the arrays' declared sizes add up
to no more than :data:`MAX_NPZ_BYTES`; only then does it read them. Every failure is a
:class:`NpzError` (a :class:`tillvib.ParameterError`) whose ``path`` attribute names the
file and whose message says what is wrong with it.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
import zlib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib._core import memory_budget
from tillvib.errors import ParameterError
from tillvib.validate import path as file_path

__all__ = [
    "BOMB_BYTES",
    "BOMB_RATIO",
    "MAX_NPZ_BYTES",
    "NpzError",
    "check_metadata",
    "content_hash",
    "read_npz",
    "refuse",
]

#: Largest total of declared array sizes :func:`read_npz` inflates, bytes (8 GiB): a
#: million-run campaign table is about 100 MB, so anything near this is not one of
#: tillvib's files.
MAX_NPZ_BYTES = 8 * 2**30


#: A member that inflates to more than :data:`BOMB_BYTES` at more than
#: :data:`BOMB_RATIO` times its stored size is refused unread: tillvib's float tables
#: compress by a few times at most, so only a zip bomb (or another program's file)
#: does that.
BOMB_BYTES = 64 * 2**20
BOMB_RATIO = 100


class NpzError(ParameterError):
    """A tillvib NPZ file that cannot be used; ``path`` names it."""


def refuse(path: str | os.PathLike[str], problem: str) -> NpzError:
    """The error of a file that is not what it should be: names the file."""
    err = NpzError(f"{path}: {problem}")
    err.path = os.fspath(path)
    err.parameter = "path"
    err.fix = problem
    return err


def read_npz(
    path: str | os.PathLike[str],
    required: Iterable[str],
    what: str,
    limit: int = MAX_NPZ_BYTES,
) -> dict[str, npt.NDArray[np.generic]]:
    """Every array of the NPZ file ``path``, after checking it is ``what`` (for the
    messages, e.g. "a saved MonteCarloResult") with the ``required`` members."""

    p = Path(file_path("path", path))
    if not p.exists():
        raise refuse(p, f"no such file (expected {what})")
    if not p.is_file():
        raise refuse(p, f"not a file (expected {what})")
    if p.stat().st_size == 0:
        raise refuse(p, f"the file is empty (expected {what})")
    if not zipfile.is_zipfile(p):
        raise refuse(p, f"not a zip/NPZ archive, so not {what} (truncated or another file?)")
    try:
        with zipfile.ZipFile(p) as archive:
            members = {info.filename.removesuffix(".npy"): info for info in archive.infolist()}
            missing = [name for name in required if name not in members]
            if missing:
                raise refuse(p, f"not {what}: it lacks {', '.join(sorted(missing))}")
            total = 0
            for name, info in members.items():
                with archive.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    header = (
                        np.lib.format.read_array_header_1_0
                        if version == (1, 0)
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = header(fh, max_header_size=10_000)
                if dtype.hasobject:
                    raise refuse(
                        p, f"member {name!r} holds Python objects; tillvib never reads those"
                    )
                nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
                if nbytes > info.file_size:
                    raise refuse(
                        p, f"member {name!r} is truncated ({info.file_size} of {nbytes} bytes)"
                    )
                if nbytes > BOMB_BYTES and nbytes > BOMB_RATIO * max(info.compress_size, 1):
                    raise refuse(
                        p,
                        f"member {name!r} would inflate {info.compress_size} stored bytes to "
                        f"{nbytes} (over {BOMB_RATIO}:1): a zip bomb or not one of tillvib's "
                        "files; it is not read",
                    )
                total += nbytes

            limit = min(limit, memory_budget())
            if total > limit:
                raise refuse(
                    p, f"its arrays would take {total} bytes, over the {limit}-byte budget"
                )
        with np.load(p, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except NpzError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError, zlib.error) as err:
        raise refuse(p, f"damaged ({type(err).__name__}: {err}); not readable as {what}") from None


def check_metadata(
    path: str | os.PathLike[str],
    meta: Mapping[str, Any],
    table: Mapping[str, npt.NDArray[np.generic]],
    models: Iterable[str],
) -> None:
    """Refuses a saved campaign's metadata and table that cannot be one of tillvib's: a
    non-numeric ``dt``, ``warmup``, ``wall_time``, speed or count, a model not among
    ``models``, a column that is not numbers."""
    p = Path(path)
    numeric = {
        "dt": meta.get("dt"),
        "warmup": meta.get("warmup"),
        "wall_time": meta.get("wall_time"),
        "samples_per_run": meta.get("samples_per_run"),
        "computed_runs": meta.get("computed_runs"),
    }
    campaign = meta.get("parameters", {}).get("campaign", {})
    if not isinstance(campaign, Mapping):
        raise refuse(p, "its metadata's campaign parameters are not a table")
    numeric["parameters.campaign.speed"] = campaign.get("speed")
    for key, value in numeric.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise refuse(p, f"its metadata's {key} is {value!r}, not a number: damaged or foreign")
    model = campaign.get("model", "nonlinear")
    known = tuple(models)
    if model not in known:
        raise refuse(p, f"its metadata's model is {model!r}, not one of {', '.join(known)}")
    for key, column in table.items():
        if column.dtype.kind not in "biuf":
            raise refuse(
                p,
                f"its column {key!r} holds {column.dtype} values, not numbers: damaged or foreign",
            )


def content_hash(arrays: Mapping[str, npt.NDArray[np.generic]]) -> str:
    """SHA-256 of the arrays' names, dtypes, shapes and bytes, in name order: equal for
    equal contents, whatever the file's compression or member order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()
