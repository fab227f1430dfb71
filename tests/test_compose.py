"""Every feature composes with every other (issue 20): the base of the hitch (A fixed,
or carried by the tractor) × the soil (uniform, varying under the working body, and
under the rollers too) × the working body's soil force (constant, or the D497 law that
follows the speed) × the model (exact linear, nonlinear RK4, nonlinear Dormand–Prince)
× the estimator (plain, control variates, importance-sampled tails, a paired
comparison) × how it is run (replayed run by run, interrupted and resumed from its
checkpoint, on a Dask cluster). No cell is refused; each gives the bits it gives when
run plainly, here, in one go.

Where a combination has no meaning the campaign says why instead of a figure: a linear
campaign keeps no control statistics (its own statistics are the controls'), which its
summary states. Beside the grid, the numbers: linear campaigns against the analytic σ,
each system's control expectations against the mean of its controls over many runs,
and importance sampling of the linear model against the exact Gaussian probability.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tillvib as tv
from tillvib.tails import tail_campaign

BASES = ("fixed", "carrier")
SOILS = ("uniform", "tool", "rollers")
FORCES = ("constant", "d497")
MODELS = (("linear", "rk4"), ("nonlinear", "rk4"), ("nonlinear", "dopri5"))
ESTIMATORS = ("plain", "control", "tails", "paired")
RUNS_AS = ("replay", "resume", "dask")

SPEED = 12 / 3.6
#: A soil force on the opener that follows the speed and the depth (docs/model.md §2.12).
OPENER = {
    "a": 20.0,
    "b": 3.0,
    "c": 0.3,
    "texture_factor": 1.0,
    "width": 1.0,
    "per_depth": True,
    "vertical_ratio": 1.4,
}


def implement(base: str, force: str) -> tv.Implement:
    params = tv.Implement.preset("row-unit").to_dict()
    if force == "d497":
        params.update(p_x=50.0, p_z=80.0, soil_force=dict(OPENER))
    if base == "carrier":
        params["carrier"] = {"preset": "row-crop-tractor"}
    return tv.Implement.from_dict(params)


def field(soil: str) -> tv.Field:
    spec = {
        "uniform": None,
        "tool": tv.SoilVariability(0.3, 5.0),
        "rollers": tv.SoilVariability(0.3, 5.0, rollers=True),
    }[soil]
    return tv.Field.iso8608("C").with_soil(spec)


def campaign(base: str, soil: str, force: str, model: str, method: str, **kw: Any) -> tv.Campaign:
    settings: dict[str, Any] = dict(runs=6, seed=11, duration=4.0, model=model, method=method)
    settings.update(kw)
    return tv.Campaign(implement(base, force), field(soil), SPEED, **settings)


def same_table(a: Any, b: Any) -> None:
    assert sorted(a.table) == sorted(b.table)
    for key in a.table:
        np.testing.assert_array_equal(a.table[key], b.table[key], err_msg=key)


def same_figures(a: Any, b: Any) -> bool:
    """Equal figure for figure, NaN equal to NaN; a wall time may differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = (set(a) | set(b)) - {"wall_time", "throughput"}
        return all(k in a and k in b and same_figures(a[k], b[k]) for k in keys)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_figures(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


@pytest.fixture(scope="module")
def dask_executor() -> Any:
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    )
    client = distributed.Client(cluster)
    yield client.get_executor()
    client.close()
    cluster.close()


CELLS = list(itertools.product(BASES, SOILS, FORCES, MODELS, ESTIMATORS, RUNS_AS))


def _id(cell: tuple[Any, ...]) -> str:
    base, soil, force, (model, method), estimator, run_as = cell
    return f"{base}-{soil}-{force}-{model}-{method}-{estimator}-{run_as}"


