"""A private test double of the engine API (docs/model.md §4.6) for the Monte-Carlo layer's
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

from tillvib.implement import VarianceSplit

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

    def variance_split(self, speed, field):
        # no carrier, uniform soil: the surface is all of it
        total = self.depth_variance(speed, field)
        return VarianceSplit(total=total, surface=total, vehicle=0.0, soil=0.0)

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


def _linear_series(implement, field, speed, duration, dt, seed, run):
    a, s = _ar(implement, speed, field)
    n = round(duration / dt)
    rng = np.random.default_rng([seed, run])
    e = rng.standard_normal(n) * s
    start = rng.standard_normal() * s / np.sqrt(1 - a * a)
    return lfilter([1.0], [1.0, -a], e, zi=[a * start])[0]  # x_k = a x_(k-1) + e_k


def _force(x):
    return np.stack([300.0 + 3e4 * x, 250.0 - 4e4 * x], axis=1)


def _series(implement, field, speed, duration, dt, model, seed, run):
    x = _linear_series(implement, field, speed, duration, dt, seed, run)
    if model == "nonlinear":
        _, s = _ar(implement, speed, field)
        x = x + 0.3 * x * np.abs(x) / s
    return x, _force(x)


def _controls(implement, field, speed, duration, dt, model, seed, run, tolerance, control):
    """The double's control statistics: its linear AR(1) series beside a nonlinear run."""
    if model != "nonlinear" or not control:
        nan = float("nan")
        return {
            "control_mean_square": nan,
            "control_exceedance_fraction": nan,
            "control_liftoff_fraction": np.full(2, nan),
        }
    x = _linear_series(implement, field, speed, duration, dt, seed, run)
    return {
        "control_mean_square": float(np.mean(x * x)),
        "control_exceedance_fraction": float(np.mean(np.abs(x) > tolerance)),
        "control_liftoff_fraction": (_force(x) <= 0).mean(axis=0),
    }


def control_expectations(implement, field, speed, tolerance):
    """The exact expectations of the double's controls: its AR(1) series is a stationary
    Gaussian sequence of variance s²/(1 − a²)."""
    from scipy.special import erfc, ndtr

    a, s = _ar(implement, speed, field)
    sigma = s / np.sqrt(1 - a * a)
    return SimpleNamespace(
        mean_square=float(sigma**2),
        exceedance_fraction=float(erfc(tolerance / (sigma * np.sqrt(2)))),
        liftoff_fraction=(float(ndtr(-0.01 / sigma)), float(ndtr(-0.00625 / sigma))),
        mean_square_bound=0.0,
        fraction_bound=0.0,
    )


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
    def __init__(self, t, x, force, tolerance, controls):
        self.t, self.depth_deviation, self.roller_force = t, x, np.maximum(force, 0)
        self._force, self._tolerance, self._controls = force, tolerance, controls

    def stats(self):
        return {**_stats(self.depth_deviation, self._force, self._tolerance), **self._controls}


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
    control=True,
):
    dt = _dt(dt)
    x, force = _series(implement, field, speed, duration, dt, model, seed, run)
    controls = _controls(
        implement, field, speed, duration, dt, model, seed, run, tolerance, control
    )
    return FakeTrace(np.arange(x.size) * dt, x, force, tolerance, controls)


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
    control=True,
    rtol=1e-8,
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
        rows.append(
            {
                **_stats(x, force, tolerance),
                **_controls(
                    implement, field, speed, duration, dt, model, seed, r, tolerance, control
                ),
            }
        )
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
    import tillvib.campaign
    import tillvib.montecarlo

    monkeypatch.setattr(tillvib, "batch", fake_batch, raising=False)
    monkeypatch.setattr(tillvib, "simulate", fake_simulate, raising=False)
    monkeypatch.setattr(tillvib, "Implement", FakeImplement, raising=False)
    monkeypatch.setattr(tillvib, "Field", FakeField, raising=False)
    # montecarlo takes them from their own modules, not from the package root
    for name, double in (
        ("batch", fake_batch),
        ("simulate", fake_simulate),
        ("Implement", FakeImplement),
        ("Field", FakeField),
    ):
        monkeypatch.setattr(tillvib.montecarlo, name, double)
    # the campaign converts its field at the edge; the double's field is its own
    monkeypatch.setattr(tillvib.campaign, "as_field", lambda f, **_: f)
    monkeypatch.setattr(
        tillvib.montecarlo.MonteCarloResult,
        "control_expectations",
        lambda self: control_expectations(self.implement, self.field, self.speed, self.tolerance),
    )
