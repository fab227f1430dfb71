"""Time simulation of an implement over field profiles (docs/model.md §2.5, §2.7).

:func:`simulate` integrates one run and returns its :class:`Trace`; :func:`batch`
integrates many runs on all cores, streaming per-run statistics (no time series kept
except for the runs in ``record``) into a :class:`BatchResult`. Both hand the whole run
list to the Rust engine, which runs it with the GIL released while this thread reports
``progress`` and honours Ctrl-C (``KeyboardInterrupt`` within a second) every 50 ms.
A run's figures depend only on ``(seed, run)``: the same for any thread count, and the
same in :func:`simulate` as in :func:`batch`. The engine's typed results
(``_core.Batch``, ``_core.Trace``) are composed here into :class:`BatchResult` and
:class:`Trace`; the statistics' names and units are the engine's ``STATISTICS``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tillvib import _core
from tillvib import validate as check
from tillvib.campaign import Campaign
from tillvib.errors import invalid, warn_equilibrium
from tillvib.field import FieldLike, as_field
from tillvib.plotting.animation import animate
from tillvib.plotting.simulation import plot_trace
from tillvib.results import Result, Table, Variable, Variables, facts

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from tillvib.field import Field
    from tillvib.implement import Implement

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Per-run statistics (docs/model.md §2.7), defined once in the engine: each has a
#: ``name``, ``unit``, ``per_roller`` (two columns, front, rear) and ``dtype``.
STATISTICS: tuple[_core.Statistic, ...] = _core.STATISTICS
#: Their names, in order (derived from :data:`STATISTICS`).
STAT_KEYS: tuple[str, ...] = tuple(s.name for s in STATISTICS)
#: The per-roller figures among them (arrays of shape (R, 2): front, rear).
ROLLER_KEYS: tuple[str, ...] = tuple(s.name for s in STATISTICS if s.per_roller)
#: The control statistics among them: the exact linear model over the same heights
#: beside a nonlinear run (NaN in a linear run's row, or with ``control=False``).
CONTROL_KEYS: tuple[str, ...] = tuple(s.name for s in STATISTICS if s.name.startswith("control_"))
#: Bytes one run's statistics take in a table (its run index included).
#: The rollers of a per-roller statistic's columns, in order.
ROLLERS: tuple[str, ...] = ("front", "rear")
ROW_BYTES: int = 8 * (1 + sum(2 if s.per_roller else 1 for s in STATISTICS))


def _columns(raw: _core.RunStatistics) -> dict[str, np.ndarray]:
    return {key: raw[key] for key in STAT_KEYS}


def statistics_variables(stats: Mapping[str, np.ndarray], runs: np.ndarray) -> Variables:
    """Per-run statistics as variables over ``run`` (coordinate: ``runs``), the
    per-roller ones over ``run`` and ``roller``, with the units and definitions of
    :data:`STATISTICS`: the table of a :class:`BatchResult` and of a
    :class:`tillvib.MonteCarloResult`."""
    data = {
        s.name: Variable(
            ("run", "roller") if s.per_roller else ("run",), stats[s.name], s.unit, s.description
        )
        for s in STATISTICS
    }
    return Variables(data, {"run": runs, "roller": list(ROLLERS)})


def statistics_table(stats: Mapping[str, np.ndarray]) -> Table:
    """Each per-run statistic's mean, min and max over the runs (or the one run)."""
    rows: list[list[Any]] = []
    for s in STATISTICS:
        column = np.asarray(stats[s.name], dtype=np.float64)
        parts = (
            [(f"{s.name} ({r})", column[..., j]) for j, r in enumerate(ROLLERS)]
            if s.per_roller
            else [(s.name, column)]
        )
        for label, values in parts:
            rows.append([label, np.mean(values), np.min(values), np.max(values), s.unit])
    return Table("statistics", ["statistic", "mean", "min", "max", "unit"], rows)


