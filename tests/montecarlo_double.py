"""A private test double of the engine API (CONTRACTS.md §3) for the Monte-Carlo layer's
own tests: shards, merging, checkpoints, files, config and CLI plumbing, independent of
the Rust engine. Each "run" is an AR(1) depth deviation driven by noise seeded on
(seed, run), so that runs are reproducible one by one, like the engine's.

Not a physics model: the physics is tested against the real engine in
``test_montecarlo_engine.py``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from scipy.signal import lfilter

EDGES_PER_TOL = 10


class FakeField:
    def __init__(self, gd0=256e-6, w=2.0, band=(0.05, 10.0)):
        self.gd0, self.w, self.band = gd0, w, tuple(band)

    @classmethod
    def iso8608(cls, cls_name="C", w=2.0, band=None):
        k = "ABCDEFGH".index(cls_name)
        return cls(16 * 4**k * 1e-6, w, band or (0.05, 10.0))

    @classmethod
    def psd(cls, gd0, w, band):
        return cls(gd0, w, band)

    def to_dict(self):
        return {"kind": "psd", "gd0": self.gd0, "w": self.w, "band": list(self.band)}

    @classmethod
    def from_dict(cls, d):
        if d.get("kind") == "iso8608":  # a real tillvib.Field's, as config files build
            return cls.iso8608(d["class"], d["w"], d["band"])
        return cls(d["gd0"], d["w"], d["band"])

    def psd_at(self, n):
        return self.gd0 * (np.asarray(n) / 0.1) ** (-self.w)

    def variance(self):
        return 1.0


class FakeImplement:
    def __init__(self, **params):
        self.params = params

    @classmethod
    def preset(cls, name):
        return cls(hitch="parallelogram", m=50.0, name=name)

    @classmethod
    def from_dict(cls, d):
        return cls(**d)

    def to_dict(self):
        return dict(self.params)

    def depth_variance(self, speed, psd):
        # the AR(1) stationary variance of fake_depth_deviation
        a, s = _ar(self, speed, psd)
        return s * s / (1 - a * a)

    def equilibrium(self):
        return SimpleNamespace(
            q=[0.01, 0.0],
            roller_load=[300.0, 250.0],
            penetration=[0.01, 0.009],
            in_contact=[True, True],
            working_depth=0.05,
            warnings=[],
        )

    def modes(self):
        return [SimpleNamespace(frequency=3.0, damping_ratio=0.3, damped_frequency=2.86)]


def _ar(implement, speed, field):
    return 0.9, 0.004 * np.sqrt(field.gd0 / 256e-6) * (speed / 3.0)


def _dt(dt):
    return 0.01 if dt is None else dt


def _series(implement, field, speed, duration, dt, model, seed, run):
    a, s = _ar(implement, speed, field)
    n = round(duration / dt)
    rng = np.random.default_rng([seed, run])
    e = rng.standard_normal(n) * s
    start = rng.standard_normal() * s / np.sqrt(1 - a * a)
    x = lfilter([1.0], [1.0, -a], e, zi=[a * start])[0]  # x_k = a x_(k-1) + e_k
    if model == "nonlinear":
        x = x + 0.3 * x * np.abs(x) / s
    force = np.stack([300.0 + 3e4 * x, 250.0 - 4e4 * x], axis=1)
    return x, force


def _edges(tolerance):
    return np.linspace(-5 * tolerance, 5 * tolerance, 10 * EDGES_PER_TOL + 1)


def _stats(x, force, tolerance):
    lifted = force <= 0
    starts = lifted[1:] & ~lifted[:-1]
    return {
        "mean_depth_deviation": float(np.mean(x)),
        "rms_depth_deviation": float(np.sqrt(np.mean(x * x))),
        "max_abs_depth_deviation": float(np.max(np.abs(x))),
        "exceedance_fraction": float(np.mean(np.abs(x) > tolerance)),
        "liftoff_fraction": lifted.mean(axis=0),
        "liftoff_count": starts.sum(axis=0).astype(np.int64) + lifted[0].astype(np.int64),
        "min_roller_force": np.maximum(force, 0).min(axis=0),
        "rms_roller_force": np.sqrt(np.mean(np.maximum(force, 0) ** 2, axis=0)),
    }


class FakeTrace:
    def __init__(self, t, x, force, tolerance):
        self.t, self.depth_deviation, self.roller_force = t, x, np.maximum(force, 0)
        self._force, self._tolerance = force, tolerance

    def stats(self):
        return _stats(self.depth_deviation, self._force, self._tolerance)


def fake_simulate(
    implement,
    field,
    speed,
    duration,
    dt=None,
    model="nonlinear",
    method="rk4",
    seed=0,
    run=0,
    warmup=None,
    decimate=1,
    roller_envelope=False,
    tolerance=0.02,
):
    dt = _dt(dt)
    x, force = _series(implement, field, speed, duration, dt, model, seed, run)
    return FakeTrace(np.arange(x.size) * dt, x, force, tolerance)


def fake_batch(
    implement,
    field,
    speed,
    duration,
    runs,
    seed=0,
    model="nonlinear",
    method="rk4",
    dt=None,
    tolerance=0.02,
    warmup=None,
    record=(),
    spectrum_runs=(),
    roller_envelope=False,
    progress=None,
):
    from scipy.signal import welch

    runs = range(runs) if isinstance(runs, int) else runs
    dt = _dt(dt)
    rows = []
    edges = _edges(tolerance)
    counts = np.zeros(edges.size - 1, dtype=np.int64)
    spectra = {}
    freq = welch(np.zeros(64), fs=1 / dt, nperseg=64)[0]
    for r in runs:
        x, force = _series(implement, field, speed, duration, dt, model, seed, r)
        rows.append(_stats(x, force, tolerance))
        counts += np.histogram(x, edges)[0]
        if r in spectrum_runs:
            freq, spectra[r] = welch(x, fs=1 / dt, nperseg=64)
        if progress is not None:
            progress(1)
    stats = {k: np.array([row[k] for row in rows]) for k in rows[0]}
    return SimpleNamespace(
        runs=np.array(list(runs), dtype=np.int64),
        stats=stats,
        samples_per_run=round(duration / dt),
        histogram_edges=edges,
        histogram_counts=counts,
        spectrum_freq=freq,
        spectra=np.array([spectra[r] for r in spectrum_runs]).reshape(-1, freq.size),
        traces={},
        dt=dt,
        warmup=0.0,
        model=model,
        method=method,
    )


def install(monkeypatch):
    """Put the double in place of tillvib's engine, implement and field."""
    import tillvib
    import tillvib.montecarlo

    monkeypatch.setattr(tillvib, "batch", fake_batch, raising=False)
    monkeypatch.setattr(tillvib, "simulate", fake_simulate, raising=False)
    monkeypatch.setattr(tillvib, "Implement", FakeImplement, raising=False)
    monkeypatch.setattr(tillvib, "Field", FakeField, raising=False)
    # the campaign converts its field at the edge; the double's field is its own
    monkeypatch.setattr(tillvib.montecarlo, "as_field", lambda f, **_: f)
