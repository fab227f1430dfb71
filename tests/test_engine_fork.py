"""The engine in child processes started by fork and by spawn after the parent used it
(issue 13 item 1): the engine's threads are its own and are started again in a forked
child, where rayon's global pool would have waited for ever on threads that fork did
not copy. Every case runs in a fresh interpreter under a timeout."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

SCRIPT = """
import concurrent.futures as cf, multiprocessing as mp
import numpy as np
import tillvib as tv

def profiles(n):
    return tv.Field.iso8608("C").sample_runs(20.0, 0.01, 2, list(range(n)))

if __name__ == "__main__":
    R, C = tv.Implement.preset("row-unit"), tv.Field.iso8608("C")
    here = tv.monte_carlo(R, C, 3.0, 2.0, 100, progress=False)
    mine = profiles(8)
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context({method!r})) as ex:
        there = tv.monte_carlo(R, C, 3.0, 2.0, 100, shard_size=30, executor=ex, progress=False)
        theirs = ex.submit(profiles, 8).result()
    for key in ("rms_depth_deviation", "liftoff_count"):
        assert np.array_equal(here[key], there[key]), key
    assert np.array_equal(mine, theirs)
    print("ok", flush=True)
"""


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_executor_children_run_the_engine_after_the_parent_did(method, tmp_path):
    if method not in __import__("multiprocessing").get_all_start_methods():
        pytest.skip(f"no {method} on this platform")
    path = tmp_path / "children.py"
    path.write_text(textwrap.dedent(SCRIPT.format(method=method)))
    done = subprocess.run(
        [sys.executable, str(path)], capture_output=True, text=True, timeout=240, cwd=tmp_path
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip().endswith("ok"), done.stdout + done.stderr