@dataclass(frozen=True, eq=False)
class Trace(Result):
    """The time series of one run (every ``decimate``-th step) and its statistics.

    Its table (``to_pandas``, ``to_xarray``) has one row per sample, over ``time``;
    ``save``/``load``, ``_repr_html_`` and ``plot`` are :class:`tillvib.results.Result`'s.

    ``q`` holds (φ, γ) in rad (γ = 0 for a parallelogram hitch), ``qd`` their rates,
    ``depth_deviation`` Δh = h_W − h_W* in m, ``roller_force`` (front, rear) in N and
    ``in_contact`` whether each roller carries a positive force. Samples before
    ``warmup`` are included (the start transient); the statistics skip them.

    ``soil`` (shape (N, 3)) holds the soil heights the run read under O, O₁ and W at
    each sample (the rollers' envelopes with ``roller_envelope``), ``surface`` the run's
    soil profile ξ, ``surface_dx`` apart, its sample i at X = ``surface_origin`` +
    i·``surface_dx`` − ``speed``·t relative to the hitch pivot A. With ``implement``,
    ``field`` and ``speed`` the trace says everything needed to draw the run
    (:meth:`pose`, :meth:`animate`).
    """

    t: FloatArray
    """Times of the samples, s (t = n·dt for every ``decimate``-th step n)."""
    q: FloatArray
    """Generalized coordinates (φ, γ) at each sample, rad; shape (samples, 2)."""
    qd: FloatArray
    """Their rates (φ̇, γ̇), rad/s; shape (samples, 2)."""
    depth_deviation: FloatArray
    """Δh = h_W − h_W*, the working body's depth minus its static depth, m."""
    roller_force: FloatArray
    """Soil force on each roller (front, rear), N; shape (samples, 2)."""
    in_contact: npt.NDArray[np.bool_]
    """Whether each roller carries a positive force; shape (samples, 2)."""
    dt: float
    """The time step of the integration, s (the samples are ``decimate``·dt apart)."""
    warmup: float
    """Time not counted in the statistics, s."""
    run: int
    """The run's index in its campaign."""
    seed: int
    """The campaign's seed: the profile is that of (seed, run)."""
    model: str
    """``"nonlinear"`` or ``"linear"``."""
    method: str
    """The integrator of the nonlinear model, ``"rk4"`` or ``"dopri5"``."""
    tolerance: float
    """The depth-deviation band of the exceedance statistics, m."""
    decimate: int
    """Every ``decimate``-th step is recorded."""
    soil: FloatArray = dataclass_field(repr=False)
    surface: FloatArray = dataclass_field(repr=False)
    surface_dx: float = dataclass_field(repr=False)
    surface_origin: float = dataclass_field(repr=False)
    implement: Implement = dataclass_field(repr=False)
    field: Field = dataclass_field(repr=False)
    speed: float = dataclass_field(repr=False)
    _stats: dict[str, Any] = dataclass_field(repr=False)

    @classmethod
    def _from_core(cls, raw: _core.Trace, stats: dict[str, Any], **meta: Any) -> Trace:
        force = raw.roller_force
        return cls(
            t=raw.t,
            q=raw.q,
            qd=raw.qd,
            depth_deviation=raw.depth_deviation,
            roller_force=force,
            in_contact=force > 0.0,
            soil=raw.soil,
            surface=raw.surface,
            surface_dx=raw.surface_dx,
            surface_origin=raw.surface_origin,
            _stats=stats,
            **meta,
        )

    def stats(self) -> dict[str, Any]:
        """The run's statistics after the warm-up, the same keys and the same numbers
        (bit for bit) as its row of a :func:`batch`. Computed by the engine over every
        step, so they do not depend on ``decimate``."""
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._stats.items()}

    def plot(self, path: str | None = None, ax: Axes | None = None) -> Any:  # type: ignore[override]
        """Depth deviation and roller forces against time (see
        :func:`tillvib.plotting.simulation.plot_trace`)."""
        return super().plot(path, ax=ax)

    def _figure(self, path: str | os.PathLike[str] | None, **options: Any) -> Any:
        return plot_trace(self, path=None if path is None else os.fspath(path), **options)

    def variables(self) -> Variables:
        """One row per sample over ``time`` (s): the coordinates and their rates, Δh, the
        roller forces and contact, and the soil heights under O, O₁ and W."""
        time = ("time",)
        data = {
            "q": Variable(("time", "coordinate"), self.q, "rad"),
            "qd": Variable(("time", "coordinate"), self.qd, "rad/s"),
            "depth_deviation": Variable(time, self.depth_deviation, "m"),
            "roller_force": Variable(("time", "roller"), self.roller_force, "N"),
            "in_contact": Variable(("time", "roller"), self.in_contact),
            "soil": Variable(("time", "point"), self.soil, "m"),
        }
        coords = {
            "time": ("time", self.t, {"units": "s"}),
            "coordinate": ["phi", "gamma"],
            "roller": list(ROLLERS),
            "point": ["O", "O1", "W"],
        }
        return Variables(data, coords)

    def provenance(self) -> dict[str, str | int | float]:
        return {
            **super().provenance(),
            **{k: getattr(self, k) for k in ("run", "seed", "model", "method", "dt", "speed")},
        }

    def html_tables(self) -> list[Table]:
        head = [["run", self.run, ""], ["seed", self.seed, ""], ["model", self.model, ""],
                ["method", self.method, ""], ["speed", self.speed, "m/s"],
                ["dt", self.dt, "s"], ["warmup", self.warmup, "s"],
                ["samples", len(self.t), ""]]  # fmt: skip
        stats = {k: np.asarray(v)[None] for k, v in self._stats.items()}
        return [facts("trace", head), statistics_table(stats)]

    def pose(self, i: int) -> _core.Pose:
        """The implement's pose at sample ``i`` (:meth:`tillvib.Implement.pose` of the
        recorded state over the soil the run read then)."""
        i = check.integer("i", i, -len(self.t), len(self.t) - 1)
        return self.implement.pose(self.q[i].tolist(), self.soil[i].tolist())

    def animate(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float = 20.0,
        start: float | None = None,
        duration: float | None = 10.0,
        stride: int | None = None,
        dpi: float = 80.0,
        figsize: tuple[float, float] = (8.0, 6.0),
    ) -> Path:
        """Writes an animation of the run to ``path``: a GIF (``.gif``, through Pillow)
        or an MP4 (``.mp4``, through ffmpeg, which must be on PATH). The implement is
        drawn to scale with the soil passing under it, the rollers coloured by contact,
        and Δh and the roller forces as live gauges. Real time at ``fps`` frames per
        second from ``start`` (default: the end of the warm-up) over ``duration`` s
        (default 10 s, ``None``: to the end); ``stride`` (samples per frame) overrides
        ``fps``. See :mod:`tillvib.plotting.animation`."""

        return animate(
            self,
            path,
            fps=fps,
            start=start,
            duration=duration,
            stride=stride,
            dpi=dpi,
            figsize=figsize,
        )


