"""Ctrl-C and progress of the engine's long calls: each long call (a batch, one long
run, many profiles, a Monte-Carlo campaign) runs in a fresh process that receives
SIGINT about a second after the call began and must leave it with a
``KeyboardInterrupt`` its own ``except`` catches, within 2 s of the signal; the
progress callback is called with counts that add up to the runs."""

from __future__ import annotations

import time

import numpy as np
import pytest

import tillvib as tv
from interrupting import interrupt
from tillvib.simulate import STAT_KEYS, _prepare

PRELUDE = """
import sys, time
import tillvib as tv
R, C = tv.Implement.preset("row-unit"), tv.Field.iso8608("C")
"""

# each call takes far longer than the delay before its signal uninterrupted (the
# profiles about a second on a fast 2-core machine, the others minutes), so an early
# finish cannot pass for a cancel
SIGNAL_AFTER = {"sample_runs": 0.25}
LONG_CALLS = {
    "batch": "tv.batch(R, C, 3.0, 60.0, runs=100_000, dt=1e-3, progress=lambda n: None)",
    "simulate": "tv.simulate(R, C, 3.0, 16_000.0, dt=1e-3, decimate=100_000)",
    "sample_runs": "C.sample_runs(40_000.0, 0.005, 1, list(range(30)))",
    "monte_carlo": "tv.monte_carlo(R, C, 3.0, 60.0, 100_000, dt=1e-3, progress=False)",
}


@pytest.mark.parametrize("name", sorted(LONG_CALLS))
def test_ctrl_c_stops_a_long_call_with_keyboard_interrupt(name):
    done = interrupt(PRELUDE, LONG_CALLS[name], SIGNAL_AFTER.get(name, 1.0))
    code, out, took = done.code, done.output, done.took
    assert "caught KeyboardInterrupt" in out, out
    assert "PanicException" not in out and "Traceback" not in out, out
    assert code == 3, out
    # the engine looks every 50 ms; the rest is the interpreter's exit
    assert took < 2.0, f"{name}: {took:.2f} s from SIGINT to exit"


def test_progress_adds_up_to_the_runs():
    seen: list[int] = []
    imp = tv.Implement.preset("cultivator")
    res = tv.batch(imp, tv.Field.iso8608("C"), 3.0, 1.5, runs=range(5, 42), progress=seen.append)
    assert sum(seen) == 37 == res.runs.size
    assert all(n > 0 for n in seen)


def test_an_exception_from_progress_stops_the_batch():
    class Stop(Exception):
        pass

    calls = []

    def progress(n):
        calls.append(n)
        raise Stop

    imp = tv.Implement.preset("row-unit")
    began = time.monotonic()
    with pytest.raises(Stop):
        # minutes of work if it were not stopped at the first report
        tv.batch(imp, tv.Field.iso8608("C"), 3.0, 60.0, runs=100_000, dt=1e-3, progress=progress)
    assert len(calls) == 1
    assert time.monotonic() - began < 10.0


def test_results_are_typed_and_read_only():
    imp = tv.Implement.preset("row-unit")
    sim = _prepare(imp, tv.Field.iso8608("C"), 3.0, 2.0, None, model="linear")
    out = sim.batch(3, [1, 2, 4], record=[2], spectrum_runs=[4, 1])
    assert isinstance(out, tv._core.Batch)
    assert isinstance(out.statistics, tv._core.RunStatistics)
    assert out.statistics.keys() == [s.name for s in tv._core.STATISTICS]
    np.testing.assert_array_equal(out.runs, [1, 2, 4])
    np.testing.assert_array_equal(out.spectrum_runs, [1, 4])
    assert out.spectra.shape == (2, sim.spectrum_frequencies().size)
    (trace,) = out.traces
    assert trace.run == 2 and trace.q.shape == (sim.steps + 1, 2)
    for s in tv._core.STATISTICS:
        col = out.statistics[s.name]
        assert col.shape == ((3, 2) if s.per_roller else (3,)), s
        assert col.dtype == np.dtype(s.dtype), s
        assert not col.flags.writeable
    assert out.statistics["rms_depth_deviation"] is out.statistics["rms_depth_deviation"]
    with pytest.raises(KeyError, match="known: mean_depth_deviation"):
        out.statistics["rms"]
    units = {s.name: s.unit for s in tv._core.STATISTICS}
    assert units["rms_depth_deviation"] == "m" and units["min_roller_force"] == "N"
    assert tuple(units) == STAT_KEYS
