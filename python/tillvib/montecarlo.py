"""Monte-Carlo campaigns: many runs over random fields, with honest statistics.

Implements the "over many runs" outputs of docs/model.md §2.7 on top of the batch engine
(``tillvib.batch``): the runs of a campaign are split into shards (ranges of run
indices), run locally or on any :class:`concurrent.futures.Executor` (a
``dask.distributed`` client's ``get_executor()`` included), optionally checkpointed
shard by shard (:mod:`tillvib.checkpoint`), and merged by concatenation in run order
(the per-run table, the spectra) and integer addition (the histogram). Every run's
profile is keyed on (seed, run), so the merged result is bit-identical whatever the
shard size, the executor or the number of workers. Statistics: :mod:`tillvib.campaign_stats`.
"""

from __future__ import annotations

import concurrent.futures
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import TillvibError, __version__, _core
from tillvib import campaign_stats as cs
from tillvib import control_variates as cv
from tillvib import validate as check
from tillvib.checkpoint import (
    Checkpoint,
    atomic_write,
    canonical,
    missing_ranges,
    parameter_hash,
)
from tillvib.errors import invalid, located, warn_equilibrium
from tillvib.export import require
from tillvib.field import as_field
from tillvib.implement import at_speed
from tillvib.npzfile import NpzError, read_npz
from tillvib.simulate import (
    CONTROL_KEYS,
    ROLLER_KEYS,
    ROW_BYTES,
    STAT_KEYS,
    STATISTICS,
    BatchResult,
    Trace,
)  # per-run figures (docs/model.md §2.7)

ROLLERS = ("front", "rear")
#: The mean response spectrum averages the spectra of the first min(runs, 256) runs.
SPECTRUM_RUNS = 256
#: How often a shard whose future fails in the executor (not in the model) is run again.
SHARD_RETRIES = 3
MODELS = ("nonlinear", "linear")
METHOD = "rk4"
FORMAT = "tillvib.MonteCarloResult/1"
#: The units of a campaign's settings, as displays and exports label them.
CAMPAIGN_UNITS: dict[str, str] = {
    "speed": "m/s",
    "duration": "s",
    "dt": "s",
    "warmup": "s",
    "tolerance": "m",
}


# ---------------------------------------------------------------- validation


def default_shard_size(runs: int) -> int:
    """Shards of 64 runs, or ~1 % of the campaign if that is larger (at most 10 000):
    small enough for a progress bar and little lost work on interruption, large enough
    that the per-shard overhead (setup, pickling, one file) is negligible."""
    return max(1, min(runs, max(64, min(10_000, math.ceil(runs / 100)))))


# ---------------------------------------------------------------- shards


@dataclass(frozen=True)
class _ShardTask:
    """Everything a worker needs to run one shard (picklable: Dask ships it)."""

    implement: Any
    field: Any
    speed: float
    duration: float
    seed: int
    model: str
    dt: float | None
    tolerance: float
    control: bool = True

    def batch(
        self, start: int, stop: int, progress: Callable[[int], None] | None = None
    ) -> BatchResult:
        import tillvib

        spectrum_runs = list(range(start, min(stop, SPECTRUM_RUNS)))
        return tillvib.batch(
            self.implement,
            self.field,
            self.speed,
            self.duration,
            range(start, stop),
            seed=self.seed,
            model=self.model,
            method=METHOD,
            dt=self.dt,
            tolerance=self.tolerance,
            spectrum_runs=spectrum_runs,
            progress=progress,
            control=self.control,
        )


def _run_shard(
    task: _ShardTask, start: int, stop: int, progress: Callable[[int], None] | None = None
) -> dict[str, np.ndarray]:
    """Run runs [start, stop) and return the shard as plain numpy arrays."""
    res = task.batch(start, stop, progress)
    shard: dict[str, np.ndarray] = {"run": np.asarray(res.runs, dtype=np.int64)}
    for key in STAT_KEYS:
        shard[key] = np.asarray(res.stats[key])
    spectra = np.asarray(res.spectra, dtype=np.float64)
    freq = np.asarray(res.spectrum_freq, dtype=np.float64)
    if spectra.size == 0:
        spectra = np.zeros((0, freq.size))
    shard.update(
        samples_per_run=np.asarray(res.samples_per_run, dtype=np.int64),
        histogram_edges=np.asarray(res.histogram_edges, dtype=np.float64),
        histogram_counts=np.asarray(res.histogram_counts, dtype=np.int64),
        spectrum_freq=freq,
        spectra=spectra,
        dt=np.asarray(res.dt, dtype=np.float64),
        warmup=np.asarray(res.warmup, dtype=np.float64),
    )
    expected = np.arange(start, stop, dtype=np.int64)
    if not np.array_equal(shard["run"], expected):
        raise RuntimeError(f"batch returned runs {shard['run']} for the range [{start}, {stop})")
    return shard


