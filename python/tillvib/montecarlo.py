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
import dataclasses
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import _core, runner, step_check
from tillvib import campaign_stats as cs
from tillvib import control_variates as cv
from tillvib import validate as check
from tillvib._core import TillvibError, __version__
from tillvib.campaign import CAMPAIGN_UNITS, MODELS, Campaign
from tillvib.checkpoint import canonical, parameter_hash
from tillvib.display import monte_carlo_tables
from tillvib.errors import located, warn_equilibrium
from tillvib.field import Field
from tillvib.implement import Implement, at_speed
from tillvib.npzfile import check_metadata, refuse
from tillvib.plotting.montecarlo import plot_campaign
from tillvib.results import Result, Table, Variables
from tillvib.runner import SHARD_RETRIES, default_shard_size
from tillvib.simulate import (
    CONTROL_KEYS,
    ROLLER_KEYS,
    ROLLERS,
    ROW_BYTES,
    STAT_KEYS,
    Trace,
    batch,
    simulate,
    statistics_variables,
)  # per-run figures (docs/model.md §2.7)
from tillvib.summary import (
    DELTA_RMS,
    WILSON,
    ControlVariates,
    Estimate,
    Exceedance,
    FigureSummary,
    LinearReference,
    MonteCarloSummary,
    RollerSummary,
    unit_of,
)

__all__ = [
    "MODELS",
    "SHARD_RETRIES",
    "MonteCarloResult",
    "StatisticsTable",
    "default_shard_size",
    "monte_carlo",
]

#: The mean response spectrum averages the spectra of the first min(runs, 256) runs.
SPECTRUM_RUNS = 256
FORMAT = "tillvib.MonteCarloResult/1"
#: The settings every campaign file records (those of the first release); a newer
#: setting is recorded only where it differs from its default, so that the
#: checkpoints and files of earlier campaigns keep matching.
RECORDED = ("speed", "duration", "runs", "seed", "model", "method", "dt", "tolerance", "control")
CAMPAIGN_FIELDS = frozenset(f.name for f in dataclasses.fields(Campaign))


#: "Not given": the campaign's own value (or :class:`Campaign`'s default) applies.
_DEFAULT: Any = object()


def _setting(name: str, value: Any) -> Any:
    """A setting as read back from JSON (lists of levels as tuples)."""
    return tuple(value) if isinstance(value, list) else value


# ---------------------------------------------------------------- the campaign kind


@dataclass(frozen=True)
class StatisticsTable:
    """The kind of :func:`monte_carlo` (a :class:`tillvib.runner.Kind`): each run's
    statistics (docs/model.md §2.7), the pooled histogram of Δh and the spectra of the
    first ``spectrum_runs`` runs, merged by concatenation in run order and integer
    addition."""

    spectrum_runs: int = SPECTRUM_RUNS
    name: str = "monte_carlo"
    row_bytes: int = ROW_BYTES

    def parameters(self, campaign: Campaign) -> dict[str, Any]:
        return campaign_parameters(campaign, self.spectrum_runs)

    def shard(
        self,
        campaign: Campaign,
        start: int,
        stop: int,
        progress: Callable[[int], object] | None,
    ) -> dict[str, np.ndarray]:
        c = campaign
        res = batch(
            c.implement,
            c.field,
            c.speed,
            c.duration,
            range(start, stop),
            seed=c.seed,
            spectrum_runs=list(range(start, min(stop, self.spectrum_runs))),
            progress=progress,
            **run_settings(c),
        )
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
            raise RuntimeError(
                f"batch returned runs {shard['run']} for the range [{start}, {stop})"
            )
        return shard


def run_settings(campaign: Campaign) -> dict[str, Any]:
    """The settings of ``campaign`` that :func:`tillvib.batch` and
    :func:`tillvib.simulate` take: the first release's always, any other where it
    differs from its default."""
    out = {}
    for name in ("model", "method", "dt", "tolerance", "control", "warmup", "roller_envelope"):
        value = getattr(campaign, name)
        if name in RECORDED or value != getattr(Campaign, name):
            out[name] = value
    if campaign.rtol != Campaign.rtol:
        out["rtol"] = campaign.rtol
    return out


