"""The command line's output paths, checked *before* a long computation so that a bad
path never costs the user a finished campaign."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tillvib._core import ParameterError
from tillvib.errors import invalid
from tillvib.validate import probe_directory

__all__ = ["campaign_outputs", "output_dir", "output_file"]


def output_dir(path: Path) -> Path:
    """Creates ``--out`` and checks that it is writable *before* a long computation,
    so that a bad path never costs the user a finished campaign."""

    try:
        probe_directory(path)
    except OSError as err:
        exc = ParameterError(
            f"--out {str(path)!r} is not a writable directory ({err.strerror or err}); "
            "give a directory you can write to"
        )
        exc.parameter, exc.value, exc.fix = "--out", str(path), "give a directory you can write to"
        raise exc from err
    return path


def output_file(path: Path | str, option: str) -> Path:
    """Checks *before* a long computation that the output file ``path`` (given as
    ``option``, e.g. ``--output``) can be written: it is not a directory, and its
    directory exists (or can be made) and is writable. Nothing is left behind."""

    path = Path(path)
    if path.is_dir():
        raise invalid(option, str(path), "is a directory: give a file name")
    parent = path.parent
    try:
        probe_directory(parent)
    except OSError as err:
        raise invalid(
            option,
            str(path),
            f"its directory {str(parent)!r} is not writable ({err.strerror or err}); "
            "give a path you can write to",
        ) from err
    if path.exists() and not os.access(path, os.W_OK):
        raise invalid(option, str(path), "the file exists and is not writable")
    return path


def campaign_outputs(p: argparse.ArgumentParser) -> None:
    """The options of a command that runs a campaign and writes its report: ``--out``
    (default ``tillvib-out``) and ``--no-progress``."""
    p.add_argument(
        "--out",
        type=Path,
        default=Path("tillvib-out"),
        help="output directory (default: tillvib-out)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