def _merge(shards: list[tuple[int, int, dict[str, np.ndarray]]], runs: int) -> dict[str, Any]:
    """Concatenate shards in run order and add their histograms (exact, integer)."""
    shards = sorted(shards, key=lambda s: s[0])
    cursor = 0
    for start, stop, _ in shards:
        if start != cursor:
            raise RuntimeError(f"shards do not tile the runs: a gap or overlap at run {cursor}")
        cursor = stop
    if cursor != runs:
        raise RuntimeError(f"shards end at run {cursor}, the campaign has {runs} runs")
    first = shards[0][2]
    for _, _, s in shards[1:]:
        for key in ("samples_per_run", "dt", "warmup", "histogram_edges"):
            if not np.array_equal(s[key], first[key]):
                raise RuntimeError(f"shards disagree on {key}: {s[key]} vs {first[key]}")
    table = {key: np.concatenate([s[key] for _, _, s in shards]) for key in ("run", *STAT_KEYS)}
    counts = first["histogram_counts"].copy()
    for _, _, s in shards[1:]:
        counts += s["histogram_counts"]
    with_spectra = [s for _, _, s in shards if s["spectra"].shape[0] > 0]
    freq = with_spectra[0]["spectrum_freq"] if with_spectra else np.zeros(0)
    spectra = (
        np.concatenate([s["spectra"] for s in with_spectra]) if with_spectra else np.zeros((0, 0))
    )
    return {
        "table": table,
        "samples_per_run": int(first["samples_per_run"]),
        "histogram_edges": first["histogram_edges"],
        "histogram_counts": counts,
        "spectrum_freq": freq,
        "spectra": spectra,
        "dt": float(first["dt"]),
        "warmup": float(first["warmup"]),
    }