@dataclass(frozen=True, eq=False)
class BatchResult(Result):
    """Per-run statistics of a campaign, its pooled histogram, spectra and traces.

    Its table (``to_pandas``, ``to_xarray``) is the per-run statistics; it has no plot of
    its own (a recorded run's is ``traces[i].plot()``, a campaign's figure
    :meth:`tillvib.MonteCarloResult.plot`).

    ``stats[key]`` has one row per run of ``runs`` (two columns for the roller
    figures). ``histogram_counts`` pools the counted Δh samples of every run over the
    fixed ``histogram_edges`` (±10·tolerance, tails in the outer bins), so shards merge
    by integer addition. ``spectra`` holds the one-sided PSD of Δh (m²/Hz) of each run
    of ``spectrum_runs`` at ``spectrum_freq``.
    """

    runs: IntArray
    """The run indices, in the order of the rows."""
    stats: dict[str, np.ndarray]
    """Per-run statistics by name (``STAT_KEYS``): one row per run, two columns (front, rear) for
    the roller figures.
    """
    samples_per_run: int
    """Samples counted by the statistics in each run (after the warm-up)."""
    histogram_edges: FloatArray
    """Bin edges of the pooled Δh histogram, m (±10·tolerance in bins of tolerance/100)."""
    histogram_counts: IntArray
    """Counted Δh samples of every run per bin (the outer bins take the tails)."""
    spectrum_freq: FloatArray
    """Frequencies of the spectra, Hz."""
    spectra: FloatArray
    """One-sided Welch PSD of Δh, m²/Hz, one row per run of ``spectrum_runs``."""
    spectrum_runs: IntArray
    """The runs whose spectrum was computed, in the order of the rows of ``spectra``."""
    traces: dict[int, Trace]
    """The recorded runs' traces, by run index."""
    dt: float
    """The time step, s."""
    warmup: float
    """Time not counted in the statistics, s."""
    model: str
    """``"nonlinear"`` or ``"linear"``."""
    method: str
    """The integrator of the nonlinear model, ``"rk4"`` or ``"dopri5"``."""
    tolerance: float
    """The depth-deviation band of the exceedance statistics, m."""

    no_plot = "plot a recorded run (traces[i].plot()) or run monte_carlo for a campaign figure"

    def variables(self) -> Variables:
        """The per-run statistics (:func:`statistics_variables`)."""
        return statistics_variables(self.stats, self.runs)

    def html_tables(self) -> list[Table]:
        head = [["runs", len(self.runs), ""], ["model", self.model, ""],
                ["method", self.method, ""], ["dt", self.dt, "s"],
                ["warmup", self.warmup, "s"], ["tolerance", self.tolerance, "m"],
                ["recorded traces", len(self.traces), ""]]  # fmt: skip
        return [facts("batch", head), statistics_table(self.stats)]


