"""The memory budget (issue 13): under a low address-space limit the calls whose
allocations grow with their inputs are refused with a ParameterError naming the input
and the bytes — never a Rust allocation abort — and calls inside the budget run."""

from __future__ import annotations

import resource
import subprocess
import sys
import textwrap

import pytest

LIMIT = 3 * 2**30  # 3 GiB of address space: the budget becomes half of it

CASES = {
    "recorded traces": (
        "tv.batch(R, C, 3.0, 30000.0, runs=range(8), record=range(8))",
        "duration",
    ),
    "a campaign table": ("tv.monte_carlo(R, C, 3.0, 2.0, 10**12, progress=False)", "runs"),
    "a profile": ("C.sample(2e5, 0.001, 0)", "length"),
    "profiles": ("C.sample_runs(4e4, 0.005, 0, list(range(30)))", "runs"),
    # a band reaching down to 5e-4 cycles/m needs a 2^20-tap kernel: each of 8 threads'
    # lane group of coarse streams holds about 0.5 GB, the profiles only 0.2 GB in all
    "long kernels' synthesis streams": (
        "tv.batch(R, tv.Field.psd(1e-4, 2.0, band=(5e-4, 10.0)), 3.0, 700.0, runs=range(64), "
        "threads=8)",
        "band",
    ),
    "a sweep grid": (
        "tv.sweep(R, {'l_ab': [0.4] * 10**5, 'm': [50.0] * 10**5}, 'C', 3.0)",
        "params",
    ),
}


def run_limited(call: str) -> subprocess.CompletedProcess[str]:
    script = textwrap.dedent(f"""
        import tillvib as tv
        R, C = tv.Implement.preset("row-unit"), tv.Field.iso8608("C")
        try:
            {call}
            print("finished")
        except tv.ParameterError as err:
            print("refused", err.parameter, tv._core.memory_budget())
            print(err)
        """)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (LIMIT, LIMIT))

    return subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=limit,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": ":".join(sys.path)},
    )


@pytest.mark.parametrize("case", CASES)
def test_an_allocation_over_the_budget_is_refused_by_name(case):
    call, parameter = CASES[case]
    done = run_limited(call)
    assert done.returncode == 0, done.stderr[-2000:]
    first, message = done.stdout.splitlines()[:2]
    word, name, budget = first.split()
    assert (word, name) == ("refused", parameter), done.stdout
    assert int(budget) <= LIMIT // 2
    assert "memory budget" in message and "B for" in message


def test_a_call_inside_the_budget_runs_under_the_same_limit():
    done = run_limited("tv.batch(R, C, 3.0, 5.0, runs=range(8), record=[0])")
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "finished"
