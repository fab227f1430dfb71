"""The command line reports every error in one line, never a traceback, unless asked
(``--debug`` or ``TILLVIB_DEBUG=1``); exit codes say which kind of error it was."""

from __future__ import annotations

import argparse

import pytest

import tillvib.cli.run
from tillvib import ParameterError
from tillvib.cli import DEBUG_ENV, main


def failing(exc: BaseException):
    def handler(args: argparse.Namespace) -> int:
        raise exc

    return handler


@pytest.mark.parametrize(
    ("exc", "code", "shown"),
    [
        (ParameterError("parameter `x` = 1 is invalid: give 2"), 1, "parameter `x`"),
        (FileNotFoundError(2, "No such file or directory", "a.toml"), 1, "'a.toml'"),
        (PermissionError(13, "Permission denied", "/out"), 1, "Permission denied"),
        (RecursionError("maximum recursion depth exceeded"), 3, "defect"),
        (ValueError("something unforeseen"), 3, "--debug"),
    ],
)
def test_one_line_and_an_exit_code(monkeypatch, capsys, exc, code, shown):
    monkeypatch.setattr(tillvib.cli.run, "handler", failing(exc))
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    assert main(["run"]) == code
    err = capsys.readouterr().err
    assert shown in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setattr(tillvib.cli.run, "handler", failing(ValueError("boom")))
    with pytest.raises(ValueError, match="boom"):
        main(["--debug", "run"])
    monkeypatch.setenv(DEBUG_ENV, "1")
    with pytest.raises(ValueError, match="boom"):
        main(["run"])


def test_ctrl_c_exits_130(monkeypatch, capsys):
    monkeypatch.setattr(tillvib.cli.run, "handler", failing(KeyboardInterrupt()))
    assert main(["run"]) == 130
    assert "interrupted" in capsys.readouterr().err