def _prepare(
    implement: Implement,
    field: FieldLike,
    speed: float,
    duration: float,
    threads: int | None,
    **settings: Any,
) -> _core.Simulation:
    """The engine's set-up of the campaign these arguments describe (built once per
    process and campaign, :meth:`tillvib.Campaign.engine`), after every input is checked
    strictly (nothing coerced: see :mod:`tillvib.validate`)."""
    if not isinstance(implement, _core.Implement):
        raise invalid(
            "implement",
            implement,
            "must be a tillvib.Implement (e.g. Implement.preset('row-unit'))",
        )
    campaign = Campaign(implement, field, speed, duration, **settings)
    warn_equilibrium(campaign.implement.equilibrium().warnings, stacklevel=4)
    return campaign.engine(threads)


def _row(stats: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    return {k: (v[i].copy() if v.ndim == 2 else v[i].item()) for k, v in stats.items()}


def simulate(
    implement: Implement,
    field: Field,
    speed: float,
    duration: float,
    dt: float | None = Campaign.dt,
    model: str = Campaign.model,
    method: str = Campaign.method,
    seed: int = Campaign.seed,
    run: int = 0,
    warmup: float | None = Campaign.warmup,
    decimate: int = 1,
    roller_envelope: bool = Campaign.roller_envelope,
    tolerance: float = Campaign.tolerance,
    rtol: float = Campaign.rtol,
    control: bool = Campaign.control,
) -> Trace:
    """Integrates run ``run`` of campaign ``seed`` for ``duration`` s at ``speed`` m/s.

    The profile is ``field`` sampled at dx = speed·dt; the run starts at rest in the
    static equilibrium on the heights under the rollers and the working body at t = 0.
    ``dt`` defaults to 40 steps per period of the fastest mode and 4 samples per
    shortest profile wave (rounded down to 1-2-5); ``warmup`` (part of ``duration``)
    to 5 time constants of the slowest mode. ``model="linear"`` integrates the exact
    discretisation of ``implement.linearize()``; ``method`` ("rk4" or "dopri5", with
    relative tolerance ``rtol``) is the nonlinear integrator. ``control``: a nonlinear
    run also steps the exact linear model over the same heights and keeps its
    statistics (``control_*``, bit for bit those of ``model="linear"`` at the same
    ``dt``; NaN when off or for a linear run). Raises
    :class:`tillvib.IntegrationError` for a step too large (the message gives a safe
    one) or a diverging run.
    """
    seed = check.seed("seed", seed)
    run = check.integer("run", run)
    decimate = check.integer("decimate", decimate, 1)
    sim = _prepare(
        implement,
        field,
        speed,
        duration,
        None,
        dt=dt,
        model=model,
        method=method,
        warmup=warmup,
        tolerance=tolerance,
        roller_envelope=roller_envelope,
        rtol=rtol,
        control=control,
    )
    out = sim.run(seed, run, decimate=decimate, spectrum=False)
    stats = _row(_columns(out.statistics), 0)
    return Trace._from_core(
        out.traces[0],
        stats,
        implement=implement,
        field=as_field(field),
        speed=float(speed),
        dt=sim.dt,
        warmup=sim.warmup,
        run=int(run),
        seed=int(seed),
        model=model,
        method=method,
        tolerance=float(tolerance),
        decimate=int(decimate),
    )


def simd() -> dict[str, Any]:
    """The SIMD instruction set the engine runs on, chosen when it is first used.

    ``{"isa": "avx512" | "avx2" | "baseline", "lanes": runs advanced together,
    "supported": the widest this CPU has}``. The environment variable
    ``TILLVIB_SIMD`` (read once, before the first run) caps the choice; the results
    are bit-identical on every level (``docs/engine.md``).
    """
    return dict(_core.engine_simd())


def batch(
    implement: Implement,
    field: Field,
    speed: float,
    duration: float,
    runs: int | range | Iterable[int],
    seed: int = Campaign.seed,
    model: str = Campaign.model,
    method: str = Campaign.method,
    dt: float | None = Campaign.dt,
    tolerance: float = Campaign.tolerance,
    warmup: float | None = Campaign.warmup,
    record: Iterable[int] = (),
    spectrum_runs: Iterable[int] = (),
    roller_envelope: bool = Campaign.roller_envelope,
    progress: Callable[[int], object] | None = None,
    threads: int | None = None,
    chunk_size: int | None = None,
    decimate: int = 1,
    rtol: float = Campaign.rtol,
    control: bool = Campaign.control,
) -> BatchResult:
    """Integrates runs ``runs`` (a count: 0..runs) of campaign ``seed``, keeping per-run
    statistics, the pooled histogram, the spectra of ``spectrum_runs`` and the traces
    of ``record``. Settings as in :func:`simulate`; ``threads`` (default: all cores)
    changes only the speed, never a result. ``progress(n)`` is called from this thread
    every 50 ms or so with the number of runs finished since its last call (the calls
    add up to the number of runs); an exception it raises stops the batch. Ctrl-C stops
    the engine's threads and raises ``KeyboardInterrupt`` within a second.

    ``chunk_size`` is deprecated and has no effect: the engine runs the whole list at
    once, and progress and Ctrl-C no longer depend on it."""
    idx = check.run_selection("runs", runs)
    seed = check.seed("seed", seed)
    decimate = check.integer("decimate", decimate, 1)
    if progress is not None and not callable(progress):
        raise invalid("progress", progress, "must be a callable progress(n) or None")
    if chunk_size is not None:
        check.integer("chunk_size", chunk_size, 1)
        warnings.warn(
            "tillvib.batch(chunk_size=...) has no effect and will be removed: the engine "
            "runs the whole run list at once and reports progress as runs finish",
            DeprecationWarning,
            stacklevel=2,
        )
    sim = _prepare(
        implement,
        field,
        speed,
        duration,
        threads,
        dt=dt,
        model=model,
        method=method,
        warmup=warmup,
        tolerance=tolerance,
        roller_envelope=roller_envelope,
        rtol=rtol,
        control=control,
    )
    record_set = sorted(set(_listed("record", record)))
    spec_list = _listed("spectrum_runs", spectrum_runs)
    known = set(idx.tolist())
    for name, asked in (("record", record_set), ("spectrum_runs", spec_list)):
        missing = [r for r in asked if r not in known]
        if missing:
            raise invalid(name, missing[:5], "every run listed must be one of `runs`")
    out = sim.batch(
        seed,
        idx.tolist(),
        record=record_set,
        decimate=decimate,
        spectrum_runs=sorted(set(spec_list)),
        progress=progress,
    )
    stats = _columns(out.statistics)
    drawn_field = as_field(field)
    edges = np.asarray(sim.histogram_edges())
    freq = np.asarray(sim.spectrum_frequencies())
    # the engine gives the spectra in run order; they are reported in the order asked
    row_of = {int(r): i for i, r in enumerate(out.spectrum_runs)}
    spectra = out.spectra[[row_of[r] for r in spec_list]].reshape(len(spec_list), freq.size)
    traces = {
        t.run: Trace._from_core(
            t,
            _row(stats, int(np.searchsorted(idx, t.run))),
            implement=implement,
            field=drawn_field,
            speed=float(speed),
            dt=sim.dt,
            warmup=sim.warmup,
            run=t.run,
            seed=seed,
            model=model,
            method=method,
            tolerance=float(tolerance),
            decimate=decimate,
        )
        for t in out.traces
    }
    return BatchResult(
        runs=idx,
        stats=stats,
        samples_per_run=int(sim.counted_samples),
        histogram_edges=edges,
        histogram_counts=out.histogram_counts,
        spectrum_freq=freq,
        spectra=spectra,
        spectrum_runs=np.asarray(spec_list, dtype=np.int64),
        traces=traces,
        dt=sim.dt,
        warmup=sim.warmup,
        model=model,
        method=method,
        tolerance=float(tolerance),
    )


def _listed(name: str, value: Iterable[int]) -> list[int]:
    """Run indices listed in ``record`` or ``spectrum_runs`` (possibly none)."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Iterable, np.ndarray)):
        raise invalid(name, value, "must be a list, range or array of run indices (or empty)")
    items = (
        list(np.asarray(value).ravel().tolist()) if isinstance(value, np.ndarray) else list(value)
    )
    return [check.integer(f"{name}[{i}]", r, 0, check.MAX_INDEX) for i, r in enumerate(items)]