@pytest.mark.parametrize("cell", CELLS, ids=[_id(c) for c in CELLS])
def test_every_combination_runs(cell: tuple[Any, ...], tmp_path: Path, dask_executor: Any) -> None:
    base, soil, force, (model, method), estimator, run_as = cell
    # a run outlasts its warm-up: the tractor's slowest mode sets 6.5 s of it, and the
    # tails' weights need 20 time constants (26 s)
    duration = 4.0 if base == "fixed" else (30.0 if estimator == "tails" else 8.0)
    c = campaign(
        base, soil, force, model, method, control=estimator == "control", duration=duration
    )
    executor = dask_executor if run_as == "dask" else None
    checkpoint = tmp_path / "ckpt" if run_as == "resume" else None

    if estimator == "tails":
        kw = dict(thresholds=[0.004, 0.006], progress=False)
        plain = tail_campaign(c, **kw)
        if run_as == "replay":
            # the tails' runs are the engine's: the same bits on another thread count
            again = tail_campaign(c, threads=1, **kw)
        else:
            again = tail_campaign(c, executor=executor, checkpoint=checkpoint, shard_size=2, **kw)
            if checkpoint is not None:
                _drop_half(checkpoint)
                again = tail_campaign(c, checkpoint=checkpoint, shard_size=2, **kw)
        assert same_figures(plain.to_dict(), again.to_dict())
        for point in plain.points:
            assert math.isfinite(point.exceedance.estimate)
        return

    if estimator == "paired":
        other = c.replace(tolerance=0.01)
        plain = tv.compare(c, other)
        if run_as == "replay":
            for side in (plain.a, plain.b):
                stats = side.replay(3).stats()
                for key, value in side.row(3).items():
                    np.testing.assert_array_equal(stats[key], value, err_msg=key)
            return
        again = tv.compare(c, other, executor=executor, checkpoint=checkpoint, shard_size=2)
        if checkpoint is not None:
            _drop_half(checkpoint)
            again = tv.compare(c, other, checkpoint=checkpoint, shard_size=2)
        same_table(plain.a, again.a)
        same_table(plain.b, again.b)
        assert same_figures(plain.to_dict(), again.to_dict())
        return

    plain = tv.monte_carlo(c, progress=False)
    if estimator == "control":
        controls = plain.summary().to_dict()["control_variates"]
        if model == "linear":
            # no meaning: a linear campaign's statistics are the controls' themselves
            assert not controls["enabled"] and "linear" in controls["reason"]
        else:
            assert controls["enabled"], controls.get("reason")
            assert math.isfinite(controls["rms_depth_deviation"]["estimate"])
    if run_as == "replay":
        for i in (0, c.runs - 1):
            stats = plain.replay(i).stats()
            for key, value in plain.row(i).items():
                np.testing.assert_array_equal(stats[key], value, err_msg=f"run {i} {key}")
        return
    again = tv.monte_carlo(
        c, executor=executor, checkpoint=checkpoint, shard_size=2, progress=False
    )
    if checkpoint is not None:
        _drop_half(checkpoint)
        again = tv.monte_carlo(c, checkpoint=checkpoint, shard_size=2, progress=False)
    same_table(plain, again)


def _drop_half(checkpoint: Path) -> None:
    """Lose every other finished shard of a checkpoint, as an interrupted campaign has."""
    shards = sorted(p for p in checkpoint.rglob("shard-*.npz"))
    assert shards, f"no shards in {checkpoint}"
    for p in shards[::2]:
        p.unlink()


SYSTEMS = list(itertools.product(BASES, SOILS, FORCES))


@pytest.mark.parametrize(("base", "soil", "force"), SYSTEMS)
def test_linear_campaigns_agree_with_the_analytic_sigma(base: str, soil: str, force: str) -> None:
    c = campaign(base, soil, force, "linear", "rk4", runs=160, duration=20.0, dt=1e-3)
    r = tv.monte_carlo(c, progress=False)
    pooled = r.summary().pooled_rms
    sigma = r.analytic_sigma()
    assert abs(pooled.estimate - sigma) <= 3.0 * pooled.stderr, (pooled, sigma)


@pytest.mark.parametrize(("base", "soil", "force"), SYSTEMS)
def test_control_expectations_agree_with_the_controls_over_many_runs(
    base: str, soil: str, force: str
) -> None:
    # a tolerance of about 1.5 σ: its exceedance is common enough to be measured here
    c = campaign(base, soil, force, "nonlinear", "rk4", runs=160, duration=12.0, tolerance=0.003)
    r = tv.monte_carlo(c, progress=False)
    e = r.control_expectations()
    t = r.table
    checks = [
        ("mean square", t["control_mean_square"], e.mean_square),
        ("exceedance", t["control_exceedance_fraction"], e.exceedance_fraction),
        ("front lift-off", t["control_liftoff_fraction"][:, 0], e.liftoff_fraction[0]),
        ("rear lift-off", t["control_liftoff_fraction"][:, 1], e.liftoff_fraction[1]),
    ]
    for name, values, expected in checks:
        x = np.asarray(values, dtype=float)
        se = x.std(ddof=1) / math.sqrt(x.size)
        assert abs(x.mean() - expected) <= 3.0 * se + 1e-15, (name, x.mean(), expected, se)


@pytest.mark.parametrize("base", BASES)
def test_importance_sampling_of_the_linear_model_covers_the_gaussian_probability(
    base: str,
) -> None:
    # the weights need 20 time constants of warm-up: 26 s on the tractor
    duration = 20.0 if base == "fixed" else 40.0
    c = campaign(base, "uniform", "constant", "linear", "rk4", runs=400, duration=duration)
    r = tail_campaign(c, probabilities=[1e-4], progress=False)
    (point,) = r.points
    assert point.exceedance.contains(point.linear_exact), point


def test_the_grid_is_complete() -> None:
    assert len(CELLS) == 2 * 3 * 2 * 3 * 4 * 3
