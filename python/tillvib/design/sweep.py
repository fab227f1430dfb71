"""Parameter sweeps: a full grid over any implement parameters named by their docs/model.md
§2.6 path (and the travel ``speed``), each grid point evaluated by the design metrics
of :mod:`tillvib.design.metrics` (analytic, linear model) or by a Monte-Carlo campaign
of the engine (nonlinear), in a process pool. An invalid grid point (no equilibrium, a
roller lifted at equilibrium, a parameter out of range) is a table row with NaN metrics
and the reason, not an error.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib import _core
from tillvib import validate as check
from tillvib._core import ParameterError, TillvibError, __version__
from tillvib.campaign import CAMPAIGN_UNITS, Campaign
from tillvib.checkpoint import canonical, parameter_hash
from tillvib.design.metrics import METRICS, linear_metrics, metric_columns
from tillvib.design.montecarlo import (
    MONTECARLO_METRICS,
    PAIRED_METRICS,
    PAIRED_SUFFIXES,
    montecarlo_point,
    paired_columns,
)
from tillvib.display import sweep_tables
from tillvib.errors import invalid, unknown
from tillvib.field import FieldLike, as_field
from tillvib.implement import Implement
from tillvib.names import column_name
from tillvib.paths import get_param, parameter_unit, with_params
from tillvib.plotting.design import plot_sweep
from tillvib.results import Result, Table, Variable, Variables

__all__ = ["SweepTable", "sweep"]

Metric = str | Sequence[str] | Callable[[Implement, Any, float], float | Mapping[str, float]]
DEFAULT_METRICS = (
    "rms_depth_deviation",
    "exceedance_fraction",
    "liftoff_fraction_max",
    "natural_frequency",
    "load_share",
)


class SweepTable(Result):
    """The result of :func:`sweep`: one row per grid point, columns as numpy arrays.

    ``table["l_ab"]``, ``table["rms_depth_deviation"]``, ``table["valid"]`` (bool),
    ``table["reason"]`` (why a point is invalid, "" if valid); :meth:`grid` reshapes a
    column to the grid (axes in the order of ``params``)."""

    def __init__(
        self,
        columns: dict[str, npt.NDArray[Any]],
        params: list[str],
        axes: dict[str, npt.NDArray[np.float64]],
        metrics: list[str],
        method: str,
        provenance: Mapping[str, str | int | float] | None = None,
    ) -> None:
        self.columns = columns
        """Every column by name: the swept parameters, the metrics, ``valid`` and ``reason``."""
        self.params = params
        """The swept parameter paths, in the order of the grid's axes."""
        self.axes = axes
        """Each swept parameter's values."""
        self.metrics = metrics
        """The metric columns."""
        self.method = method
        """How the metrics were computed: ``"linear"`` or ``"montecarlo"``."""
        self._provenance = dict(provenance or {})

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape: one axis per swept parameter."""
        return tuple(len(self.axes[p]) for p in self.params)

    def __len__(self) -> int:
        return len(self.columns["valid"])

    def __getitem__(self, name: str) -> npt.NDArray[Any]:
        name = column_name(name, self.columns)
        if name not in self.columns:
            raise ParameterError(
                f"no column {name!r} in the sweep table; columns: {', '.join(self.columns)}"
            )
        return self.columns[name]

    def keys(self) -> list[str]:
        """The column names."""
        return list(self.columns)

    def grid(self, name: str) -> npt.NDArray[Any]:
        """A column as an array of the grid's shape."""
        return self[name].reshape(self.shape)

    def best(self, metric: str | None = None) -> dict[str, Any]:
        """The valid row with the smallest value of ``metric`` (the first metric by
        default), as a dict."""
        name = metric or self.metrics[0]
        values = np.where(self["valid"], self[name], np.inf)
        if not np.isfinite(values).any():
            raise ParameterError(f"no valid grid point has a finite {name!r}")
        i = int(np.argmin(values))
        return {k: v[i].item() if hasattr(v[i], "item") else v[i] for k, v in self.columns.items()}

    def units(self) -> dict[str, str]:
        """Each column's unit: a parameter's from its path
        (:func:`tillvib.design.paths.parameter_unit`; ``speed`` in m/s), a metric's and
        its interval's from :data:`tillvib.design.metrics.METRICS`; ``""`` where there
        is none (``valid``, ``reason``, ``runs``, a callable metric's columns)."""
        out: dict[str, str] = {}
        for name in self.columns:
            if name in self.params:
                out[name] = CAMPAIGN_UNITS["speed"] if name == "speed" else parameter_unit(name)
                continue
            base = name.removesuffix("_ci_low").removesuffix("_ci_high")
            out[name] = METRICS.get(base, "") if base in self.metrics else ""
        return out

    def provenance(self) -> dict[str, str | int | float]:
        """Where the table comes from, as flat attributes (strings and numbers): the
        tillvib version, the method, the swept paths and metrics, and what :func:`sweep`
        was given (speed, tolerance, the implement's and the field's parameters as JSON
        with their SHA-256, the Monte-Carlo options)."""
        return {
            "tillvib_version": __version__,
            "method": self.method,
            "params": json.dumps(self.params),
            "metrics": json.dumps(self.metrics),
            **self._provenance,
        }

    def html_tables(self) -> list[Table]:
        return sweep_tables(self)

    def saved_fields(self) -> dict[str, Any]:
        return {
            "columns": self.columns,
            "params": self.params,
            "axes": self.axes,
            "metrics": self.metrics,
            "method": self.method,
            "provenance": self._provenance,
        }

    def variables(self) -> Variables:
        """The table as variables, one row per grid point, the columns and their values
        unchanged, each with its unit (:meth:`units`): what :meth:`to_pandas` gives
        (:class:`tillvib.results.Tabular`)."""
        units = self.units()
        data = {n: Variable(("point",), v, units[n]) for n, v in self.columns.items()}
        return Variables(data)

    def grid_variables(self) -> Variables:
        """The table on the grid, what :meth:`to_xarray` gives: one dimension per swept
        parameter (in the order of ``params``, its values the coordinate), every other
        column a variable of the grid's shape (:meth:`grid`) with its unit."""
        units = self.units()
        coords = {p: (p, self.axes[p], {"units": units[p]}) for p in self.params}
        data = {
            name: Variable(tuple(self.params), self.grid(name), units[name])
            for name in self.columns
            if name not in self.params
        }
        return Variables(data, coords)

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Writes the table as CSV (reasons quoted), numbers at full precision (a float
        reads back to the same bits)."""
        import csv

        with open(path, "w", newline="") as f:
            out = csv.writer(f)
            out.writerow(self.columns)
            for i in range(len(self)):
                out.writerow([_fmt(v[i], exact=True) for v in self.columns.values()])

    def to_text(self, columns: Sequence[str] | None = None) -> str:
        """A plain-text table for the terminal."""
        names = list(columns or [*self.params, *self.metrics, "reason"])
        rows = [[_fmt(self[n][i]) for n in names] for i in range(len(self))]
        for r in rows:  # long reasons are cut: the full text is in the column
            r[:] = [c if len(c) <= 90 else c[:89] + "…" for c in r]
        widths = [max([len(n), *(len(r[j]) for r in rows)]) for j, n in enumerate(names)]

        def line(cells: list[str]) -> str:
            return "  ".join(
                c.ljust(w) if n == "reason" else c.rjust(w)
                for c, w, n in zip(cells, widths, names, strict=True)
            ).rstrip()

        return "\n".join([line(names), *(line(r) for r in rows)])

    def plot(  # type: ignore[override]  # the metric first, as before the protocol
        self, metric: str | None = None, path: str | os.PathLike[str] | None = None
    ) -> Any:
        """Line plot (one parameter, or lines per value of the others) or heat map (two
        parameters); see :func:`tillvib.plotting.design.plot_sweep`."""
        return super().plot(path, metric=metric)

    def _figure(self, path: str | os.PathLike[str] | None, **options: Any) -> Any:
        return plot_sweep(self, path=path, **options)

    def __repr__(self) -> str:
        valid = int(np.count_nonzero(self["valid"]))
        return (
            f"SweepTable({len(self)} points over {self.params}, {valid} valid, "
            f"method={self.method!r}, metrics={self.metrics})"
        )


def _fmt(v: Any, exact: bool = False) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if exact else f"{float(v):.6g}"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    return str(v)


def _axes(
    params: Mapping[str, Sequence[float]], implement: Implement
) -> dict[str, npt.NDArray[np.float64]]:
    if not params:
        raise invalid("params", params, "is empty: give {'path': [values, ...], ...}")
    axes: dict[str, npt.NDArray[np.float64]] = {}
    for path, values in params.items():
        if path != "speed":
            get_param(implement, path)  # a bad path fails here, naming it
        arr = check.numbers(f"params.{path}", values).ravel()
        if arr.size == 0:
            raise invalid(f"params.{path}", values, "give at least one value")
        axes[path] = arr
    return axes


def _pool_map(fn: Callable[[Any], Any], tasks: list[Any], workers: int) -> list[Any]:
    """``[fn(t) for t in tasks]`` on a pool of ``workers`` processes, in chunks of at
    most :data:`MAX_CHUNK` tasks. On an exception here (Ctrl-C's ``KeyboardInterrupt``
    above all) the queued chunks are cancelled and only the running ones finish (a few
    milliseconds each), so the pool is gone when the exception leaves this call."""
    from concurrent.futures import ProcessPoolExecutor

    chunk = max(1, min(MAX_CHUNK, len(tasks) // (4 * workers)))
    # the platform's start method (fork on Linux); with spawn (macOS, Windows) the
    # calling script needs the usual `if __name__ == "__main__":` guard
    pool = ProcessPoolExecutor(
        max_workers=workers, initializer=_watch_parent, initargs=(os.getpid(),)
    )
    try:
        return list(pool.map(fn, tasks, chunksize=chunk))
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)


#: How often a sweep's worker checks that the process that started it still lives, s.
PARENT_POLL_S = 0.5


def _watch_parent(parent: int) -> None:
    """In each worker of a sweep's pool: ends the worker when the process that started
    it is gone (killed with SIGKILL, so it could not shut the pool down), instead of
    leaving it idle for good. A daemon thread polls the parent's pid every
    :data:`PARENT_POLL_S` s."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=watch, name="tillvib-parent-watch", daemon=True).start()


