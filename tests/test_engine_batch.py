"""Batches and their outputs: reproducibility over threads and calls, agreement with
single runs and with statistics recomputed from traces, lift-off, spectra, errors."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal

import tillvib as tv
from tillvib.simulate import STAT_KEYS

SPEED = 3.0


@pytest.fixture(scope="module")
def cultivator():
    return tv.Implement.preset("cultivator")


@pytest.fixture(scope="module")
def row_unit():
    return tv.Implement.preset("row-unit")


def same_stats(a, b):
    for key in STAT_KEYS:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_identical_for_any_thread_count_and_call_split(cultivator, model):
    field = tv.Field.iso8608("D")
    kw = dict(speed=SPEED, duration=2.0, seed=7, model=model, dt=1e-3)
    one = tv.batch(cultivator, field, runs=range(3, 14), threads=1, **kw)
    two = tv.batch(cultivator, field, runs=range(3, 14), threads=2, **kw)
    # the same runs in two calls, split inside what would be a lane group
    head = tv.batch(cultivator, field, runs=range(3, 8), threads=2, **kw)
    tail = tv.batch(cultivator, field, runs=range(8, 14), threads=2, **kw)
    odd = SimpleNamespace(
        stats={k: np.concatenate([head.stats[k], tail.stats[k]]) for k in STAT_KEYS}
    )
    same_stats(one.stats, two.stats)
    same_stats(one.stats, odd.stats)
    np.testing.assert_array_equal(one.histogram_counts, two.histogram_counts)
    assert one.histogram_counts.sum() == 11 * one.samples_per_run
    assert len(set(one.stats["rms_depth_deviation"].tolist())) == 11  # the runs differ


def test_simulate_reproduces_the_batch_row_bit_for_bit(row_unit):
    field = tv.Field.iso8608("C")
    res = tv.batch(row_unit, field, SPEED, 3.0, runs=6, seed=2, record=[4], dt=1e-3)
    tr = tv.simulate(row_unit, field, SPEED, 3.0, seed=2, run=4, dt=1e-3)
    row = {k: res.stats[k][4] for k in STAT_KEYS}
    for key in STAT_KEYS:
        np.testing.assert_array_equal(tr.stats()[key], row[key], err_msg=key)
        np.testing.assert_array_equal(res.traces[4].stats()[key], row[key], err_msg=key)
    np.testing.assert_array_equal(res.traces[4].depth_deviation, tr.depth_deviation)
    # decimation thins the trace, not the statistics
    thin = tv.simulate(row_unit, field, SPEED, 3.0, seed=2, run=4, dt=1e-3, decimate=10)
    np.testing.assert_array_equal(thin.depth_deviation, tr.depth_deviation[::10])
    assert thin.stats()["rms_depth_deviation"] == tr.stats()["rms_depth_deviation"]


def test_trace_statistics_recomputed_with_numpy(row_unit):
    tr = tv.simulate(row_unit, tv.Field.iso8608("D"), SPEED, 4.0, seed=5, dt=1e-3, tolerance=0.005)
    st = tr.stats()
    counted = tr.t >= tr.warmup - 1e-12
    dh = tr.depth_deviation[counted]
    f = tr.roller_force[counted]
    c = tr.in_contact[counted]
    assert dh.size == round((4.0 - tr.warmup) / tr.dt) + 1

    # a nonlinear run's time means are by the trapezoid rule (docs/model.md §4.4)
    def tmean(v):
        return (np.sum(v, axis=0) - 0.5 * (v[0] + v[-1])) / (len(v) - 1)

    assert st["mean_depth_deviation"] == pytest.approx(tmean(dh), rel=1e-10, abs=1e-15)
    assert st["rms_depth_deviation"] == pytest.approx(np.sqrt(tmean(dh**2)), rel=1e-12)
    assert st["max_abs_depth_deviation"] == np.abs(dh).max()
    # a nonlinear run's time fractions locate each crossing within its step
    # (docs/model.md §4.4): on the quadratic q(s) = a + (b − a)s + κ s(s − 1) through the
    # sample before (p at s = −1; at the first step p on the chord, κ = 0), a and b, the
    # chord's root refined by one Newton step on q, kept in [0, 1]
    e = np.abs(dh) - 0.005
    a, b = e[:-1], e[1:]
    p = np.concatenate([[2 * a[0] - b[0]], e[:-2]])
    cross = a * b < 0
    kappa = 0.5 * (p - 2 * a + b)
    with np.errstate(divide="ignore", invalid="ignore"):
        s0 = a / (a - b)
        s = np.clip(s0 - kappa * s0 * (s0 - 1) / ((b - a) + kappa * (2 * s0 - 1)), 0.0, 1.0)
    share = np.where(cross, np.where(a > 0, s, 1 - s), 0.5 * ((a > 0).astype(float) + (b > 0)))
    assert st["exceedance_fraction"] == pytest.approx(share.mean(), rel=1e-12)
    # the chord alone gives a different time (so the comparison above can tell)
    chord = np.where(cross, np.where(a > 0, s0, 1 - s0), share)
    assert abs(chord.mean() - share.mean()) > 1e-9
    assert st["exceedance_fraction"] > 0.0
    # it differs from the sample count by less than a step per crossing
    crossings = np.sum(cross)
    assert abs(st["exceedance_fraction"] - np.mean(np.abs(dh) > 0.005)) <= (crossings + 2) / (
        dh.size - 1
    )
    # the lift-off fractions locate the zeros of the contact measure (not in the trace):
    # within a step per lift-off and landing of the sample count
    events = np.sum(c[:-1] != c[1:], axis=0)
    assert np.all(
        np.abs(st["liftoff_fraction"] - np.mean(~c, axis=0)) <= (events + 2) / (dh.size - 1)
    )
    np.testing.assert_array_equal(st["liftoff_count"], np.sum(c[:-1] & ~c[1:], axis=0))
    np.testing.assert_array_equal(st["min_roller_force"], f.min(axis=0))
    np.testing.assert_allclose(st["rms_roller_force"], np.sqrt(tmean(f**2)), rtol=1e-12)


def test_liftoff_reported_and_force_never_negative(row_unit):
    # class F: rough enough to lift the rollers, and inside the model's domain (on
    # class G this run presses its rear roller in deeper than its radius, which is
    # refused: test_model_domain.py)
    field = tv.Field.iso8608("F")
    tr = tv.simulate(row_unit, field, SPEED, 3.0, seed=1, dt=5e-4)
    st = tr.stats()
    assert (tr.roller_force >= 0.0).all()
    assert st["liftoff_count"].min() >= 1
    assert (st["liftoff_fraction"] > 0.0).all()
    np.testing.assert_array_equal(st["min_roller_force"], [0.0, 0.0])
    # the linear model cannot lift off: its force goes negative, and that is counted
    lin = tv.simulate(row_unit, field, SPEED, 3.0, seed=1, dt=5e-4, model="linear")
    assert lin.roller_force.min() < 0.0
    assert (lin.stats()["liftoff_fraction"] > 0.0).any()
    assert lin.stats()["min_roller_force"].min() < 0.0


def test_spectra_match_scipy_welch_and_the_histogram_is_pooled(row_unit):
    field = tv.Field.iso8608("C")
    res = tv.batch(
        row_unit, field, SPEED, 6.0, runs=4, record=range(4), spectrum_runs=[2, 0], dt=1e-3
    )
    assert res.spectra.shape == (2, res.spectrum_freq.size)
    np.testing.assert_array_equal(res.spectrum_runs, [2, 0])
    for row, run in enumerate((2, 0)):
        tr = res.traces[run]
        dh = tr.depth_deviation[tr.t >= res.warmup - 1e-12]
        nper = 2 * (res.spectrum_freq.size - 1)
        f, p = signal.welch(dh, fs=1.0 / res.dt, nperseg=nper)
        np.testing.assert_allclose(res.spectrum_freq, f, rtol=1e-12)
        np.testing.assert_allclose(res.spectra[row], p, rtol=1e-9, atol=1e-12 * p.max())
    edges = res.histogram_edges
    assert edges.size == res.histogram_counts.size + 1
    np.testing.assert_allclose(edges[[0, -1]], [-0.2, 0.2])  # ±10 tolerance
    pooled = np.concatenate(
        [res.traces[r].depth_deviation[res.traces[r].t >= res.warmup - 1e-12] for r in range(4)]
    )
    width = edges[1] - edges[0]
    own = np.histogram(np.clip(pooled, edges[0] + width / 2, edges[-1] - width / 2), bins=edges)[0]
    np.testing.assert_array_equal(res.histogram_counts, own)
    assert res.histogram_counts.sum() == 4 * res.samples_per_run


def test_chunk_size_is_deprecated_and_changes_nothing(cultivator):
    field = tv.Field.iso8608("C")
    plain = tv.batch(cultivator, field, SPEED, 1.5, runs=10)
    with pytest.warns(DeprecationWarning, match="chunk_size"):
        chunked = tv.batch(cultivator, field, SPEED, 1.5, runs=10, chunk_size=4)
    same_stats(plain.stats, chunked.stats)
    with pytest.raises(tv.ParameterError, match="`chunk_size`"):
        tv.batch(cultivator, field, SPEED, 1.5, runs=10, chunk_size=0)


def test_step_too_large_gives_the_safe_step(cultivator):
    with pytest.raises(tv.IntegrationError, match=r"use dt <= [0-9.e-]+ s") as err:
        tv.simulate(cultivator, tv.Field.iso8608("C"), SPEED, 2.0, dt=0.05)
    assert "RK4" in str(err.value) or "profile spacing" in str(err.value)
    # the exact linear discretisation has no stability limit, only the profile's
    with pytest.raises(tv.IntegrationError, match="profile spacing"):
        tv.simulate(cultivator, tv.Field.iso8608("C"), SPEED, 2.0, dt=0.05, model="linear")
    tr = tv.simulate(
        cultivator, tv.Field.iso8608("C", band=(0.05, 1.0)), SPEED, 6.0, dt=0.05, model="linear"
    )
    assert np.isfinite(tr.depth_deviation).all()


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(model="quadratic"), "model"),
        (dict(method="euler"), "method"),
        (dict(speed=-1.0), "speed"),
        (dict(duration=0.1), "duration"),
        (dict(dt=0.0), "dt"),
        (dict(warmup=-1.0), "warmup"),
        (dict(decimate=0), "decimate"),
    ],
)
def test_bad_inputs_name_the_parameter(row_unit, kwargs, name):
    args = dict(speed=SPEED, duration=2.0) | kwargs
    with pytest.raises(tv.ParameterError, match=f"`{name}`"):
        tv.simulate(row_unit, tv.Field.iso8608("C"), **args)


def test_batch_run_lists_are_validated(row_unit):
    field = tv.Field.iso8608("C")
    with pytest.raises(tv.ParameterError, match="`runs`"):
        tv.batch(row_unit, field, SPEED, 2.0, runs=[3, 1])
    with pytest.raises(tv.ParameterError, match="`record`"):
        tv.batch(row_unit, field, SPEED, 2.0, runs=4, record=[9])


def test_trace_plot_writes_a_png(row_unit, out_dir):
    tr = tv.simulate(row_unit, tv.Field.iso8608("E"), SPEED, 3.0, seed=3)
    path = out_dir / "trace.png"
    fig = tr.plot(str(path))
    assert path.stat().st_size > 10_000
    assert len(fig.axes) == 2


def test_roller_envelope_bridges_short_waves(row_unit):
    """Waves much shorter than a roller: the envelope (docs/model.md §3) rides on the crests,
    so the roller forces barely fluctuate, whereas the point under the axle follows every
    wave. Waves much longer than the roller: the envelope is the profile itself."""
    x = np.arange(0.0, 20.0, 0.001)

    def force_std(wavelength, envelope):
        field = tv.Field.measured(x, 0.004 * np.sin(2 * np.pi * x / wavelength))
        tr = tv.simulate(row_unit, field, SPEED, 4.0, dt=1e-4, roller_envelope=envelope, warmup=1.0)
        return tr.roller_force[tr.t >= 1.0].std(axis=0), tr

    bare, _ = force_std(0.04, False)
    bridged, tr = force_std(0.04, True)
    # between crests the envelope dips by (λ/2)²/(2r) ≈ 1 mm of the 8 mm crest to
    # trough, and the working body still reads the raw waves: about a fifth remains
    assert (bridged < 0.35 * bare).all(), (bridged, bare)
    assert (tr.roller_force >= 0.0).all()
    long_bare, _ = force_std(8.0, False)
    long_env, _ = force_std(8.0, True)
    np.testing.assert_allclose(long_env, long_bare, rtol=0.02)


def test_a_diverging_run_names_its_index_and_the_time(cultivator):
    """A measured profile with a finite 1000 km cliff at x = 3 m passes every input
    check (finite heights, dt within the RK4 and profile limits of the linear model),
    but the roller force k·1e6 m overflows the state: the run must end in an
    IntegrationError naming its index and when it failed, not return NaN. (The hitch
    link is thrown past the vertical within a step, so it is the domain check that
    names it, before the state is NaN.)"""
    dx, dt, cliff = 0.01, 1e-3, 3.0
    x = np.arange(0.0, 30.0 + dx / 2, dx)
    z = np.where(x >= cliff - dx / 2, 1e6, 0.0)
    field = tv.Field.measured(x, z)
    off = np.asarray(cultivator.track_offsets())
    # the profile starts under the rearmost point; the front point reads the linear
    # piece from x = cliff - dx (height 0) to the cliff at this time
    t_rise = (cliff - dx - (off.max() - off.min())) / SPEED
    with pytest.raises(
        tv.IntegrationError, match=r"run 5 (diverged|left the model's domain) at"
    ) as err:
        tv.simulate(cultivator, field, SPEED, 2.0, dt=dt, seed=1, run=5)
    assert err.value.run == 5
    m = re.search(r"at t = (\S+) s", str(err.value))
    assert m is not None and float(m.group(1)) == err.value.time
    # not before the cliff reaches the implement; measured one step after it, and the
    # bound leaves two more (the time is on the step grid)
    assert t_rise < err.value.time <= t_rise + 3 * dt + 1e-12, (err.value.time, t_rise)
