"""Checkpoints that cannot lie and files that explain themselves (issue 13): tampered,
empty, truncated, foreign and mismatched shards are set aside with a warning and
computed again, bit for bit as before; bad checkpoint paths and a directory in use are
refused before any run; a saved result that is not one says what is wrong with it, as a
:class:`tillvib.ParameterError` naming the file, never a zip or pickle error."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

import montecarlo_double as double
from campaign_checks import assert_identical
from tillvib import ParameterError
from tillvib.montecarlo import MonteCarloResult, monte_carlo
from tillvib.npzfile import NpzError, content_hash

SHARD = "shard-{:012d}-{:012d}.npz"


@pytest.fixture
def setup(monkeypatch):
    double.install(monkeypatch)
    return double.FakeImplement.preset("row-unit"), double.FakeField.iso8608("C")


def campaign(setup, **kw):
    implement, field = setup
    args = dict(speed=3.0, duration=2.0, runs=12, seed=3, progress=False, shard_size=4)
    args.update(kw)
    return monte_carlo(implement, field, **args)


def rewrite(path: Path, change) -> None:
    """Loads a shard, lets ``change`` edit its arrays, and writes it back."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def keep_hash(change):
    """``change``, then the content hash recomputed: only the other checks can tell."""

    def both(arrays):
        change(arrays)
        body = {
            k: v
            for k, v in arrays.items()
            if k not in ("content_hash", "parameter_hash", "shard_range", "shard_rows")
        }
        arrays["content_hash"] = np.array(content_hash(body))

    return both


TAMPERING = {
    "empty file": lambda p: p.write_bytes(b""),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "random bytes": lambda p: p.write_bytes(bytes(range(256)) * 8),
    "a value changed": lambda p: rewrite(
        p, lambda a: a.__setitem__("rms_depth_deviation", a["rms_depth_deviation"] * 1.01)
    ),
    "range not its name": lambda p: rewrite(
        p, keep_hash(lambda a: a.__setitem__("shard_range", np.array([0, 5])))
    ),
    "row count not its name": lambda p: rewrite(
        p, keep_hash(lambda a: a.__setitem__("shard_rows", np.array(5)))
    ),
    "object array": lambda p: rewrite(
        p, lambda a: a.__setitem__("run", np.array([object()] * 4, dtype=object))
    ),
}


@pytest.mark.parametrize("how", TAMPERING)
def test_a_tampered_shard_is_set_aside_and_computed_again(setup, tmp_path, how):
    reference = campaign(setup)
    ckpt = tmp_path / "ckpt"
    campaign(setup, checkpoint=ckpt)
    victim = ckpt / SHARD.format(4, 8)
    TAMPERING[how](victim)
    with pytest.warns(RuntimeWarning, match=r"runs 4\.\.7 are computed again"):
        again = campaign(setup, checkpoint=ckpt)
    assert again.computed_runs == 4
    assert_identical(reference, again)
    assert (ckpt / (SHARD.format(4, 8) + ".rejected")).exists()
    # the recomputed shard is good: a third call computes nothing
    assert campaign(setup, checkpoint=ckpt).computed_runs == 0


def test_a_shard_renamed_to_another_range_is_not_merged(setup, tmp_path):
    reference = campaign(setup)
    ckpt = tmp_path / "ckpt"
    campaign(setup, checkpoint=ckpt)
    (ckpt / SHARD.format(8, 12)).unlink()
    (ckpt / SHARD.format(4, 8)).rename(ckpt / SHARD.format(8, 12))
    with pytest.warns(RuntimeWarning, match="computed again"):
        again = campaign(setup, checkpoint=ckpt)
    assert len(again.table["run"]) == 12 and again.computed_runs == 8
    assert_identical(reference, again)


@pytest.mark.parametrize("path", ["", "   "])
def test_an_empty_checkpoint_path_is_refused(setup, path):
    with pytest.raises(ParameterError) as err:
        campaign(setup, checkpoint=path)
    assert err.value.parameter == "checkpoint"