#: Most grid points a worker takes at once: small enough that a chunk in progress ends
#: within tens of milliseconds when the sweep is cancelled.
MAX_CHUNK = 64


def _analytic_point(
    task: tuple[dict[str, Any], type[Implement], dict[str, float], Any, float, float, Any],
) -> tuple[dict[str, float], str]:
    """One grid point: (metrics, reason); reason is "" if the point is valid."""
    base, cls, values, field, speed, tolerance, metric = task
    values = dict(values)
    speed = values.pop("speed", speed)
    try:
        implement = with_params(cls.from_dict(base), values)
        if callable(metric):
            result = metric(implement, field, speed)
            if isinstance(result, Mapping):
                return {str(k): float(v) for k, v in result.items()}, ""
            return {"metric": float(result)}, ""
        return linear_metrics(implement, field, speed, tolerance), ""
    except TillvibError as err:
        return {}, f"{type(err).__name__}: {err}"


def sweep(
    implement: Implement,
    params: Mapping[str, Sequence[float]],
    field: FieldLike,
    speed: float,
    metric: Metric = DEFAULT_METRICS,
    method: str = "analytic",
    tolerance: float = Campaign.tolerance,
    workers: int | None = None,
    **montecarlo: Any,
) -> SweepTable:
    """Evaluates ``metric`` on the full grid of ``params`` (paths → values, in order;
    the pseudo-path ``"speed"`` sweeps the travel speed, m/s).

    ``field``: a :class:`tillvib.Field`, an ISO 8608 class letter or a table, as
    :func:`tillvib.field.as_field` takes it.
    ``metric``: column names of :data:`tillvib.design.metrics.METRICS` (or the groups
    ``"natural_frequency"`` …), or a picklable callable ``(implement, field, speed) ->
    float | dict``. ``method="analytic"`` uses the linear model (Gaussian statistics,
    see :mod:`tillvib.design.metrics`); ``"montecarlo"`` runs a campaign of
    :func:`tillvib.monte_carlo` at each point (keyword arguments ``runs``, ``duration``
    and optionally ``seed``, ``model``, ``dt``, ``executor``, ``shard_size``; see
    :mod:`tillvib.design.montecarlo`), adding ``<metric>_ci_low``/``_ci_high`` columns
    (95 % intervals); every point runs the same (seed, run) indices, and each point's
    difference from the first valid point (``reference`` column) gets its own paired
    interval (``<metric>_diff``, ``_diff_ci_low``, ``_diff_ci_high``,
    ``_diff_width_ratio``). ``workers``: processes for the analytic
    method (default: one per core for grids of 64 points or more, else serial; a
    point costs a few milliseconds)."""
    check.implement("implement", implement)
    axes = _axes(check.mapping("params", params), implement)
    names = list(axes)
    check.choice("method", method, ("analytic", "montecarlo"))
    if montecarlo and method != "montecarlo":
        raise unknown(sorted(montecarlo)[0], ["the keyword arguments of method='analytic'"])
    speed = check.number("speed", speed, positive=True)
    tolerance = check.number("tolerance", tolerance, positive=True)
    workers = check.threads("workers", workers)
    field = as_field(field)  # one surface for every grid point; a bad field fails here
    columns_wanted = None if callable(metric) else metric_columns(metric)
    points_count = math.prod(len(axes[n]) for n in names)
    # each point keeps its parameters, metrics and reason (about a kilobyte)
    _core.check_memory(
        "params", f"a grid of {points_count} points", 1024.0 * points_count, "the sweep grid"
    )
    grid = list(itertools.product(*(axes[n] for n in names)))
    points = [dict(zip(names, map(float, p), strict=True)) for p in grid]
    tables: list[Mapping[str, npt.NDArray[Any]] | None] = []  # Monte-Carlo: per-run tables
    if method == "montecarlo":
        if callable(metric):
            raise ParameterError("method='montecarlo' takes metric names, not a callable")
        if metric is DEFAULT_METRICS:
            columns_wanted = [c for c in metric_columns(metric) if c in MONTECARLO_METRICS]
        missing = [c for c in columns_wanted or [] if c not in MONTECARLO_METRICS]
        if missing:
            raise ParameterError(
                f"metric(s) {missing} are not estimated by method='montecarlo'; it gives "
                f"{', '.join(MONTECARLO_METRICS)}"
            )
        # every point runs the same (seed, run) indices: common random numbers
        outcomes = [
            montecarlo_point(implement, values, field, float(speed), tolerance, montecarlo)
            for values in points
        ]
        results = [(metrics, reason) for metrics, reason, _ in outcomes]
        tables = [table for _, _, table in outcomes]
    else:
        base = implement.to_dict()
        tasks = [
            (base, type(implement), values, field, float(speed), tolerance, metric)
            for values in points
        ]
        if workers is None:
            workers = min(os.cpu_count() or 1, 8) if len(tasks) >= 64 else 1
        if workers > 1:
            results = _pool_map(_analytic_point, tasks, workers)
        else:
            results = [_analytic_point(t) for t in tasks]
    found = [k for r, _ in results for k in r]
    metric_names = columns_wanted or list(dict.fromkeys(found))
    paired: dict[str, npt.NDArray[Any]] = {}
    if method == "montecarlo":
        # each metric with its confidence interval, its paired difference from the
        # reference point with that difference's interval, and the runs
        with_diff = [m for m in metric_names if m in PAIRED_METRICS]
        paired, _ = paired_columns(tables, tolerance, with_diff)
        metric_names = [
            c
            for m in metric_names
            for c in (
                m,
                f"{m}_ci_low",
                f"{m}_ci_high",
                *(f"{m}{sfx}" for sfx in PAIRED_SUFFIXES),
            )
            if c == m or c in found or c in paired
        ] + ["runs"]
    columns: dict[str, npt.NDArray[Any]] = {
        n: np.array([p[n] for p in points], dtype=float) for n in names
    }
    for m in metric_names:
        if m in paired:
            columns[m] = paired[m]
        else:
            columns[m] = np.array([r.get(m, math.nan) for r, _ in results], dtype=float)
    if "reference" in paired:
        columns["reference"] = paired["reference"]
    columns["valid"] = np.array([not reason for _, reason in results], dtype=bool)
    columns["reason"] = np.array([reason for _, reason in results], dtype=object)
    implement_params, field_params = canonical(implement.to_dict()), canonical(field.to_dict())
    provenance: dict[str, str | int | float] = {
        "speed": float(speed),
        "tolerance": float(tolerance),
        "implement": json.dumps(implement_params, sort_keys=True),
        "implement_sha256": parameter_hash(implement_params),
        "field": json.dumps(field_params, sort_keys=True),
        "field_sha256": parameter_hash(field_params),
    }
    if method == "montecarlo":  # the executor decides nothing of the numbers
        options = {k: v for k, v in montecarlo.items() if k != "executor"}
        provenance["montecarlo"] = json.dumps(canonical(options), sort_keys=True)
    return SweepTable(columns, names, axes, metric_names, method, provenance)
