"""Checkpoint directories of Monte-Carlo campaigns: a manifest and one file per shard.

A campaign is split into shards, ranges of run indices. With ``checkpoint=DIR`` each
finished shard is written to ``DIR/shard-<start>-<stop>.npz`` atomically (a temporary
file in the same directory, flushed, then ``os.replace``), so a file either holds a
whole shard or does not exist: an interruption at any moment (Ctrl-C, a killed process,
a lost worker) loses at most the shards still running. ``DIR/manifest.json`` holds every
parameter of the campaign and their hash; a directory made with other parameters is
refused, naming each parameter that differs.

A checkpoint cannot lie: each shard file also records its run range, its row count and
a SHA-256 of its contents, all verified when a campaign resumes; a shard that is empty,
truncated, damaged, of another campaign, or whose contents do not match its name is
moved aside (renamed ``*.npz.rejected``) with a warning and its runs are computed
again. The directory is probed for writability before the first run, and one process
at a time holds it: a second campaign on the same directory is refused while the first
runs (an advisory ``flock`` on ``DIR/.lock``, released when the campaign ends or its
process dies; on systems without ``fcntl`` no lock is taken).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import warnings
import weakref
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tillvib._core import ParameterError, __version__
from tillvib.errors import invalid
from tillvib.files import atomic_write, read_regular
from tillvib.npzfile import NpzError, content_hash, read_npz
from tillvib.paths import flatten
from tillvib.validate import probe_directory

MANIFEST = "manifest.json"
LOCK = ".lock"
#: Members every shard file carries besides the statistics (see :meth:`Checkpoint.write`).
SHARD_CHECKS = ("parameter_hash", "shard_range", "shard_rows", "content_hash")
_SHARD_RE = re.compile(r"^shard-(\d{12})-(\d{12})\.npz$")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a campaign's parameters")


def canonical(parameters: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters as they read back from JSON (tuples become lists, numpy scalars
    become Python numbers), so that stored and fresh parameters compare equal."""
    plain: dict[str, Any] = json.loads(json.dumps(parameters, default=_jsonable))
    return plain