def campaign_parameters(campaign: Campaign, spectrum_runs: int = SPECTRUM_RUNS) -> dict[str, Any]:
    """Every parameter that decides a campaign's numbers (what a checkpoint checks):
    the campaign's (:meth:`Campaign.parameters`), those of the first release always and
    any other where it differs from its default, and ``spectrum_runs``."""
    params = campaign.parameters()
    settings = params["campaign"]
    del settings["step_error"]  # decides none of the campaign's runs (tillvib.step_check)
    kept = {
        name: value
        for name, value in settings.items()
        if name in RECORDED or value != canonical({"v": getattr(Campaign, name)})["v"]
    }
    params["campaign"] = {**{k: kept[k] for k in RECORDED}, **kept, "spectrum_runs": spectrum_runs}
    return params


def _merge(shards: list[tuple[int, int, dict[str, np.ndarray]]]) -> dict[str, Any]:
    """Concatenate shards (in run order) and add their histograms (exact, integer)."""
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


def monte_carlo(
    implement: Any,
    field: Any = None,
    speed: float | None = None,
    duration: float | None = None,
    runs: int | None = None,
    seed: Any = _DEFAULT,
    *,
    executor: concurrent.futures.Executor | None = None,
    shard_size: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    progress: bool = True,
    **settings: Any,
) -> MonteCarloResult:
    """Run ``runs`` independent runs (profiles ``(seed, 0) … (seed, runs - 1)``) of the
    implement over the field at ``speed`` (m/s) for ``duration`` (s) each; or the runs
    of a :class:`tillvib.Campaign` given alone (``settings`` then replace its own).

    ``settings``: any setting of :class:`tillvib.Campaign` (``seed``, ``model``,
    ``method``, ``dt``, ``tolerance``, ``control``, ``warmup`` …; its defaults).
    ``executor``: run the shards on any :class:`concurrent.futures.Executor` (e.g.
    ``dask.distributed.Client(...).get_executor()``); ``None`` runs them here, the engine
    using every core. ``shard_size``: runs per shard (default
    :func:`default_shard_size`). ``checkpoint``: a directory where every finished shard
    is stored; calling again with the same arguments resumes. The result does not depend
    on the executor, the shard size or an interruption, bit for bit
    (:mod:`tillvib.runner`).

    ``control``: every nonlinear run also steps the exact linear model over the same
    heights and keeps its statistics (the ``control_*`` columns), and
    :meth:`MonteCarloResult.summary` gives control-variate estimates beside the plain
    ones (docs/montecarlo.md); ``False`` turns this off. A linear campaign has none.
    """
    if seed is not _DEFAULT:  # else the campaign's own, or Campaign's default
        settings["seed"] = seed
    campaign = as_campaign(implement, field, speed, duration, runs, **settings)
    warn_equilibrium(campaign.implement.equilibrium().warnings)
    kind = StatisticsTable(spectrum_runs=SPECTRUM_RUNS)
    out = runner.run(
        campaign,
        kind,
        executor=executor,
        shard_size=shard_size,
        checkpoint=checkpoint,
        progress=progress,
    )
    merged = _merge(out.shards)
    half_step, reason = None, "turned off (step_error=False)"
    if campaign.step_error:
        half_step, reason = _half_step(campaign, merged, out.wall_time, executor, shard_size)
    return MonteCarloResult(
        implement=campaign.implement,
        field=campaign.field,
        parameters=out.parameters,
        wall_time=out.wall_time,
        computed_runs=out.computed_runs,
        half_step=half_step,
        step_error_reason=reason,
        **merged,
    )


def _half_step(
    campaign: Campaign,
    merged: Mapping[str, Any],
    wall_time: float,
    executor: concurrent.futures.Executor | None,
    shard_size: int | None,
) -> tuple[step_check.HalfStep | None, str]:
    """The campaign's first runs again at half its step (:mod:`tillvib.step_check`), on
    the same executor, or why not."""
    check = step_check.half_step_campaign(campaign, merged["dt"], merged["warmup"])
    if isinstance(check, str):
        return None, check
    out = runner.run(
        check,
        StatisticsTable(spectrum_runs=0, name="step check (dt/2)"),
        executor=executor,
        shard_size=shard_size,
        progress=False,
    )
    table = {
        key: np.concatenate([s[key] for _, _, s in out.shards]) for key in step_check.STATISTICS
    }
    return step_check.HalfStep(merged["dt"], table, out.wall_time, wall_time), ""


