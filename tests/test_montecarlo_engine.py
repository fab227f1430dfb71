"""Monte-Carlo campaigns on the real engine (issue 6's tests): the linear campaign
against the analytic σ of docs/model.md §2.4, the coverage of the 95 % interval, bit-identical
results locally, on a dask.distributed cluster and after an interrupted checkpointed
run, exact replay and save/load, the CLI's main job, and config errors from the real
Implement and Field."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import tillvib
import tillvib.montecarlo
from campaign_checks import assert_identical
from tillvib import ParameterError, campaign_stats
from tillvib.montecarlo import MonteCarloResult, monte_carlo


@pytest.fixture(scope="module")
def row_unit():
    return tillvib.Implement.preset("row-unit")


@pytest.fixture(scope="module")
def field():
    return tillvib.Field.iso8608("C")


# ---------------------------------------------------------------- physics


@pytest.mark.parametrize("preset", ["row-unit", "cultivator"])
@pytest.mark.parametrize("speed", [2.0, 4.0])
def test_linear_campaign_rms_matches_the_analytic_sigma(preset, speed, field):
    implement = tillvib.Implement.preset(preset)
    r = monte_carlo(implement, field, speed, 20.0, 48, seed=11, model="linear", progress=False)
    rms = campaign_stats.rms_interval(r.table["rms_depth_deviation"])
    sigma = r.analytic_sigma()
    # the run is the independent unit: the standard error is the spread of the runs'
    # mean squares over sqrt(runs), mapped through the square root (delta method)
    assert abs(rms.estimate - sigma) <= 3 * rms.stderr, (rms, sigma)
    lin = r.summary()["linear_reference"]
    assert lin["analytic_sigma"] == sigma and lin["comparable"]


def test_interval_coverage_over_200_small_campaigns(row_unit, field):
    """Each campaign: 6 runs; its 95 % interval of the RMS should cover the analytic σ in
    95 % of campaigns. With 200 campaigns the count is Binomial(200, 0.95): 90-99 %
    (180-198) holds with probability > 0.99. The test can fail: on these very campaigns
    an interval that took the time samples as independent covers σ in 28 % of them, and
    one with the normal quantile instead of Student's (6 runs) in 86.5 %."""
    sigma = None
    covered = 0
    for seed in range(200):
        r = monte_carlo(
            row_unit, field, 3.0, 4.0, 6, seed=1000 + seed, model="linear", progress=False
        )
        sigma = r.analytic_sigma() if sigma is None else sigma
        covered += campaign_stats.rms_interval(r.table["rms_depth_deviation"]).contains(sigma)
    assert 180 <= covered <= 198, covered


# ---------------------------------------------------------------- bit identity


def test_local_dask_lost_worker_and_resumed_runs_are_bit_identical(
    row_unit, field, tmp_path, monkeypatch
):
    distributed = pytest.importorskip("dask.distributed")
    args = (row_unit, field, 3.0, 4.0, 24)
    kw = dict(seed=5, progress=False)
    local = monte_carlo(*args, **kw)
    # the control statistics are on by default, and compared bit for bit below too
    assert np.isfinite(local.table["control_mean_square"]).all()
    assert local.summary()["control_variates"]["enabled"]
    assert_identical(local, monte_carlo(*args, shard_size=7, **kw))

    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        on_dask = monte_carlo(*args, executor=client.get_executor(), shard_size=5, **kw)
        assert_identical(local, on_dask)

        # a worker lost mid-campaign (SIGKILL): dask runs its shards again elsewhere
        victim = sorted(client.run(os.getpid).values())[0]
        lost_ckpt = tmp_path / "lost"
        killed, finished = threading.Event(), threading.Event()

        def kill_a_worker():
            while not finished.is_set():
                if len(list(lost_ckpt.glob("shard-*.npz"))) >= 2:
                    os.kill(victim, signal.SIGKILL)
                    killed.set()
                    return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_a_worker, daemon=True)
        killer.start()
        many = (row_unit, field, 3.0, 20.0, 60)  # shards long enough for the kill to land
        try:
            survived = monte_carlo(
                *many, executor=client.get_executor(), shard_size=2, checkpoint=lost_ckpt, **kw
            )
        finally:
            finished.set()  # never signal a pid after the campaign: it may be reused
            killer.join()
        assert killed.is_set()
    assert_identical(monte_carlo(*many, **kw), survived)

    # Ctrl-C arriving inside the engine during the third shard
    real_batch, calls = tillvib.batch, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real_batch(*a, **k)

    monkeypatch.setattr(tillvib.montecarlo, "batch", interrupted)
    ckpt = tmp_path / "ckpt"
    with pytest.raises(KeyboardInterrupt):
        monte_carlo(*args, shard_size=4, checkpoint=ckpt, **kw)
    monkeypatch.setattr(tillvib.montecarlo, "batch", real_batch)
    resumed = monte_carlo(*args, shard_size=4, checkpoint=ckpt, **kw)
    assert resumed.computed_runs == 24 - 8
    assert_identical(local, resumed)


