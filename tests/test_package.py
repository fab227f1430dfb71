"""The package as installed: exception hierarchy, command line (the version: test_release.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

import tillvib
from tillvib.cli import main


@pytest.mark.parametrize(
    "name", ["ParameterError", "UnstableError", "IntegrationError", "ConvergenceError"]
)
def test_exceptions_share_a_base(name):
    exc = getattr(tillvib, name)
    assert issubclass(exc, tillvib.TillvibError)
    assert issubclass(tillvib.TillvibError, Exception)


def test_cli_help_and_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert tillvib.__version__ in capsys.readouterr().out


def test_console_script_runs_as_module():
    done = subprocess.run(
        [sys.executable, "-m", "tillvib", "--help"], capture_output=True, text=True, check=True
    )
    assert "tillvib" in done.stdout
