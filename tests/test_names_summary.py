"""One name per quantity (the renamed names keep working for one release, warning and
giving the new name's value) and the typed Monte-Carlo summary (issue 20, part 3)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy import stats

import tillvib
from tillvib import _core
from tillvib.design.metrics import METRICS, linear_metrics, metric_columns
from tillvib.names import RENAMED_METRICS
from tillvib.report import _plain, build_report
from tillvib.summary import Estimate, FigureSummary, MonteCarloSummary

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")
UNITS = {s.name: s.unit for s in _core.STATISTICS}


@pytest.fixture(scope="module")
def result():
    return tillvib.monte_carlo(ROW, FIELD, 3.0, 4.0, 24, seed=5, tolerance=0.004, progress=False)


@pytest.fixture(scope="module")
def summary(result):
    return result.summary()


# ---------------------------------------------------------------- renamed design metrics


def test_every_renamed_metric_is_gone_from_the_columns_and_its_new_name_is_there():
    for old, new in RENAMED_METRICS.items():
        assert old not in METRICS
        assert new in METRICS or new == "liftoff_fraction"  # a group
    assert metric_columns("liftoff_fraction") == [
        "liftoff_fraction_front",
        "liftoff_fraction_rear",
    ]


@pytest.mark.parametrize("old", sorted(RENAMED_METRICS))
def test_an_old_metric_name_warns_and_gives_the_new_columns(old):
    new = RENAMED_METRICS[old]
    with pytest.warns(DeprecationWarning, match=f"'{old}' is renamed '{new}'"):
        columns = metric_columns(old)
    assert columns == metric_columns(new)


def test_old_column_names_of_a_sweep_warn_and_give_the_new_values():
    with pytest.warns(DeprecationWarning, match="exceedance_probability"):
        table = tillvib.sweep(
            ROW,
            {"h_a": [0.45, 0.5]},
            FIELD,
            3.0,
            metric=["exceedance_probability", "liftoff_share", "liftoff_probability"],
            tolerance=0.004,
        )
    assert table.metrics == [
        "exceedance_fraction",
        "liftoff_fraction_max",
        "liftoff_fraction_front",
        "liftoff_fraction_rear",
    ]
    for old, new in [
        ("exceedance_probability", "exceedance_fraction"),
        ("liftoff_share", "liftoff_fraction_max"),
        ("liftoff_probability_front", "liftoff_fraction_front"),
        ("liftoff_probability_rear", "liftoff_fraction_rear"),
    ]:
        with pytest.warns(DeprecationWarning, match=f"'{new}'"):
            values = table[old]
        assert np.array_equal(values, table[new])
        with pytest.warns(DeprecationWarning):
            assert np.array_equal(table.grid(old), table.grid(new))
    # the values are the linear model's Gaussian answers, derived here independently
    for i, h_a in enumerate([0.45, 0.5]):
        imp = tillvib.design.paths.with_params(ROW, {"h_a": h_a})
        m = linear_metrics(imp, FIELD, 3.0, 0.004)
        sigma = m["rms_depth_deviation"]
        assert table["exceedance_fraction"][i] == pytest.approx(
            2 * stats.norm.sf(0.004 / sigma), rel=1e-9
        )
        assert table["liftoff_fraction_max"][i] == max(
            table["liftoff_fraction_front"][i], table["liftoff_fraction_rear"][i]
        )


def test_old_names_in_linear_metrics_warn_and_give_the_new_values():
    m = linear_metrics(ROW, FIELD, 3.0, 0.004)
    for old, new in RENAMED_METRICS.items():
        if new in METRICS:
            with pytest.warns(DeprecationWarning, match=f"'{new}'"):
                assert m[old] == m[new]
    with pytest.raises(KeyError):
        m["no_such_metric"]


def test_an_old_objective_name_warns():
    with pytest.warns(DeprecationWarning, match="'exceedance_fraction'"):
        s = tillvib.sensitivity(
            ROW, FIELD, 3.0, metric="exceedance_probability", params=["h_a"], tolerance=0.004
        )
    assert s.metric == "exceedance_fraction"
    with pytest.warns(DeprecationWarning, match="'liftoff_fraction_max'"):
        r = tillvib.optimize(
            ROW,
            {"h_a": (0.4, 0.6)},
            FIELD,
            3.0,
            objective="rms_depth_deviation",
            constraints={"max_liftoff_share": 0.5},
            starts=0,
            maxiter=3,
        )
    assert list(r.constraints) == ["liftoff_fraction_max <= 0.5"]


# ---------------------------------------------------------------- the typed summary


def _estimates(obj, where="summary"):
    """Every Estimate reachable from a summary, with where it is."""
    if isinstance(obj, Estimate):
        yield where, obj
    elif dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _estimates(getattr(obj, f.name), f"{where}.{f.name}")
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _estimates(v, f"{where}[{k!r}]")


def test_the_summary_is_typed_and_frozen(summary):
    assert isinstance(summary, MonteCarloSummary)
    with pytest.raises(dataclasses.FrozenInstanceError):
        summary.pooled_rms = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        summary.pooled_rms.estimate = 0.0
    assert summary.control_variates.enabled  # a nonlinear campaign, uniform soil


def test_every_interval_holds_its_estimate(summary):
    found = list(_estimates(summary))
    # pooled RMS, exceedance (2), per-run figures (4 + 2 × 4 rollers), rollers (2 × 2),
    # control variates (3 + 2)
    assert len(found) >= 20
    for where, e in found:
        assert e.low <= e.estimate <= e.high, where
        assert e.stderr >= 0 or math.isnan(e.stderr), where
        assert e.method, where


def test_units_are_the_statistics_own(summary):
    for name in ("mean_depth_deviation", "rms_depth_deviation", "max_abs_depth_deviation"):
        fig = getattr(summary, name)
        assert isinstance(fig, FigureSummary) and fig.unit == UNITS[name] == "m"
    assert summary.pooled_rms.unit == UNITS["rms_depth_deviation"]
    assert summary.exceedance_fraction.unit == UNITS["exceedance_fraction"] == "1"
    assert summary.exceedance.per_run.unit == UNITS["exceedance_fraction"]
    for roller, r in summary.rollers.items():
        assert r.roller == roller
        assert r.liftoff_fraction.unit == UNITS["liftoff_fraction"]
        assert r.figures, roller
        for name, fig in r.figures.items():
            assert fig.unit == UNITS[name], (roller, name)
        assert r.min_roller_force.unit == "N"  # attribute access by figure name
    cv = summary.control_variates
    assert cv.estimates["rms_depth_deviation"].unit == "m"
    assert cv.estimates["exceedance_fraction"].unit == UNITS["exceedance_fraction"]


def test_the_figures_match_an_independent_computation(result, summary):
    t = result.table
    n = result.runs
    ms = np.square(t["rms_depth_deviation"])
    half = stats.t.ppf(0.975, n - 1) * ms.std(ddof=1) / math.sqrt(n)
    assert summary.pooled_rms.estimate == pytest.approx(math.sqrt(ms.mean()), rel=1e-12)
    assert summary.pooled_rms.high == pytest.approx(math.sqrt(ms.mean() + half), rel=1e-10)
    x = t["exceedance_fraction"]
    assert summary.exceedance_fraction.estimate == pytest.approx(x.mean(), rel=1e-12)
    if x.mean() > 0:
        h = stats.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n)
        assert summary.exceedance_fraction.high == pytest.approx(min(1, x.mean() + h), rel=1e-10)
    k = int(np.count_nonzero(t["max_abs_depth_deviation"] > result.tolerance))
    wilson = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert summary.exceedance.runs_exceeding.low == pytest.approx(wilson.low, abs=1e-12)
    assert summary.exceedance.runs_exceeding.high == pytest.approx(wilson.high, abs=1e-12)


def test_to_dict_is_the_json_of_report_json(result, summary):
    d = summary.to_dict()
    report = build_report(result)
    assert report["statistics"] == _plain(d)
    json.dumps(report)  # JSON-ready
    assert d["exceedance"]["exceedance_fraction"] == summary.exceedance_fraction.to_dict()
    rear = summary.rollers["rear"].liftoff_fraction
    assert d["rollers"]["rear"]["liftoff_fraction"] == rear.to_dict()
    assert "probability" not in d["exceedance"]
    assert "liftoff_share" not in d["rollers"]["front"]
    for roller, r in summary.rollers.items():  # the pooled fraction is the per-run mean
        assert d["rollers"][roller]["per_run"]["mean"] == r.liftoff_fraction.estimate


def test_dict_access_warns_and_old_keys_give_the_new_values(summary):
    with pytest.warns(DeprecationWarning, match="reading a summary as a dict is deprecated"):
        exceedance = summary["exceedance"]
    with pytest.warns(DeprecationWarning, match="'probability' is renamed 'exceedance_fraction'"):
        old = exceedance["probability"]
    numbers = {k: v for k, v in summary.exceedance_fraction.to_dict().items()}
    assert old == {k: numbers[k] for k in ("estimate", "low", "high", "stderr")}
    with pytest.warns(DeprecationWarning):
        rollers = summary["rollers"]
    for roller in ("front", "rear"):
        renamed = "'liftoff_share' is renamed 'liftoff_fraction'"
        with pytest.warns(DeprecationWarning, match=renamed):
            old = rollers[roller]["liftoff_share"]
        pooled = summary.rollers[roller].liftoff_fraction
        assert old == {k: getattr(pooled, k) for k in ("estimate", "low", "high", "stderr")}
        # the old layout, exactly: the per-run figure under liftoff_fraction, no units
        per_run = summary.rollers[roller].per_run.to_dict()
        del per_run["unit"]
        assert rollers[roller]["liftoff_fraction"] == per_run
    with pytest.warns(DeprecationWarning):
        assert summary["depth_deviation"]["pooled_rms"]["estimate"] == summary.pooled_rms.estimate
    with pytest.warns(DeprecationWarning), pytest.raises(KeyError):
        summary["exceedance"]["no such key"]
