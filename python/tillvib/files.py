"""Reading and writing the files users name, so that every failure names the file.

- :func:`read_regular` reads an input file (a measured survey, a TOML file, a
  checkpoint manifest) only if it is a regular file (or a link to one) of at most
  ``limit`` bytes: ``/dev/zero``, a named pipe, a directory or a socket is refused
  without reading (a pipe is opened non-blocking, so it never waits for a writer), and
  a file that never ends is never read whole.
- :func:`atomic_write` writes an output file through a temporary sibling renamed into
  place: a reader sees the old file or the whole new one, never a partial one, and any
  failure (a missing or read-only folder, a full disk, a directory in the way) is a
  :class:`tillvib.ParameterError` naming the target path, not the temporary.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tillvib.errors import ParameterError, invalid
from tillvib.validate import path as file_path

__all__ = ["MAX_TEXT_BYTES", "atomic_write", "read_regular", "save_figure", "write_error"]

#: Largest text input (a TOML file, a measured CSV, a manifest) :func:`read_regular`
#: reads, bytes (256 MiB): a survey of 10 million points is about 200 MB.
MAX_TEXT_BYTES = 256 * 2**20


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_regular(
    parameter: str, path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_BYTES
) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes; else a
    :class:`tillvib.ParameterError` naming ``parameter`` = the path, what it is and
    what to give instead (``what``, e.g. "a CSV file of x, z in m")."""
    shown = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        reason = "no such file" if err.errno == errno.ENOENT else err.strerror or type(err).__name__
        raise _located(invalid(parameter, shown, f"give {what} ({reason})"), shown) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _located(
                invalid(parameter, shown, f"is {_kind(info.st_mode)}, not a file; give {what}"),
                shown,
            )
        if info.st_size > limit:
            raise _located(
                invalid(
                    parameter,
                    shown,
                    f"is {info.st_size} bytes, over the {limit}-byte limit of {what}",
                ),
                shown,
            )
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > limit:  # it grows while we read
                raise _located(
                    invalid(parameter, shown, f"grows past the {limit}-byte limit of {what}"),
                    shown,
                )
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise _located(
            invalid(parameter, shown, f"cannot be read ({reason}); give {what}"), shown
        ) from None
    finally:
        os.close(fd)


def _located(err: ParameterError, path: str) -> ParameterError:
    err.path = path
    return err


def write_error(
    parameter: str, path: str | os.PathLike[str], err: OSError, what: str = "the file"
) -> ParameterError:
    """The :class:`tillvib.ParameterError` of a failed write of ``path``: why (no such
    folder, read-only, no space, a directory in the way) and what to do."""
    target = Path(path)
    folder = target.parent
    code = err.errno
    if code == errno.ENOENT and not folder.is_dir():
        fix = f"the folder {os.fspath(folder)!r} does not exist; create it or give another path"
    elif code in (errno.EACCES, errno.EPERM, errno.EROFS):
        fix = (
            f"the folder {os.fspath(folder)!r} cannot be written ({err.strerror}); "
            "give a writable path"
        )
    elif code in (errno.ENOSPC, errno.EDQUOT):
        fix = f"no space left to write {what} ({err.strerror}); free space or give another disk"
    elif code == errno.EISDIR or target.is_dir():
        fix = "is a directory; give a file path"
    elif code == errno.ENOTDIR:
        fix = "a part of the path is a file, not a folder; give another path"
    else:
        reason = err.strerror or str(err) or type(err).__name__
        fix = f"cannot write {what} ({reason}); give another path"
    out = invalid(parameter, os.fspath(path), fix)
    out.path = os.fspath(path)
    return out


def atomic_write(
    path: str | os.PathLike[str],
    write: Callable[[Any], object],
    *,
    parameter: str = "path",
    what: str = "the file",
) -> None:
    """Writes ``path`` through ``write(fh)`` (a binary file) into a temporary sibling,
    then renames it into place: a reader sees the old file or the whole new one, never
    a partial one; the old file is never damaged. A failure to write is a
    :class:`tillvib.ParameterError` naming ``parameter`` = ``path`` (:func:`write_error`)."""
    target = Path(path)
    if target.is_dir():
        raise write_error(
            parameter, target, IsADirectoryError(errno.EISDIR, "Is a directory"), what
        )
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as err:
        raise write_error(parameter, target, err, what) from None
    finally:
        try:
            if tmp.exists():
                tmp.unlink()
        except OSError:
            pass


def save_figure(figure: Any, path: str | os.PathLike[str], dpi: float) -> None:
    """Saves a matplotlib ``figure`` to ``path`` (the format from its suffix, PNG if it
    has none) through :func:`atomic_write`: a failure names ``path``."""

    target = Path(file_path("path", path))
    fmt = target.suffix.lstrip(".").lower() or "png"
    atomic_write(target, lambda fh: figure.savefig(fh, format=fmt, dpi=dpi), what="the figure")