def _progress_bar(total: int, initial: int, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    show = bool(enabled) and sys.stderr.isatty()
    return tqdm(
        total=total,
        initial=initial,
        unit="run",
        desc="monte_carlo",
        disable=not show,
        dynamic_ncols=True,
        smoothing=0.05,
    )


# ---------------------------------------------------------------- the campaign


def campaign_parameters(
    implement: Any,
    field: Any,
    speed: float,
    duration: float,
    runs: int,
    seed: int,
    model: str,
    dt: float | None,
    tolerance: float,
    control: bool = True,
) -> dict[str, Any]:
    """Every parameter that decides a campaign's numbers (what a checkpoint checks)."""
    return canonical(
        {
            "implement": implement.to_dict(),
            "field": field.to_dict(),
            "campaign": {
                "speed": speed,
                "duration": duration,
                "runs": runs,
                "seed": seed,
                "model": model,
                "method": METHOD,
                "dt": dt,
                "tolerance": tolerance,
                "control": control,
                "spectrum_runs": SPECTRUM_RUNS,
            },
        }
    )


def monte_carlo(
    implement: Any,
    field: Any,
    speed: float,
    duration: float,
    runs: int,
    seed: int = 0,
    model: str = "nonlinear",
    dt: float | None = None,
    tolerance: float = 0.02,
    executor: concurrent.futures.Executor | None = None,
    shard_size: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    progress: bool = True,
    control: bool = True,
) -> MonteCarloResult:
    """Run ``runs`` independent runs (profiles ``(seed, 0) … (seed, runs - 1)``) of the
    implement over the field at ``speed`` (m/s) for ``duration`` (s) each.

    ``executor``: run the shards on any :class:`concurrent.futures.Executor` (e.g.
    ``dask.distributed.Client(...).get_executor()``); ``None`` runs them here, the engine
    using every core. ``shard_size``: runs per shard (default
    :func:`default_shard_size`). ``checkpoint``: a directory where every finished shard
    is stored; calling again with the same arguments resumes. The result does not depend
    on the executor, the shard size or an interruption, bit for bit.

    ``control``: every nonlinear run also steps the exact linear model over the same
    heights and keeps its statistics (the ``control_*`` columns), and
    :meth:`MonteCarloResult.summary` gives control-variate estimates beside the plain
    ones (docs/montecarlo.md); ``False`` turns this off. A linear campaign has none.
    """
    field = as_field(field)
    if not callable(getattr(implement, "equilibrium", None)):
        raise invalid(
            "implement",
            implement,
            "must be a tillvib.Implement (e.g. Implement.preset('row-unit'))",
        )
    runs = check.integer("runs", runs, 1, check.MAX_INDEX)
    seed = check.seed("seed", seed)
    speed = check.number("speed", speed, positive=True)
    implement = at_speed(implement, speed)
    warn_equilibrium(implement.equilibrium().warnings)
    duration = check.number("duration", duration, positive=True)
    tolerance = check.number("tolerance", tolerance, positive=True)
    dt = None if dt is None else check.number("dt", dt, positive=True)
    model = check.choice("model", model, MODELS)
    progress = check.flag("progress", progress)
    control = check.flag("control", control)
    # the shards' tables and their merged copy, before a single run is made
    _core.check_memory("runs", runs, 2.0 * runs * ROW_BYTES, "the campaign's per-run table")
    shard_size = (
        default_shard_size(runs)
        if shard_size is None
        else check.integer("shard_size", shard_size, 1, check.MAX_INDEX)
    )
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise invalid(
            "executor",
            executor,
            "has no submit(): give a concurrent.futures.Executor, e.g. "
            "dask.distributed.Client(...).get_executor(), or None",
        )
    if not callable(getattr(implement, "to_dict", None)):
        raise invalid(
            "implement",
            implement,
            "must be a tillvib.Implement (e.g. Implement.preset('row-unit'))",
        )
    if checkpoint is not None:
        check.path("checkpoint", checkpoint)
    parameters = campaign_parameters(
        implement, field, speed, duration, runs, seed, model, dt, tolerance, control
    )
    task = _ShardTask(implement, field, speed, duration, seed, model, dt, tolerance, control)

    store = Checkpoint(checkpoint, parameters) if checkpoint is not None else None
    try:
        shards: list[tuple[int, int, dict[str, np.ndarray]]] = []
        if store is not None:
            shards = store.load_finished(runs)
        resumed = sum(stop - start for start, stop, _ in shards)
        todo = missing_ranges(runs, [(a, b) for a, b, _ in shards], shard_size)

        def finish(start: int, stop: int, shard: dict[str, np.ndarray]) -> None:
            if store is not None:
                store.write(start, stop, shard)
            shards.append((start, stop, shard))

        began = time.perf_counter()
        with _progress_bar(runs, resumed, progress) as bar:
            if executor is None:
                for start, stop in todo:
                    finish(start, stop, _run_shard(task, start, stop, bar.update))
            else:
                # a shard whose future fails in the executor's machinery (a lost worker,
                # a broken connection) is run again, up to SHARD_RETRIES times: it gives
                # the same bits wherever it runs. A model error (TillvibError) is raised.
                # Every shard that finished is kept (and checkpointed) before an error
                # of another is raised, whatever order the futures completed in.
                pending = {executor.submit(_run_shard, task, a, b): (a, b, 0) for a, b in todo}
                try:
                    while pending:
                        done, _ = concurrent.futures.wait(
                            pending, return_when=concurrent.futures.FIRST_COMPLETED
                        )
                        failure: BaseException | None = None
                        for future in sorted(done, key=lambda f: pending[f][0]):
                            start, stop, tries = pending.pop(future)
                            try:
                                shard = future.result()
                            except TillvibError as err:
                                failure = failure or err
                                continue
                            except Exception as err:
                                if tries >= SHARD_RETRIES:
                                    failure = failure or err
                                    continue
                                again = executor.submit(_run_shard, task, start, stop)
                                pending[again] = (start, stop, tries + 1)
                                continue
                            except BaseException as err:  # KeyboardInterrupt in a worker
                                failure = failure or err
                                continue
                            finish(start, stop, shard)
                            bar.update(stop - start)
                        if failure is not None:
                            raise failure
                finally:
                    for future in pending:
                        future.cancel()
        wall_time = time.perf_counter() - began
    finally:
        if store is not None:
            store.close()  # the directory is free for the next campaign
    merged = _merge(shards, runs)
    return MonteCarloResult(
        implement=implement,
        field=field,
        parameters=parameters,
        wall_time=wall_time,
        computed_runs=runs - resumed,
        **merged,
    )


# ---------------------------------------------------------------- the result


class MonteCarloResult:
    """The outcome of :func:`monte_carlo`: a per-run table and its statistics.

    ``table`` maps each docs/model.md §2.7 per-run figure (and ``"run"``, the run index) to a
    numpy array in run order; per-roller figures have shape (runs, 2), front then rear.
    """

    def __init__(
        self,
        *,
        implement: Any,
        field: Any,
        parameters: Mapping[str, Any],
        table: Mapping[str, np.ndarray],
        samples_per_run: int,
        histogram_edges: np.ndarray,
        histogram_counts: np.ndarray,
        spectrum_freq: np.ndarray,
        spectra: np.ndarray,
        dt: float,
        warmup: float,
        wall_time: float = float("nan"),
        computed_runs: int = 0,
        version: str = __version__,
    ):
        self.implement = implement
        """The implement of the campaign (an :class:`tillvib.Implement`)."""
        self.field = field
        """The field of the campaign (a :class:`tillvib.Field`)."""
        self.parameters = canonical(parameters)
        """Every parameter that decides the numbers: ``implement`` and ``field`` (their ``to_dict``
        forms) and ``campaign`` (speed, duration, runs, seed, model, method, dt, tolerance,
        spectrum runs).
        """
        self.table = dict(table)
        """The per-run table: ``"run"`` and each docs/model.md §2.7 figure, in run order;
        per-roller figures have shape (runs, 2).
        """
        self.samples_per_run = int(samples_per_run)
        """Samples counted by the statistics in each run (after the warm-up)."""
        self.histogram_edges = np.asarray(histogram_edges)
        """Bin edges of the pooled Δh histogram, m."""
        self.histogram_counts = np.asarray(histogram_counts)
        """Counted Δh samples of every run per bin."""
        self.spectrum_freq = np.asarray(spectrum_freq)
        """Frequencies of the spectra, Hz."""
        self.spectra = np.asarray(spectra)
        """One-sided Welch PSD of Δh, m²/Hz, of the first runs (up to ``SPECTRUM_RUNS``)."""
        self.dt = float(dt)
        """The time step, s."""
        self.warmup = float(warmup)
        """Time not counted in the statistics, s."""
        self.wall_time = float(wall_time)
        """Wall time of the call that computed it, s (NaN if unknown)."""
        self.computed_runs = int(computed_runs)
        """Runs this call computed (the others were resumed from a checkpoint)."""
        self.version = version
        """The tillvib version that computed it."""

    # --- campaign parameters
    @property
    def campaign(self) -> dict[str, Any]:
        """The campaign's settings: speed, duration, runs, seed, model, method, dt, tolerance."""
        return dict(self.parameters["campaign"])

    @property
    def runs(self) -> int:
        """Number of runs."""
        return int(self.parameters["campaign"]["runs"])

    @property
    def seed(self) -> int:
        """The campaign's seed: run i rolls over the profile of (seed, i)."""
        return int(self.parameters["campaign"]["seed"])

    @property
    def speed(self) -> float:
        """Travel speed, m/s."""
        return float(self.parameters["campaign"]["speed"])

    @property
    def duration(self) -> float:
        """Simulated time of each run, warm-up included, s."""
        return float(self.parameters["campaign"]["duration"])

    @property
    def model(self) -> str:
        """``"nonlinear"`` or ``"linear"``."""
        return str(self.parameters["campaign"]["model"])

    @property
    def tolerance(self) -> float:
        """The depth-deviation band of the exceedance statistics, m."""
        return float(self.parameters["campaign"]["tolerance"])

    @property
    def control(self) -> bool:
        """Whether the runs kept control statistics (a nonlinear campaign with
        ``control=True``; a file saved before controls existed has none)."""
        return bool(self.parameters["campaign"].get("control", False)) and self.model != "linear"

    @property
    def steps_per_run(self) -> int:
        """Integration steps of one run, warm-up included (what throughput counts)."""
        return round(self.duration / self.dt)

    @property
    def throughput(self) -> float:
        """Run-steps per second of wall time over the runs this call computed."""
        if not self.wall_time > 0:
            return float("nan")
        return self.computed_runs * self.steps_per_run / self.wall_time

    def __repr__(self) -> str:
        rms = cs.rms_interval(self.table["rms_depth_deviation"])
        return (
            f"MonteCarloResult(runs={self.runs}, model={self.model!r}, speed={self.speed:g} m/s, "
            f"rms_depth_deviation={rms.estimate:.4g} m [{rms.low:.4g}, {rms.high:.4g}])"
        )

    def _repr_html_(self) -> str:
        from tillvib.display import monte_carlo_html

        return monte_carlo_html(self)

    # --- the table
    def __getitem__(self, name: str) -> np.ndarray:
        return self.table[name]

    def provenance(self) -> dict[str, str | int | float]:
        """Where the numbers come from, as flat attributes (strings and numbers, what
        pandas' ``attrs``, xarray and netCDF keep): the format and tillvib version, every
        campaign setting (``dt`` and ``warmup`` as used), the implement's and the field's
        parameters as JSON with their SHA-256 (:func:`tillvib.checkpoint.parameter_hash`,
        as a checkpoint's manifest has it for the whole campaign), and the settings'
        units as JSON (:data:`CAMPAIGN_UNITS`)."""
        c = self.parameters["campaign"]
        implement, field = self.parameters["implement"], self.parameters["field"]
        return {
            "format": FORMAT,
            "tillvib_version": self.version,
            "runs": self.runs,
            "seed": self.seed,
            "model": self.model,
            "method": str(c["method"]),
            "speed": self.speed,
            "duration": self.duration,
            "tolerance": self.tolerance,
            "dt": self.dt,
            "warmup": self.warmup,
            "samples_per_run": self.samples_per_run,
            "spectrum_runs": int(c["spectrum_runs"]),
            "implement": json.dumps(implement, sort_keys=True),
            "implement_sha256": parameter_hash(implement),
            "field": json.dumps(field, sort_keys=True),
            "field_sha256": parameter_hash(field),
            "parameters_sha256": parameter_hash(self.parameters),
            "setting_units": json.dumps(CAMPAIGN_UNITS, sort_keys=True),
        }

    def to_pandas(self) -> Any:
        """The per-run table as a :class:`pandas.DataFrame` indexed by run (per-roller
        figures as ``<name>_front`` and ``<name>_rear`` columns), the values and dtypes
        of :attr:`table` unchanged. ``attrs["units"]`` maps each column to its unit
        (``tillvib._core.STATISTICS``), ``attrs["descriptions"]`` to its definition, and
        the other attrs are :meth:`provenance`. Needs pandas (``tillvib[pandas]``)."""
        pd = require("pandas", "MonteCarloResult.to_pandas()", "pandas")
        columns: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        descriptions: dict[str, str] = {}
        for s in STATISTICS:
            col = self.table[s.name]
            names = [f"{s.name}_{r}" for r in ROLLERS] if col.ndim == 2 else [s.name]
            for j, name in enumerate(names):
                columns[name] = col[:, j] if col.ndim == 2 else col
                units[name], descriptions[name] = s.unit, s.description
        frame = pd.DataFrame(columns, index=pd.Index(self.table["run"], name="run"))
        frame.attrs.update(self.provenance(), units=units, descriptions=descriptions)
        return frame

    def to_xarray(self) -> Any:
        """The per-run table as an :class:`xarray.Dataset` over the dimension ``run``
        (coordinate: the run indices), the per-roller statistics over ``run`` and
        ``roller`` (``"front"``, ``"rear"``); each variable's ``attrs`` hold its
        ``units`` and ``description`` (``tillvib._core.STATISTICS``), the Dataset's
        :meth:`provenance`. The values and dtypes of :attr:`table` are unchanged. Needs
        xarray (``tillvib[xarray]``)."""
        xr = require("xarray", "MonteCarloResult.to_xarray()", "xarray")
        data_vars = {
            s.name: (
                ("run", "roller") if s.per_roller else ("run",),
                self.table[s.name],
                {"units": s.unit, "description": s.description},
            )
            for s in STATISTICS
        }
        coords = {"run": self.table["run"], "roller": list(ROLLERS)}
        return xr.Dataset(data_vars, coords=coords, attrs=self.provenance())

    @property
    def mean_spectrum(self) -> np.ndarray:
        """Mean one-sided PSD of Δh (m²/Hz) over the first min(runs, 256) runs."""
        if self.spectra.shape[0] == 0:
            return np.zeros(self.spectrum_freq.size)
        mean: np.ndarray = self.spectra.mean(axis=0)
        return mean

    # --- statistics
    def depth_variance_split(self) -> dict[str, float]:
        """The linear model's depth variance split by source, m²
        (:meth:`tillvib.Implement.variance_split`, docs/model.md §2.11 and §3.8): the
        surface with A held fixed, the carrier's addition (0 without a carrier) and the
        soil variability's part (0 for uniform soil), with their shares of the total."""
        split = self.implement.variance_split(self.speed, self.field)
        return {
            "surface_variance": split.surface,
            "vehicle_variance": split.vehicle,
            "soil_variance": split.soil,
            "surface_share": split.surface_share,
            "vehicle_share": split.vehicle_share,
            "soil_share": split.soil_share,
        }

    def analytic_sigma(self) -> float:
        """σ of Δh of the linear model (docs/model.md §2.4), ``implement.depth_variance``."""
        return math.sqrt(float(self.implement.depth_variance(self.speed, self.field)))

    def summary(self) -> dict[str, Any]:
        """Each per-run figure's mean with its 95 % Student t interval, std and quantiles;
        the pooled exceedance probability and the lift-off shares with intervals (runs
        as the independent units); the analytic linear σ beside the Monte-Carlo RMS; the
        mean response spectrum and the histogram of Δh (numpy arrays)."""
        t = self.table
        rms = cs.rms_interval(t["rms_depth_deviation"])
        runs_exceeding = cs.share_interval(
            int(np.count_nonzero(t["max_abs_depth_deviation"] > self.tolerance)), self.runs
        )
        exceed = cs.fraction_with_bound(t["exceedance_fraction"], runs_exceeding)
        rollers = {}
        rollers_plain: list[cs.Interval] = []
        for j, roller in enumerate(ROLLERS):
            lifted_runs = cs.share_interval(
                int(np.count_nonzero(t["liftoff_fraction"][:, j] > 0)), self.runs
            )
            liftoff = cs.fraction_with_bound(t["liftoff_fraction"][:, j], lifted_runs)
            rollers_plain.append(liftoff)
            rollers[roller] = {
                "liftoff_share": liftoff.to_dict(),
                "runs_with_liftoff": lifted_runs.to_dict(),
                **{
                    key: cs.figure_summary(t[key][:, j])
                    for key in ROLLER_KEYS
                    if key not in CONTROL_KEYS
                },
            }
        try:
            sigma = self.analytic_sigma()
            linear: dict[str, Any] = {
                "analytic_sigma": sigma,
                "monte_carlo_rms": rms.estimate,
                "ci_low": rms.low,
                "ci_high": rms.high,
                "stderr": rms.stderr,
                "standard_errors_apart": (rms.estimate - sigma) / rms.stderr
                if rms.stderr > 0
                else float("nan"),
                "comparable": self.model == "linear",
                **self.depth_variance_split(),
            }
        except TillvibError as err:  # the reference is an aside; never lose a campaign to it
            linear = {"error": str(err)}
        controls = self.control_variates(rms, exceed, rollers_plain)
        return {
            "tillvib_version": self.version,
            "interval": cs.INTERVAL_NAME,
            "campaign": self.campaign,
            "dt": self.dt,
            "warmup": self.warmup,
            "samples_per_run": self.samples_per_run,
            "depth_deviation": {
                "mean": cs.figure_summary(t["mean_depth_deviation"]),
                "rms": cs.figure_summary(t["rms_depth_deviation"]),
                "max_abs": cs.figure_summary(t["max_abs_depth_deviation"]),
                "pooled_rms": rms.to_dict(),
            },
            "exceedance": {
                "tolerance": self.tolerance,
                "probability": exceed.to_dict(),
                "runs_exceeding": runs_exceeding.to_dict(),
                "per_run": cs.figure_summary(t["exceedance_fraction"]),
            },
            "rollers": rollers,
            "linear_reference": linear,
            "control_variates": controls,
            "spectrum": {
                "freq": self.spectrum_freq,
                "mean_psd": self.mean_spectrum,
                "runs": int(self.spectra.shape[0]),
            },
            "histogram": {"edges": self.histogram_edges, "counts": self.histogram_counts},
            "wall_time": self.wall_time,
            "throughput": self.throughput,
        }

    def control_expectations(self) -> _core.ControlExpectations:
        """The exact expectations of the runs' control statistics
        (``Simulation.control_expectations()`` of this campaign's set-up, at its dt)."""
        cached = getattr(self, "_expectations", None)
        if cached is None:
            sim = _core.Simulation(
                self.implement,
                self.field,
                self.speed,
                self.duration,
                dt=self.dt,
                model=self.model,
                method=str(self.parameters["campaign"]["method"]),
                tolerance=self.tolerance,
            )
            cached = sim.control_expectations()
            self._expectations = cached
        return cached

    def control_variates(
        self, rms: cs.Interval, exceed: cs.Interval, liftoff: list[cs.Interval]
    ) -> dict[str, Any]:
        """The control-variate estimates of the summary (:mod:`tillvib.control_variates`)
        beside the plain ``rms``, ``exceed`` and ``liftoff`` intervals; or why there are
        none (``enabled`` False and a ``reason``)."""
        if self.model == "linear":
            return {
                "enabled": False,
                "reason": "a linear campaign has no control: its statistics are the controls'",
            }
        if not self.control:
            return {"enabled": False, "reason": "the campaign ran with control=False"}
        try:
            e = self.control_expectations()
        except TillvibError as err:
            return {"enabled": False, "reason": str(err)}
        t = self.table
        ms = cv.estimate(
            np.square(t["rms_depth_deviation"]),
            t["control_mean_square"],
            e.mean_square,
            e.mean_square_bound,
        )
        exc = cv.clipped(
            cv.estimate(
                t["exceedance_fraction"],
                t["control_exceedance_fraction"],
                e.exceedance_fraction,
                e.fraction_bound,
                plain=exceed,
            )
        )
        lift = {
            roller: cv.clipped(
                cv.estimate(
                    t["liftoff_fraction"][:, j],
                    t["control_liftoff_fraction"][:, j],
                    e.liftoff_fraction[j],
                    e.fraction_bound,
                    plain=liftoff[j],
                )
            ).to_dict()
            for j, roller in enumerate(ROLLERS)
        }
        return {
            "enabled": True,
            "estimator": cv.ESTIMATOR_NAME,
            "expectations": {
                "mean_square": e.mean_square,
                "exceedance_fraction": e.exceedance_fraction,
                "liftoff_fraction": list(e.liftoff_fraction),
                "mean_square_bound": e.mean_square_bound,
                "fraction_bound": e.fraction_bound,
                # NaN bounds: the expectations' accuracy is not known, and the intervals
                # take them as exact
                "bounds_known": bool(
                    math.isfinite(e.mean_square_bound) and math.isfinite(e.fraction_bound)
                ),
            },
            "mean_square": ms.to_dict(),
            "rms_depth_deviation": cv.rms(ms, rms),
            "exceedance_fraction": exc.to_dict(),
            "liftoff_fraction": lift,
        }

    # --- replay
    def replay(self, i: int) -> Trace:
        """The full :class:`Trace` of run ``i`` (``tillvib.simulate``), whose
        ``stats()`` equal row ``i`` of the table exactly."""
        import tillvib

        run = check.integer("i", i, 0, self.runs - 1)
        c = self.parameters["campaign"]
        return tillvib.simulate(
            self.implement,
            self.field,
            self.speed,
            self.duration,
            dt=c["dt"],
            model=self.model,
            method=c["method"],
            seed=self.seed,
            run=run,
            tolerance=self.tolerance,
            control=self.control,
        )

    def replay_stats(self, i: int) -> dict[str, Any]:
        """``replay(i).stats()``: equal to :meth:`row` ``(i)``, bit for bit."""
        return dict(self.replay(i).stats())

    def row(self, i: int) -> dict[str, np.ndarray]:
        """Row ``i`` of the table (the statistics of run ``i``)."""
        return {key: self.table[key][i] for key in STAT_KEYS}

    # --- files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write one NPZ file: the table, histogram and spectra as arrays, and a JSON
        ``metadata`` entry (tillvib version, every implement, field and campaign
        parameter, seed, dt and warm-up as used). :meth:`load` reads it back exactly."""
        path = Path(path)
        meta = {
            "format": FORMAT,
            "tillvib_version": self.version,
            "parameters": self.parameters,
            "samples_per_run": self.samples_per_run,
            "dt": self.dt,
            "warmup": self.warmup,
            "wall_time": self.wall_time,
            "computed_runs": self.computed_runs,
        }
        arrays: dict[str, Any] = {f"table.{key}": value for key, value in self.table.items()}
        arrays.update(
            histogram_edges=self.histogram_edges,
            histogram_counts=self.histogram_counts,
            spectrum_freq=self.spectrum_freq,
            spectra=self.spectra,
            metadata=np.array(json.dumps(meta, sort_keys=True)),
        )
        # written beside and then renamed, so a crash never destroys an earlier file
        atomic_write(Path(path), lambda fh: np.savez_compressed(fh, **arrays))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MonteCarloResult:
        """Read a file written by :meth:`save`."""
        import tillvib

        required = ("metadata", "histogram_edges", "histogram_counts", "spectrum_freq", "spectra")
        arrays = read_npz(path, required, "a saved MonteCarloResult")

        def bad(problem: str) -> NpzError:
            err = NpzError(f"{path}: {problem}")
            err.path = os.fspath(path)
            err.parameter = "path"
            return err

        try:
            meta = json.loads(str(arrays.pop("metadata")))
            if meta.get("format") != FORMAT:
                raise bad(f"unknown format {meta.get('format')!r}, expected {FORMAT}")
            params = meta["parameters"]
            runs = int(params["campaign"]["runs"])
            fields = ("samples_per_run", "dt", "warmup", "wall_time", "computed_runs")
            missing = [k for k in (*fields, "tillvib_version") if k not in meta]
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            raise bad(f"its metadata is not a campaign's ({type(err).__name__}: {err})") from None
        if missing:
            raise bad(f"its metadata lacks {', '.join(missing)}")
        table = {
            key.removeprefix("table."): value
            for key, value in arrays.items()
            if key.startswith("table.")
        }
        # a file saved before the engine kept control statistics: none, as control=False
        for key in CONTROL_KEYS:
            if key not in table and "run" in table:
                shape = (table["run"].shape[0], 2) if key in ROLLER_KEYS else table["run"].shape
                table[key] = np.full(shape, np.nan)
        absent = [k for k in ("run", *STAT_KEYS) if k not in table]
        if absent:
            raise bad(f"its table lacks the column(s) {', '.join(absent)}")
        short = [k for k, v in table.items() if v.ndim == 0 or v.shape[0] != runs]
        if short:
            raise bad(
                f"the metadata says {runs} runs, but the column(s) {', '.join(short)} disagree"
            )
        if not np.array_equal(table["run"], np.arange(runs)):
            raise bad(f"its run column is not 0..{runs - 1}")
        if arrays["histogram_counts"].size != arrays["histogram_edges"].size - 1:
            raise bad("its histogram counts do not match its bin edges")
        try:
            implement = at_speed(
                tillvib.Implement.from_dict(params["implement"]),
                float(params["campaign"]["speed"]),
            )
            field = tillvib.Field.from_dict(params["field"])
        except TillvibError as err:
            raise located(err, path, None) from None
        except (KeyError, TypeError) as err:
            raise bad(f"its metadata has no valid implement and field ({err})") from None
        return cls(
            implement=implement,
            field=field,
            parameters=params,
            table=table,
            samples_per_run=meta["samples_per_run"],
            histogram_edges=arrays["histogram_edges"],
            histogram_counts=arrays["histogram_counts"],
            spectrum_freq=arrays["spectrum_freq"],
            spectra=arrays["spectra"],
            dt=meta["dt"],
            warmup=meta["warmup"],
            wall_time=meta["wall_time"],
            computed_runs=meta["computed_runs"],
            version=meta["tillvib_version"],
        )

    # --- plots
    def plot(self, path: str | os.PathLike[str] | None = None) -> Any:
        """The campaign figure (:func:`tillvib.plotting.montecarlo.plot_campaign`)."""
        from tillvib.plotting.montecarlo import plot_campaign

        return plot_campaign(self, path)
