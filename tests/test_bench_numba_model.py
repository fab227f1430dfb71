"""The numba baseline of ``benches/compare.py`` (``benches/numba_model.py``) computes
the same model as tillvib: its right-hand side matches ``Implement.accelerations`` at
random states, and its RK4 runs give tillvib's per-run statistics. Skipped without
numba, so that a change to the Rust model cannot leave the benchmark comparing against
a different computation unnoticed."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))

import numba_model as nm
import tillvib as tv


def _nonlinear_contact(name: str) -> tv.Implement:
    """The preset with contact exponents 1.5 and 2 (the presets' rollers are linear)."""
    d = tv.Implement.preset(name).to_dict()
    for roller, p in zip(d["rollers"], (1.5, 2.0), strict=True):
        roller["p"] = p
    return tv.Implement.from_dict(d)


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
@pytest.mark.parametrize("contact", ["preset", "p>1"])
def test_rhs_matches_accelerations(name, contact):
    imp = tv.Implement.preset(name) if contact == "preset" else _nonlinear_contact(name)
    res = nm.check_against_tillvib(imp, n=200, seed=3)
    assert res["ok"], res
    # the random states exercise both contact branches of each roller
    assert all(0 < c < res["states"] for c in res["in_contact"]), res


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_rk4_runs_match_batch(name):
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608("C")
    speed, duration, dt, warmup, seed = 3.0, 2.0, 1e-3, 0.5, 5
    runs = [0, 1, 2, 7]
    s = nm.setup(imp, field, speed, duration, dt, warmup)
    prof = np.stack([field.sample((s.samples - 1) * s.dx, s.dx, seed=seed, run=r) for r in runs])
    assert prof.shape == (len(runs), s.samples)
    st = nm.integrate(s, prof, nm.start_states(imp, prof, s))
    ref = tv.batch(imp, field, speed, duration, runs, seed=seed, dt=dt, warmup=warmup)
    assert np.all(st[:, nm.STAT_COLUMNS.index("diverged_at")] == -1)
    assert np.all(st[:, 0] == ref.samples_per_run)
    # tillvib's SIMD sin/cos differ from libm by an ulp or so: round-off, not method
    np.testing.assert_allclose(
        nm.rms_depth_deviation(st), ref.stats["rms_depth_deviation"], rtol=1e-12
    )
    np.testing.assert_allclose(st[:, 3], ref.stats["max_abs_depth_deviation"], rtol=1e-12)
    np.testing.assert_array_equal(st[:, 7:9], ref.stats["liftoff_count"])
