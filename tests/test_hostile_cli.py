"""Hostile arguments and files for every ``tillvib`` subcommand (issue 13), run as a user
runs them, in a subprocess: missing, binary, empty and deeply nested files, a directory
where a file is expected, bad numbers, unwritable output paths, an unreachable Dask
scheduler. Each must end with a non-zero exit code and one line on stderr naming the
input — never a traceback — and an output path that cannot be written is refused
*before* any computation (the campaigns here would take minutes if they started)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: A directory nobody can create files in, not even root.
UNWRITABLE = "/proc/tillvib-no-such-dir"

IMPLEMENT = '[implement]\npreset = "row-unit"\n'
FIELD = '[field]\nclass = "C"\n'
# long enough that a run which started computing could not finish within the timeout
LONG_CAMPAIGN = IMPLEMENT + FIELD + "[campaign]\nspeed = 3.0\nduration = 60.0\nruns = 100000\n"
SWEEP = IMPLEMENT + FIELD + "[sweep]\nspeed = 2.0\n[sweep.params]\nl_ab = [0.4, 0.5]\n"
OPTIMIZE = (
    IMPLEMENT
    + FIELD
    + "[optimize]\nspeed = 2.0\nstarts = 0\n[optimize.bounds]\nl_ab = [0.3, 0.6]\n"
)
IMPLEMENT_FILE = 'preset = "row-unit"\n'

TIMEOUT_S = 60


def tillvib(*args: str, cwd: Path, timeout: float = TIMEOUT_S) -> tuple[int, str, str, float]:
    env = {k: v for k, v in os.environ.items() if k != "TILLVIB_DEBUG"}
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "tillvib", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    return proc.returncode, proc.stdout, proc.stderr, time.monotonic() - start


def assert_one_line(rc: int, out: str, err: str, *shown: str) -> None:
    assert rc != 0, f"exit code 0:\n{out}\n{err}"
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"stderr is not one line:\n{err}"
    for s in shown:
        assert s in lines[0], f"{s!r} not in {lines[0]!r}"
    assert "defect" not in lines[0], lines[0]


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    """Hostile input files by name (and valid ones, for the output-path cases)."""
    f = {
        "missing": tmp_path / "missing.toml",
        "directory": tmp_path / "adir",
        "empty": tmp_path / "empty.toml",
        "binary": tmp_path / "binary.toml",
        "nested": tmp_path / "nested.toml",
        "not-toml": tmp_path / "broken.toml",
        "campaign": tmp_path / "campaign.toml",
        "sweep": tmp_path / "sweep.toml",
        "optimize": tmp_path / "optimize.toml",
        "implement": tmp_path / "implement.toml",
        "plain-file": tmp_path / "plain.txt",
    }
    f["directory"].mkdir()
    f["empty"].write_text("")
    f["binary"].write_bytes(bytes(range(256)) * 4)
    f["nested"].write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    f["not-toml"].write_text("[implement\npreset = \n")
    f["campaign"].write_text(LONG_CAMPAIGN)
    f["sweep"].write_text(SWEEP)
    f["optimize"].write_text(OPTIMIZE)
    f["implement"].write_text(IMPLEMENT_FILE)
    f["plain-file"].write_text("not a directory\n")
    return f


# the subcommands that read a file, with the arguments that make the rest valid
FILE_COMMANDS = {
    "run": ["run", "{}", "--out", "out", "--no-progress"],
    "montecarlo": ["montecarlo", "{}", "--out", "out", "--no-progress", "--no-plot"],
    "sweep": ["sweep", "{}"],
    "optimize": ["optimize", "{}"],
    "modes": ["modes", "{}"],
    "frf": ["frf", "{}", "--speed", "2.0", "--out", "out"],
    "replay": ["replay", "{}", "--run", "0", "--no-progress"],
}
BAD_FILES = ["missing", "directory", "binary", "nested", "not-toml", "empty"]


@pytest.mark.parametrize("bad", BAD_FILES)
@pytest.mark.parametrize("command", sorted(FILE_COMMANDS))
def test_bad_input_files_are_one_line(command: str, bad: str, files, tmp_path: Path) -> None:
    if bad == "empty" and command in ("run", "montecarlo", "replay"):
        pytest.skip("an empty campaign file is the default campaign (documented, valid)")
    # an empty implement file describes no implement: refused (issue 22)
    path = files[bad]
    args = [a.format(path) for a in FILE_COMMANDS[command]]
    rc, out, err, _ = tillvib(*args, cwd=tmp_path)
    assert_one_line(rc, out, err, path.name)


# (arguments, what the one line must name); {campaign} etc. are the valid files
BAD_ARGUMENTS = [
    (["montecarlo", "{campaign}", "--runs", "abc"], "--runs"),
    (["montecarlo", "{campaign}", "--runs", "-5", "--out", "out"], "runs"),
    (["montecarlo", "{campaign}", "--runs", "0", "--out", "out"], "runs"),
    (["montecarlo", "{campaign}", "--seed", "-1", "--out", "out"], "seed"),
    (["montecarlo", "{campaign}", "--shard-size", "0", "--out", "out"], "shard_size"),
    (["montecarlo", "{campaign}", "--dask-local", "0", "--out", "out"], "--dask-local"),
    (["montecarlo", "{campaign}", "--model", "quantum"], "--model"),
    (["frf", "{implement}", "--speed", "nan", "--out", "out"], "--speed"),
    (["frf", "{implement}", "--speed", "-2", "--out", "out"], "--speed"),
    (["frf", "{implement}", "--speed", "2", "--fmin", "-1", "--out", "out"], "--fmin"),
    (
        ["frf", "{implement}", "--speed", "2", "--fmin", "5", "--fmax", "1", "--out", "out"],
        "--fmin",
    ),
    (["modes"], "--preset"),
    (["modes", "--preset", "tractor"], "--preset"),
    (["paper", "--c1", "abc"], "--c1"),
    (["paper", "--c1", "nan", "--no-figures"], "c1"),
    (["paper", "--k1", "inf", "--c1", "5000", "--no-figures"], "k1"),
    (["profile", "--class", "Z", "--out", "out"], "class"),
    (["profile", "--class", "C", "--w", "nan", "--out", "out"], "w"),
    (["profile", "--class", "C", "--band", "1", "0", "--out", "out"], "band"),
    (["profile", "--class", "C", "--length", "-1", "--out", "out"], "length"),
    (["profile", "--class", "C", "--dx", "0", "--out", "out"], "dx"),
    (["profile", "--class", "C", "--seed", "-1", "--out", "out"], "seed"),
    (["profile", "--class", "C", "--run", "-1", "--out", "out"], "run"),
    (["profile", "--class", "C", "--radius", "-1", "--out", "out"], "radius"),
    (["profile", "--class", "C"], "--out"),
    (["replay", "{campaign}", "--run", "abc"], "--run"),
    (["replay", "{campaign}"], "--run"),
    (["replay", "{campaign}", "--run", "100000"], "--run"),
    (["replay", "{campaign}", "--run", "-1"], "--run"),
    (["replay", "{campaign}", "--worst", "mean"], "--worst"),
    (["replay", "{campaign}", "--run", "0", "--fps", "0"], "--fps"),
    (["replay", "{campaign}", "--run", "0", "--window", "nan"], "--window"),
    (["replay", "{campaign}", "--run", "0", "--start", "-1"], "--start"),
    (["replay", "{plain-file}", "--run", "0"], "source"),
    (["run", "{campaign}", "--bogus"], "--bogus"),
    (["nosuchcommand"], "nosuchcommand"),
]


@pytest.mark.parametrize(
    ("args", "shown"), BAD_ARGUMENTS, ids=lambda v: " ".join(v) if isinstance(v, list) else v
)
def test_bad_arguments_are_one_line(args, shown, files, tmp_path: Path) -> None:
    argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    rc, out, err, _ = tillvib(*argv, cwd=tmp_path)
    assert_one_line(rc, out, err, shown)


# outputs that cannot be written: each refused before the (long) computation starts
BAD_OUTPUTS = [
    (["run", "{campaign}", "--out", UNWRITABLE + "/x", "--no-progress"], "--out"),
    (["run", "{campaign}", "--out", "{plain-file}", "--no-progress"], "--out"),
    (["montecarlo", "{campaign}", "--out", UNWRITABLE + "/x", "--no-progress"], "--out"),
    (["montecarlo", "{campaign}", "--out", "{plain-file}", "--no-progress"], "--out"),
    (["montecarlo", "{campaign}", "--checkpoint", "{plain-file}", "--no-progress"], "checkpoint"),
    (
        ["montecarlo", "{campaign}", "--checkpoint", UNWRITABLE + "/c", "--no-progress"],
        "checkpoint",
    ),
    (["sweep", "{sweep}", "--csv", UNWRITABLE + "/t.csv"], "--csv"),
    (["sweep", "{sweep}", "--csv", "{directory}"], "--csv"),
    (["sweep", "{sweep}", "--plot", UNWRITABLE + "/p.png"], "--plot"),
    (["sweep", "{sweep}", "--plot", "{directory}"], "--plot"),
    (["optimize", "{optimize}", "--output", UNWRITABLE + "/o.toml"], "--output"),
    (["optimize", "{optimize}", "--output", "{directory}"], "--output"),
    (["modes", "{implement}", "--plot", UNWRITABLE + "/m"], "--out"),
    (["frf", "{implement}", "--speed", "2", "--out", UNWRITABLE + "/f"], "--out"),
    (["frf", "{implement}", "--speed", "2", "--out", "{plain-file}"], "--out"),
    (["replay", "{campaign}", "--run", "0", "--animate", UNWRITABLE + "/r.gif"], "--animate"),
    (["replay", "{campaign}", "--run", "0", "--animate", "{directory}"], "--animate"),
    (["replay", "{campaign}", "--run", "0", "--animate", "run.avi"], "--animate"),
    (["replay", "{campaign}", "--run", "0", "--plot", UNWRITABLE + "/r.png"], "--plot"),
    (["paper", "--c1", "5000", "--out", UNWRITABLE + "/p"], "--out"),
    (["profile", "--class", "C", "--out", UNWRITABLE + "/p"], "--out"),
    (["profile", "--class", "C", "--out", "{plain-file}"], "--out"),
]


@pytest.mark.parametrize(
    ("args", "shown"), BAD_OUTPUTS, ids=lambda v: " ".join(v) if isinstance(v, list) else v
)
def test_unwritable_outputs_are_refused_before_computing(args, shown, files, tmp_path: Path):
    argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in args]
    rc, out, err, took = tillvib(*argv, cwd=tmp_path)
    assert_one_line(rc, out, err, shown)
    assert took < 20.0, f"took {took:.1f} s: the output was checked after computing"


def test_an_unreachable_dask_scheduler_fails_within_seconds(files, tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    rc, out, err, took = tillvib(
        "montecarlo",
        str(files["campaign"]),
        "--dask-scheduler",
        "tcp://127.0.0.1:9",
        "--out",
        "out",
        "--no-progress",
        cwd=tmp_path,
    )
    assert_one_line(rc, out, err, "--dask-scheduler", "tcp://127.0.0.1:9", "s")
    assert took < 15.0, f"took {took:.1f} s to give up on the scheduler"