def as_campaign(
    implement: Any,
    field: Any = None,
    speed: float | None = None,
    duration: float | None = None,
    runs: int | None = None,
    **settings: Any,
) -> Campaign:
    """The :class:`Campaign` of a public function's arguments: ``implement`` a campaign
    (the other arguments, where given, replace its own) or the first of the campaign's
    own arguments (``field``, ``speed``, ``duration`` and ``runs`` then required)."""
    given = {"field": field, "speed": speed, "duration": duration, "runs": runs}
    if isinstance(implement, Campaign):
        changes = {**{k: v for k, v in given.items() if v is not None}, **settings}
        return implement.replace(**changes) if changes else implement
    return Campaign.of(implement, **given, **settings)


# ---------------------------------------------------------------- the result


class MonteCarloResult(Result):
    """The outcome of :func:`monte_carlo`: a per-run table and its statistics.

    ``table`` maps each docs/model.md §2.7 per-run figure (and ``"run"``, the run index) to a
    numpy array in run order; per-roller figures have shape (runs, 2), front then rear.
    """

    #: The units of the campaign's settings (:data:`tillvib.campaign.CAMPAIGN_UNITS`).
    setting_units: Mapping[str, str] = CAMPAIGN_UNITS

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
        half_step: step_check.HalfStep | None = None,
        step_error_reason: str = "not computed",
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
        self.half_step = half_step
        """The campaign's first runs at half the step (:mod:`tillvib.step_check`), or None."""
        self.step_error_reason = step_error_reason
        """Why there is no :attr:`half_step` (when there is none)."""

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

    def html_tables(self) -> list[Table]:
        return monte_carlo_tables(self)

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

    def variables(self) -> Variables:
        """The per-run table as variables over ``run`` (coordinate: the run indices),
        the per-roller statistics over ``run`` and ``roller`` (``"front"``, ``"rear"``),
        with the units and definitions of ``tillvib._core.STATISTICS``: what
        :meth:`to_pandas` (per-roller figures as ``<name>_front``/``_rear`` columns,
        indexed by run) and :meth:`to_xarray` give (:class:`tillvib.results.Tabular`)."""
        return statistics_variables(self.table, self.table["run"])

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

    def summary(self) -> MonteCarloSummary:
        """Each per-run figure's mean with its 95 % Student t interval, std and quantiles;
        the pooled exceedance fraction and the lift-off fractions with intervals (runs
        as the independent units); the analytic linear σ beside the Monte-Carlo RMS; the
        mean response spectrum and the histogram of Δh (numpy arrays). A typed
        :class:`tillvib.summary.MonteCarloSummary`; ``.to_dict()`` is ``report.json``'s
        ``statistics``."""
        t = self.table
        unit = unit_of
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
            rollers[roller] = RollerSummary(
                roller=roller,
                liftoff_fraction=Estimate.fraction(liftoff, unit("liftoff_fraction")),
                runs_with_liftoff=Estimate.of(lifted_runs, WILSON, "1"),
                figures={
                    key: FigureSummary.of(key, t[key][:, j])
                    for key in ROLLER_KEYS
                    if key not in CONTROL_KEYS
                },
            )
        pooled_rms = Estimate.of(rms, DELTA_RMS, unit("rms_depth_deviation"))
        try:
            sigma = self.analytic_sigma()
            same_surfaces = None
            if self.control and self.model != "linear":
                # the linear model stepped beside each run over the same heights: the
                # nonlinearity's share of the RMS, paired (b − a = nonlinear − linear)
                same_surfaces = cs.paired_rms_difference(
                    np.sqrt(t["control_mean_square"]), t["rms_depth_deviation"]
                )
            linear = LinearReference(
                analytic_sigma=sigma,
                pooled_rms=pooled_rms,
                standard_errors_apart=(rms.estimate - sigma) / rms.stderr
                if rms.stderr > 0
                else float("nan"),
                comparable=self.model == "linear",
                split=self.depth_variance_split(),
                same_surfaces=same_surfaces,
            )
        except TillvibError as err:  # the reference is an aside; never lose a campaign to it
            linear = LinearReference(error=str(err))
        controls = self.control_variates(rms, exceed, rollers_plain)
        cv_units = {
            "mean_square": f"{unit('rms_depth_deviation')}²",
            "rms_depth_deviation": unit("rms_depth_deviation"),
            "exceedance_fraction": unit("exceedance_fraction"),
            "liftoff_fraction": unit("liftoff_fraction"),
        }
        summary = MonteCarloSummary(
            tillvib_version=self.version,
            interval=cs.INTERVAL_NAME,
            campaign=self.campaign,
            dt=self.dt,
            warmup=self.warmup,
            samples_per_run=self.samples_per_run,
            mean_depth_deviation=FigureSummary.of(
                "mean_depth_deviation", t["mean_depth_deviation"]
            ),
            rms_depth_deviation=FigureSummary.of("rms_depth_deviation", t["rms_depth_deviation"]),
            max_abs_depth_deviation=FigureSummary.of(
                "max_abs_depth_deviation", t["max_abs_depth_deviation"]
            ),
            pooled_rms=pooled_rms,
            exceedance=Exceedance(
                tolerance=self.tolerance,
                exceedance_fraction=Estimate.fraction(exceed, unit("exceedance_fraction")),
                runs_exceeding=Estimate.of(runs_exceeding, WILSON, "1"),
                per_run=FigureSummary.of("exceedance_fraction", t["exceedance_fraction"]),
            ),
            rollers=rollers,
            linear_reference=linear,
            control_variates=ControlVariates.of(controls, cv_units),
            spectrum_freq=self.spectrum_freq,
            mean_psd=self.mean_spectrum,
            spectrum_runs=int(self.spectra.shape[0]),
            histogram_edges=self.histogram_edges,
            histogram_counts=self.histogram_counts,
            wall_time=self.wall_time,
            throughput=self.throughput,
        )
        return dataclasses.replace(summary, step_error=self.step_error(summary))

    def step_error(self, summary: MonteCarloSummary) -> step_check.StepError:
        """The discretisation error of ``summary``'s headline figures
        (:mod:`tillvib.step_check`): each against its control-variate interval where the
        campaign has one, else its plain one."""
        cvs = summary.control_variates
        headline: dict[str, Estimate] = {
            "rms_depth_deviation": summary.pooled_rms,
            "exceedance_fraction": summary.exceedance_fraction,
        }
        for roller, r in summary.rollers.items():
            headline[f"liftoff_fraction_{roller}"] = r.liftoff_fraction
        if cvs.enabled:
            headline["rms_depth_deviation"] = cvs.estimates["rms_depth_deviation"]
            headline["exceedance_fraction"] = cvs.estimates["exceedance_fraction"]
            for roller, e in cvs.liftoff_fraction.items():
                headline[f"liftoff_fraction_{roller}"] = e
        units = {k: unit_of(k) for k in step_check.STATISTICS}
        return step_check.step_error(
            self.half_step, self.table, headline, units, self.step_error_reason
        )

    def control_expectations(self) -> _core.ControlExpectations:
        """The exact expectations of the runs' control statistics
        (``Simulation.control_expectations()`` of this campaign's set-up, at its dt)."""
        cached = getattr(self, "_expectations", None)
        if cached is None:
            cached = self.spec.replace(dt=self.dt).engine().control_expectations()
            self._expectations = cached
        return cached

    @property
    def spec(self) -> Campaign:
        """The :class:`tillvib.Campaign` this result is of (from its parameters)."""
        c = self.parameters["campaign"]
        names = [n for n in c if n in CAMPAIGN_FIELDS]
        return Campaign(self.implement, self.field, **{n: _setting(n, c[n]) for n in names})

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
        run = check.integer("i", i, 0, self.runs - 1)
        spec = self.spec
        return simulate(
            spec.implement,
            spec.field,
            spec.speed,
            spec.duration,
            seed=spec.seed,
            run=run,
            **run_settings(spec),
        )

    def replay_stats(self, i: int) -> dict[str, Any]:
        """``replay(i).stats()``: equal to :meth:`row` ``(i)``, bit for bit."""
        return dict(self.replay(i).stats())

    def row(self, i: int) -> dict[str, np.ndarray]:
        """Row ``i`` of the table (the statistics of run ``i``)."""
        return {key: self.table[key][i] for key in STAT_KEYS}

    # --- files (the format: :class:`tillvib.results.Result`)
    file_format = FORMAT
    #: Files of tillvib before the checksum (``tillvib.MonteCarloResult/1``) are read.
    _unchecked_files = True

    def saved(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The file's contents: the table, histogram and spectra as arrays, and the JSON
        metadata (tillvib version, every implement, field and campaign parameter, seed,
        dt and warm-up as used)."""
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
        if self.half_step is not None:
            meta["half_step"] = self.half_step.metadata()
        else:
            meta["step_error_reason"] = self.step_error_reason
        arrays: dict[str, Any] = {f"table.{key}": value for key, value in self.table.items()}
        if self.half_step is not None:
            arrays.update(self.half_step.arrays())
        arrays.update(
            histogram_edges=self.histogram_edges,
            histogram_counts=self.histogram_counts,
            spectrum_freq=self.spectrum_freq,
            spectra=self.spectra,
        )
        return meta, arrays

    @classmethod
    def from_saved(
        cls, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], path: Path
    ) -> MonteCarloResult:
        """The campaign a file's metadata and arrays describe, checked against each other."""
        required = ("histogram_edges", "histogram_counts", "spectrum_freq", "spectra")
        absent = [k for k in required if k not in arrays]
        if absent:
            raise refuse(path, f"not a saved MonteCarloResult: it lacks {', '.join(absent)}")

        try:
            params = meta["parameters"]
            runs = int(params["campaign"]["runs"])
            fields = ("samples_per_run", "dt", "warmup", "wall_time", "computed_runs")
            missing = [k for k in (*fields, "tillvib_version") if k not in meta]
        except (ValueError, KeyError, TypeError, AttributeError) as err:
            raise refuse(
                path, f"its metadata is not a campaign's ({type(err).__name__}: {err})"
            ) from None
        if missing:
            raise refuse(path, f"its metadata lacks {', '.join(missing)}")
        try:
            half_step = step_check.HalfStep.from_saved(meta.get("half_step"), arrays)
        except (ValueError, KeyError, TypeError) as err:
            raise refuse(path, f"its half-step check is not readable ({err})") from None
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
            raise refuse(path, f"its table lacks the column(s) {', '.join(absent)}")
        check_metadata(path, meta, table, MODELS)
        short = [k for k, v in table.items() if v.ndim == 0 or v.shape[0] != runs]
        if short:
            raise refuse(
                path,
                f"the metadata says {runs} runs, but the column(s) {', '.join(short)} disagree",
            )
        if not np.array_equal(table["run"], np.arange(runs)):
            raise refuse(path, f"its run column is not 0..{runs - 1}")
        if arrays["histogram_counts"].size != arrays["histogram_edges"].size - 1:
            raise refuse(path, "its histogram counts do not match its bin edges")
        try:
            implement = at_speed(
                Implement.from_dict(params["implement"]),
                float(params["campaign"]["speed"]),
            )
            field = Field.from_dict(params["field"])
        except TillvibError as err:
            raise located(err, path, None) from None
        except (KeyError, TypeError) as err:
            raise refuse(path, f"its metadata has no valid implement and field ({err})") from None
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
            half_step=half_step,
            step_error_reason=str(meta.get("step_error_reason", "not computed")),
        )

    # --- plots
    def _figure(self, path: str | os.PathLike[str] | None, **options: Any) -> Any:
        """The campaign figure (:func:`tillvib.plotting.montecarlo.plot_campaign`)."""
        return plot_campaign(self, path, **options)