def test_an_unwritable_checkpoint_is_refused_before_any_run(setup, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    with pytest.raises(ParameterError) as err:
        campaign(setup, checkpoint=blocker / "ckpt")  # a directory cannot be made here
    assert err.value.parameter == "checkpoint" and "writable" in str(err.value)
    with pytest.raises(ParameterError, match="is a file"):
        campaign(setup, checkpoint=blocker)


def test_a_directory_in_use_by_another_process_is_refused(setup, tmp_path):
    ckpt = tmp_path / "ckpt"
    campaign(setup, checkpoint=ckpt)  # a finished campaign leaves the directory free
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            textwrap.dedent(f"""
            import fcntl, os, sys, time
            fd = os.open({str(ckpt / ".lock")!r}, os.O_RDWR | os.O_CREAT)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.ftruncate(fd, 0); os.write(fd, str(os.getpid()).encode())
            print("locked", flush=True)
            time.sleep(30)
        """),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(ParameterError, match=f"in use.*{holder.pid}"):
            campaign(setup, checkpoint=ckpt)
    finally:
        holder.kill()
        holder.wait()
    assert campaign(setup, checkpoint=ckpt).computed_runs == 0  # free again, all reused


# ---------------------------------------------------------------- saved results


@pytest.fixture
def saved(setup, tmp_path) -> Path:
    return campaign(setup).save(tmp_path / "result.npz")


def damaged_copy(saved: Path, tmp_path: Path, edit) -> Path:
    with np.load(saved) as data:
        arrays = {k: data[k] for k in data.files}
    edit(arrays)
    out = tmp_path / "damaged.npz"
    np.savez(out, **arrays)
    return out


def meta_edit(change):
    def edit(arrays):
        meta = json.loads(str(arrays["metadata"]))
        change(meta)
        arrays["metadata"] = np.array(json.dumps(meta))

    return edit


LOAD_CASES = {
    "missing file": (lambda s, t: t / "nope.npz", "no such file"),
    "empty file": (lambda s, t: (t / "e.npz", (t / "e.npz").write_bytes(b""))[0], "empty"),
    "random bytes": (
        lambda s, t: (t / "r.npz", (t / "r.npz").write_bytes(bytes(range(256)) * 4))[0],
        "not a zip",
    ),
    "truncated": (
        lambda s, t: (t / "t.npz", (t / "t.npz").write_bytes(s.read_bytes()[:-200]))[0],
        "not a zip|damaged|truncated",
    ),
    "no metadata": (lambda s, t: damaged_copy(s, t, lambda a: a.pop("metadata")), "metadata"),
    "no table column": (
        lambda s, t: damaged_copy(s, t, lambda a: a.pop("table.rms_depth_deviation")),
        "rms_depth_deviation",
    ),
    "rows disagree with the metadata": (
        lambda s, t: damaged_copy(
            s, t, meta_edit(lambda m: m["parameters"]["campaign"].__setitem__("runs", 50))
        ),
        "says 50 runs",
    ),
    "unknown format": (
        lambda s, t: damaged_copy(s, t, meta_edit(lambda m: m.__setitem__("format", 99))),
        "unknown format",
    ),
    "metadata not JSON": (
        lambda s, t: damaged_copy(s, t, lambda a: a.__setitem__("metadata", np.array("{oops"))),
        "metadata",
    ),
    "an object array": (
        lambda s, t: damaged_copy(
            s, t, lambda a: a.__setitem__("spectra", np.array([None], dtype=object))
        ),
        "Python objects",
    ),
}


@pytest.mark.parametrize("case", LOAD_CASES)
def test_loading_a_bad_file_says_what_is_wrong(saved, tmp_path, case):
    make, message = LOAD_CASES[case]
    path = make(saved, tmp_path)
    with pytest.raises(NpzError, match=message) as err:
        MonteCarloResult.load(path)
    assert isinstance(err.value, ParameterError)
    assert err.value.path == str(path)
    assert "allow_pickle" not in str(err.value)


def test_a_good_file_still_loads(saved):
    assert MonteCarloResult.load(saved).runs == 12
    with zipfile.ZipFile(saved) as z:
        assert "metadata.npy" in z.namelist()
