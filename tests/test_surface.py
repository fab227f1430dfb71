"""One surface per (field, seed, run) (issue 14, item 4): every spacing, speed and step
reads the same continuous surface, whose statistics are the field's, and RK4's per-run
statistics converge as dt falls because the surface no longer changes with it."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib as tv

V12 = 12.0 / 3.6
V72 = 7.2 / 3.6


@pytest.mark.parametrize("cls", ["C", "E"])
def test_heights_at_common_positions_are_the_same_at_every_step_and_speed(cls):
    """The engine's spacings dx = V0·dt at 12 km/h for dt = 2, 1, 0.5, 0.25 ms and at
    7.2 km/h: the heights at the positions common to two grids agree. They are the same
    arithmetic on the same coarse samples, so they agree to rounding (the surface's
    documented interpolation accuracy, 1.3e-6 of the kernel, is about the surface
    against an ideal band-limited one, not between its readers)."""
    field = tv.Field.iso8608(cls)
    length = 60.0
    ref = field.sample(length, V12 * 2e-3, seed=3, run=5)
    scale = np.max(np.abs(ref))
    for k in (1, 2, 3):
        fine = field.sample(length, V12 * 2e-3 / 2**k, seed=3, run=5)
        assert np.array_equal(fine[:: 2**k][: ref.size], ref), k
    # 7.2 km/h at 2 ms is dx = 4 mm; 12 km/h at 0.4 ms is 4/3 mm: common every 12 mm
    slow = field.sample(length, V72 * 2e-3, seed=3, run=5)
    fast = field.sample(length, V12 * 4e-4, seed=3, run=5)
    n = min(slow[::3].size, fast[::9].size)
    assert n > 4000
    assert np.max(np.abs(slow[::3][:n] - fast[::9][:n])) < 1e-12 * scale
    # a different run or seed is a different surface
    assert not np.allclose(field.sample(length, V12 * 2e-3, seed=3, run=6), ref)


def test_the_surface_is_the_field_s_whatever_the_spacing():
    """The mean square of many runs at three spacings (finer and coarser than the
    synthesis grid d_c = 25 mm) is the band variance within 3 standard errors."""
    field = tv.Field.iso8608("C")
    runs = list(range(200))
    for dx in (V12 * 2.5e-4, V12 * 2e-3, 0.04):
        rows = field.sample_runs(40.0, dx, seed=9, runs=runs)
        ms = np.mean(rows**2, axis=1)
        se = ms.std(ddof=1) / np.sqrt(len(runs))
        assert abs(ms.mean() - field.variance()) < 3 * se, (dx, ms.mean(), field.variance(), se)


def _rms(imp, field, dt, **kw):
    return tv.batch(imp, field, V12, 8.0, runs=4, seed=1, dt=dt, warmup=2.0, **kw).stats


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_rk4_shows_its_order_per_run_on_random_fields(name):
    """A dt-convergence study per run on class A at 12 km/h: for each of four runs, the
    RMS over time of the depth deviation of nonlinear RK4 minus that of Dormand–Prince
    at rtol 1e-12 over the same input, at dt, dt/2, dt/4, dt/8. The surface is the same
    at every dt, so RK4's error falls at its order in every run: ratio 16 per halving
    (measured 16.03–16.37, both presets), accepted in [10, 22].

    Class A keeps both rollers loaded, so the right-hand side is smooth. Where a roller
    lifts or its contact passes a non-smooth point (class B and C at this speed), RK4
    drops to low order near the event and the ratios of those runs wander (measured on
    class B: 2 of 4 cultivator runs); the error of the RMS statistic itself is a signed
    sum whose dt⁴ coefficient can nearly cancel in a run, so the trace error is the
    measure here."""
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608("A")
    dt0 = 2e-3 if name == "row-unit" else 4e-3
    ratios = []
    for run in range(4):
        errs = []
        for k in range(4):
            kw = dict(speed=V12, duration=8.0, dt=dt0 / 2**k, warmup=2.0, seed=1, run=run)
            rk = tv.simulate(imp, field, **kw)
            dp = tv.simulate(imp, field, method="dopri5", rtol=1e-12, **kw)
            steady = rk.t >= 2.0
            errs.append(np.sqrt(np.mean((rk.depth_deviation - dp.depth_deviation)[steady] ** 2)))
            assert np.all(rk.stats()["min_roller_force"] > 0.0)
        ratios.append(np.array(errs[:-1]) / np.array(errs[1:]))
    ratios = np.array(ratios)
    assert np.all((ratios > 10.0) & (ratios < 22.0)), ratios


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_per_run_statistics_converge_as_dt_falls(name):
    """The per-run nonlinear RK4 RMS depth deviation on class C at 12 km/h (rollers lift
    at times) at dt = 1, 0.5, 0.25, 0.125 ms: every run changes by less than 5e-4 of
    itself at each halving, and the mean change falls at each halving. Before, when the
    surface changed with dt, runs changed by 1–13 % at every halving. (What is left is
    the engine's own discretisation of the input and the statistic: the first-order
    hold of the heights over a step, O(dt²), and the time average over the step
    samples, O(dt) at its two ends — not the surface.)"""
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608("C")
    rms = np.array([_rms(imp, field, 1e-3 / 2**k)["rms_depth_deviation"] for k in range(4)])
    change = np.abs(np.diff(rms, axis=0)) / rms[0]
    assert np.all(change < 5e-4), change
    mean = change.mean(axis=1)
    assert np.all(mean[1:] < mean[:-1]), mean