def parameter_hash(parameters: Mapping[str, Any]) -> str:
    """SHA-256 of the canonical JSON of the parameters (keys sorted, floats exact)."""
    text = json.dumps(canonical(parameters), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def differences(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The parameters that differ, by their path (:func:`tillvib.paths.flatten`, the one
    spelling: ``implement.rollers.1.k``), each with both values."""
    a = flatten(canonical(old))
    b = flatten(canonical(new))
    lines = []
    for key in sorted(set(a) | set(b)):
        if a.get(key, "<absent>") != b.get(key, "<absent>"):
            lines.append(
                f"{key}: checkpoint has {a.get(key, '<absent>')!r}, "
                f"this call has {b.get(key, '<absent>')!r}"
            )
    return lines


class Checkpoint:
    """One campaign's checkpoint directory (created if missing)."""

    def __init__(self, directory: str | os.PathLike[str], parameters: Mapping[str, Any]):
        if not os.fspath(directory).strip():
            raise invalid(
                "checkpoint", os.fspath(directory), "give a directory path (created if missing)"
            )
        self.directory = Path(directory)
        self.parameters = canonical(parameters)
        self.hash = parameter_hash(self.parameters)
        if self.directory.exists() and not self.directory.is_dir():
            raise invalid(
                "checkpoint",
                str(self.directory),
                "is a file, not a directory: give a directory path (created if missing)",
            )
        try:
            probe_directory(self.directory)
        except OSError as err:
            raise invalid(
                "checkpoint",
                str(self.directory),
                f"is not a writable directory ({err.strerror or err}); give one you can write to",
            ) from None
        self._lock()
        try:
            manifest = self.directory / MANIFEST
            if manifest.exists():
                self._check_manifest(manifest)
            else:
                body = {
                    "tillvib_version": __version__,
                    "parameter_hash": self.hash,
                    "parameters": self.parameters,
                }
                text = json.dumps(body, indent=2, sort_keys=True).encode("utf-8")
                atomic_write(manifest, lambda fh: fh.write(text))
        except BaseException:
            self.close()  # a refused directory is not left locked
            raise

    def _check_manifest(self, manifest: Path) -> None:
        try:
            raw = read_regular("checkpoint", manifest, f"a {MANIFEST} of tillvib", 64 * 2**20)
            stored = json.loads(raw.decode("utf-8"))
            old_params = stored["parameters"]
            old_hash = stored["parameter_hash"]
        except ParameterError as err:
            raise invalid(
                "checkpoint",
                str(self.directory),
                f"its {MANIFEST} {err.fix}; use an empty directory",
            ) from None
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ParameterError(
                f"checkpoint={str(self.directory)!r}: its {MANIFEST} is unreadable ({err}); "
                "use an empty directory"
            ) from err
        old_version = stored.get("tillvib_version")
        if old_version != __version__:
            # shards of another engine version need not match this one's bit for bit
            raise ParameterError(
                f"checkpoint={str(self.directory)!r} was written by tillvib {old_version}, "
                f"this is tillvib {__version__}: finish it with that version or use a new "
                "directory"
            )
        if old_hash == self.hash and old_params == self.parameters:
            return
        diff = differences(old_params, self.parameters)
        detail = "; ".join(diff) if diff else "the parameter hash differs"
        raise ParameterError(
            f"checkpoint={str(self.directory)!r} was made by a campaign with other "
            f"parameters ({detail}); resume with the same parameters or use a new directory"
        )

    def _lock(self) -> None:
        """Holds ``DIR/.lock`` for this object's life: another process's campaign on the
        same directory is refused while this one runs."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return
        try:
            fd = os.open(self.directory / LOCK, os.O_RDWR | os.O_CREAT | os.O_NONBLOCK, 0o644)
        except OSError as err:
            raise invalid(
                "checkpoint",
                str(self.directory),
                f"its lock file {LOCK} cannot be opened ({err.strerror or err}: is it a "
                f"directory?); remove {os.fspath(self.directory / LOCK)!r} or give another "
                "directory",
            ) from None
        import stat

        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise invalid(
                "checkpoint",
                str(self.directory),
                f"its lock file {LOCK} is not a regular file; remove "
                f"{os.fspath(self.directory / LOCK)!r} or give another directory",
            )
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 64).decode("ascii", "replace").strip() or "another process"
            os.close(fd)
            raise invalid(
                "checkpoint",
                str(self.directory),
                f"is in use by a running campaign (process {holder}); wait for it to "
                "finish (its shards are then reused) or give another directory",
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode("ascii"))
        self._release = weakref.finalize(self, os.close, fd)

    def close(self) -> None:
        """Releases the directory's lock (also done when the object is collected)."""
        release = getattr(self, "_release", None)
        if release is not None:
            release()

    def shard_path(self, start: int, stop: int) -> Path:
        return self.directory / f"shard-{start:012d}-{stop:012d}.npz"

    def finished(self) -> list[tuple[int, int]]:
        """Run ranges [start, stop) of the shard files present, sorted by start."""
        ranges = []
        for entry in self.directory.iterdir():
            m = _SHARD_RE.match(entry.name)
            if m:
                ranges.append((int(m.group(1)), int(m.group(2))))
        return sorted(ranges)

    def write(self, start: int, stop: int, shard: Mapping[str, np.ndarray]) -> None:
        """Stores a finished shard with its run range, row count and content hash."""
        arrays = dict(shard)
        arrays["content_hash"] = np.array(content_hash(arrays))
        arrays["parameter_hash"] = np.array(self.hash)
        arrays["shard_range"] = np.array([start, stop], dtype=np.int64)
        arrays["shard_rows"] = np.array(stop - start, dtype=np.int64)

        def write(fh: Any) -> None:
            np.savez(fh, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as bool

        atomic_write(self.shard_path(start, stop), write)

    def load_finished(self, runs: int) -> list[tuple[int, int, dict[str, np.ndarray]]]:
        """The finished shards to reuse, in run order, without overlaps. A shard file
        that cannot be read (damaged outside tillvib: the writes are atomic) is skipped
        with a warning, and its runs are computed again."""
        readable = {}
        for start, stop in self.finished():
            try:
                readable[(start, stop)] = self.read(start, stop)
            except ParameterError as err:
                path = self.shard_path(start, stop)
                rejected = path.with_name(path.name + ".rejected")
                try:
                    os.replace(path, rejected)
                    where = f"moved to {rejected.name}"
                except OSError:
                    where = "left in place"
                warnings.warn(
                    f"{err}; its runs {start}..{stop - 1} are computed again ({where})",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return [(a, b, readable[(a, b)]) for a, b in select_cover(readable, runs)]

    def read(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """The shard [start, stop) as written, after verifying it: a
        :class:`tillvib.ParameterError` (``path`` set) says what is wrong otherwise."""
        path = self.shard_path(start, stop)
        arrays = read_npz(path, (*SHARD_CHECKS, "run"), "a checkpoint shard")

        def wrong(problem: str) -> NpzError:
            err = NpzError(f"{path}: {problem}")
            err.path = str(path)
            err.parameter = "checkpoint"
            return err

        checks = {name: arrays.pop(name) for name in SHARD_CHECKS}
        if str(checks["parameter_hash"]) != self.hash:
            raise wrong("belongs to another campaign (its parameter hash differs)")
        if checks["shard_range"].tolist() != [start, stop]:
            raise wrong(
                f"holds runs {checks['shard_range'].tolist()}, its name says [{start}, {stop})"
            )
        if int(checks["shard_rows"]) != stop - start:
            raise wrong(f"records {int(checks['shard_rows'])} rows for {stop - start} runs")
        if str(checks["content_hash"]) != content_hash(arrays):
            raise wrong("its contents do not match their recorded hash (changed or damaged)")
        if not np.array_equal(arrays["run"], np.arange(start, stop, dtype=np.int64)):
            raise wrong(f"its run column is not {start}..{stop - 1}")
        return arrays


def select_cover(done: Iterable[tuple[int, int]], runs: int) -> list[tuple[int, int]]:
    """Non-overlapping finished shards to use, in run order.

    Shards only overlap if two calls with different shard sizes shared the directory at
    once; a run's results do not depend on its shard, so either copy is right and the
    first in run order is kept: no run is counted twice.
    """
    cover = []
    cursor = 0
    for start, stop in sorted(done):
        if start >= cursor and stop <= runs and stop > start:
            cover.append((start, stop))
            cursor = stop
    return cover


def missing_ranges(
    runs: int, cover: Iterable[tuple[int, int]], shard_size: int
) -> list[tuple[int, int]]:
    """The run ranges not in ``cover``, cut into shards of at most ``shard_size`` runs.

    ``cover`` (from :func:`select_cover`) may come from an earlier call with another
    shard size, so the gaps between its shards are cut afresh.
    """
    gaps = []
    cursor = 0
    for start, stop in sorted(cover):
        if start > cursor:
            gaps.append((cursor, start))
        cursor = max(cursor, stop)
    if cursor < runs:
        gaps.append((cursor, runs))
    return [
        (a, min(a + shard_size, stop))
        for start, stop in gaps
        for a in range(start, stop, shard_size)
    ]
