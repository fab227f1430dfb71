"""The ``tillvib`` command line. Each subcommand lives in its own module here and
registers itself through ``register(subparsers)``."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from tillvib._core import ParameterError, TillvibError, __version__
from tillvib.errors import invalid
from tillvib.validate import probe_directory

#: Environment variable that makes the command line show tracebacks, like ``--debug``.
DEBUG_ENV = "TILLVIB_DEBUG"

# Subcommand modules, in the order ``tillvib --help`` lists them.
# modes also registers frf
_COMMANDS: tuple[str, ...] = (
    "run",
    "montecarlo",
    "compare",
    "replay",
    "sweep",
    "optimize",
    "paper",
    "modes",
    "profile",
)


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


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error in one line like every other error (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    import importlib

    parser = _Parser(
        prog="tillvib",
        description="Vertical oscillations and depth deviation of towed tillage and seeding "
        "implements on two support rollers.",
    )
    parser.add_argument("--version", action="version", version=f"tillvib {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help=f"show the Python traceback of an error (or set {DEBUG_ENV}=1)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMANDS:
        importlib.import_module(f"tillvib.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code.

    Every error prints one line and exits non-zero: 1 for a :class:`tillvib.TillvibError`
    (the input named) or an operating-system error (a file not found, not readable,
    a disk full), 3 for anything else (a defect: please report it), 130 for Ctrl-C.
    ``--debug`` or ``TILLVIB_DEBUG=1`` shows the traceback instead."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    debug = bool(args.debug) or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"tillvib {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        if debug:
            raise
        print(f"tillvib {args.command}: error: {_explain(err)}", file=sys.stderr)
        return 1 if isinstance(err, (TillvibError, OSError)) else 3


def _explain(err: BaseException) -> str:
    """One line saying what went wrong, without a traceback."""
    if isinstance(err, TillvibError):
        return str(err)
    if isinstance(err, OSError):
        where = f" {err.filename!r}" if err.filename else ""
        return f"{err.strerror or err}{where}"
    return (
        f"{type(err).__name__}: {err} — this is a defect in tillvib; run again with "
        f"--debug (or {DEBUG_ENV}=1) for the traceback and report it"
    )


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
