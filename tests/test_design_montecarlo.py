"""The Monte-Carlo method of the sweep (issue 7): for the linear model, its pooled
estimates agree with the analytic (Gaussian) metrics within their confidence
intervals; the nonlinear model runs and reports intervals too."""

from __future__ import annotations

import math

import pytest

import tillvib
from tillvib import ParameterError

ROW = tillvib.Implement.preset("row-unit")
# 95 % intervals; eight comparisons in the test below, so each is widened to 99.9 %
# (z = 3.29 instead of 1.96) to keep the family-wise false-alarm rate under 1 %.
WIDEN = 3.29 / 1.96


def test_linear_montecarlo_agrees_with_the_analytic_sweep():
    grid = {"l_ab": [0.4, 0.8]}
    metrics = ["rms_depth_deviation", "exceedance_fraction", "liftoff_fraction"]
    tol = 0.008  # m: a tolerance the class-E runs do exceed (P ~ 0.15)
    analytic = tillvib.sweep(ROW, grid, "E", 2.0, metric=metrics, tolerance=tol)
    mc = tillvib.sweep(
        ROW,
        grid,
        "E",
        2.0,
        metric=metrics,
        tolerance=tol,
        method="montecarlo",
        runs=24,
        duration=12.0,
        model="linear",
        seed=7,
    )
    assert mc["valid"].all() and (mc["runs"] == 24).all()
    for name in (
        "rms_depth_deviation",
        "exceedance_fraction",
        "liftoff_fraction_front",
        "liftoff_fraction_rear",
    ):
        for i in range(2):
            lo, hi = mc[f"{name}_ci_low"][i], mc[f"{name}_ci_high"][i]
            centre, half = mc[name][i], WIDEN * (hi - lo) / 2
            assert hi > lo
            assert abs(analytic[name][i] - centre) <= half, (name, i)
    assert 0.05 < mc["exceedance_fraction"][0] < 0.4  # not a vacuous comparison


def test_nonlinear_montecarlo_reports_invalid_points_and_intervals():
    mc = tillvib.sweep(
        ROW,
        {"h_a": [0.5, 0.8]},
        "D",
        2.0,
        metric="rms_depth_deviation",
        method="montecarlo",
        runs=4,
        duration=5.0,
    )
    assert mc["valid"].tolist() == [True, False]
    assert "lifted" in mc["reason"][1]
    assert mc["rms_depth_deviation_ci_low"][0] < mc["rms_depth_deviation"][0]
    assert math.isnan(mc["rms_depth_deviation"][1])


def test_montecarlo_options_are_checked():
    with pytest.raises(ParameterError, match="runs"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, method="montecarlo", duration=5.0)
    with pytest.raises(ParameterError, match="runz"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, method="montecarlo", runz=3)
    with pytest.raises(ParameterError, match="load_share"):
        tillvib.sweep(
            ROW,
            {"l_ab": [0.4]},
            "C",
            2.0,
            metric="load_share",
            method="montecarlo",
            runs=2,
            duration=2.0,
        )
