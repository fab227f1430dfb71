"""The ``tillvib`` command line. Each subcommand lives in its own module here and
registers itself through ``register(subparsers)``."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from tillvib._core import TillvibError, __version__
from tillvib.cli import (
    compare,
    modes,
    montecarlo,
    optimize,
    paper,
    profile,
    replay,
    run,
    sweep,
)
from tillvib.cli.outputs import output_dir, output_file

__all__ = ["DEBUG_ENV", "build_parser", "main", "output_dir", "output_file"]

#: Environment variable that makes the command line show tracebacks, like ``--debug``.
DEBUG_ENV = "TILLVIB_DEBUG"

# Subcommand modules, in the order ``tillvib --help`` lists them.
# modes also registers frf
_COMMANDS = (run, montecarlo, compare, replay, sweep, optimize, paper, modes, profile)


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error in one line like every other error (exit code 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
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
    for command in _COMMANDS:
        command.register(sub)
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
