"""Checks shared by the Monte-Carlo test files."""

from __future__ import annotations

import numpy as np

from tillvib.montecarlo import MonteCarloResult


def assert_identical(a: MonteCarloResult, b: MonteCarloResult) -> None:
    """Two campaign results are the same bit for bit: table, histogram, spectra."""
    assert a.table.keys() == b.table.keys()
    for key in a.table:
        assert a.table[key].dtype == b.table[key].dtype, key
        # bit for bit, NaN included (the control columns of a run without controls)
        assert a.table[key].tobytes() == b.table[key].tobytes(), key
    for name in ("histogram_edges", "histogram_counts", "spectrum_freq", "spectra"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert a.parameters == b.parameters
    assert (a.samples_per_run, a.dt, a.warmup) == (b.samples_per_run, b.dt, b.warmup)