def test_killed_process_resumes_bit_identically(row_unit, field, tmp_path):
    """A campaign process killed with SIGKILL mid-run, then resumed here.

    Shards are made long (10 runs of 20 s) so that, after the second shard file
    appears, the other 18 take far longer than the signal needs to land, in a release
    build too (a short campaign can finish between two polls there)."""
    ckpt = tmp_path / "ckpt"
    script = textwrap.dedent(
        f"""
        import tillvib
        tillvib.monte_carlo(tillvib.Implement.preset("row-unit"), tillvib.Field.iso8608("C"),
                            3.0, 20.0, 200, seed=9, shard_size=10, checkpoint={str(ckpt)!r},
                            progress=False)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while len(list(ckpt.glob("shard-*.npz"))) < 2:
            assert proc.poll() is None, "the campaign process ended before it was killed"
            assert time.monotonic() < deadline
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    done = len(list(ckpt.glob("shard-*.npz")))
    resumed = monte_carlo(
        row_unit, field, 3.0, 20.0, 200, seed=9, shard_size=10, checkpoint=ckpt, progress=False
    )
    assert resumed.computed_runs == 200 - 10 * done > 0
    assert_identical(monte_carlo(row_unit, field, 3.0, 20.0, 200, seed=9, progress=False), resumed)


def test_ctrl_c_in_the_cli_then_resume(tmp_path):
    """SIGINT (what Ctrl-C sends) to ``tillvib montecarlo --checkpoint``: it stops with
    exit code 130, and the same command then finishes from the checkpoint. Long shards,
    as in the SIGKILL test, so that the signal always lands mid-campaign."""
    config = tmp_path / "c.toml"
    config.write_text(
        "[campaign]\nspeed = 3.0\nduration = 20.0\nruns = 200\nseed = 4\nshard_size = 10\n",
        encoding="utf-8",
    )
    ckpt, out = tmp_path / "ckpt", tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "tillvib",
        "montecarlo",
        str(config),
        "--checkpoint",
        str(ckpt),
        "--out",
        str(out),
        "--no-plot",
        "--no-progress",
    ]
    # A shell that starts jobs in the background (as CI runners may) leaves SIGINT
    # ignored in its children, and Python then installs no KeyboardInterrupt handler:
    # give the campaign the default disposition, as an interactive terminal would.
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while len(list(ckpt.glob("shard-*.npz"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err, err
    done = len(list(ckpt.glob("shard-*.npz")))
    assert 2 <= done < 20
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    resumed = MonteCarloResult.load(out / "result.npz")
    assert resumed.computed_runs == 200 - 10 * done
    assert_identical(
        monte_carlo(
            tillvib.Implement.preset("row-unit"),
            tillvib.Field.iso8608("C"),
            3.0,
            20.0,
            200,
            seed=4,
            progress=False,
        ),
        resumed,
    )


def test_checkpoint_with_other_parameters_is_refused(row_unit, field, tmp_path):
    monte_carlo(row_unit, field, 3.0, 2.0, 3, checkpoint=tmp_path, progress=False)
    heavier = tillvib.Implement.from_dict({**row_unit.to_dict(), "m": row_unit.to_dict()["m"] + 1})
    with pytest.raises(ParameterError, match=r"implement\.m: checkpoint has"):
        monte_carlo(heavier, field, 3.0, 2.0, 3, checkpoint=tmp_path, progress=False)
    with pytest.raises(ParameterError, match=r"campaign\.model"):
        monte_carlo(
            row_unit, field, 3.0, 2.0, 3, checkpoint=tmp_path, model="linear", progress=False
        )


# ---------------------------------------------------------------- replay and files


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_replay_reproduces_rows_exactly(row_unit, field, model):
    r = monte_carlo(row_unit, field, 3.0, 3.0, 9, seed=2, model=model, progress=False)
    for i in (0, 4, 8):
        trace = r.replay(i)
        stats = r.replay_stats(i)
        for key, value in r.row(i).items():
            assert np.array_equal(np.asarray(stats[key]), value, equal_nan=True), (i, key)
        assert trace.depth_deviation.shape == trace.t.shape


def test_save_load_round_trip_is_exact(row_unit, field, tmp_path):
    r = monte_carlo(row_unit, field, 3.0, 3.0, 5, seed=3, progress=False)
    back = MonteCarloResult.load(r.save(tmp_path / "r.npz"))
    assert_identical(r, back)
    assert back.implement.to_dict() == row_unit.to_dict()
    assert back.field.to_dict() == field.to_dict()
    assert_identical(
        back, monte_carlo(back.implement, back.field, 3.0, 3.0, 5, seed=3, progress=False)
    )


# ---------------------------------------------------------------- config and CLI


def test_cli_run_with_a_tiny_config(tmp_path, capsys):
    from tillvib.cli import main

    config = tmp_path / "tiny.toml"
    config.write_text(
        '[implement]\npreset = "cultivator"\n[field]\nclass = "C"\n'
        "[campaign]\nspeed_kmh = 10.0\nduration = 2.0\nruns = 4\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "Static equilibrium" in text and "run-steps/s" in text
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["statistics"]["campaign"]["runs"] == 4
    assert len(report["modes"]) >= 2  # the pin hitch has two degrees of freedom
    assert (out / "report.png").stat().st_size > 10_000
