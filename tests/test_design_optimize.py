"""Bounded optimisation (issue 7) on cases whose optimum is known from the physics.

The row-unit preset has a parallelogram hitch (the body keeps its orientation) and both
rollers' lowest points at the same height (z − r = −0.46 m), so both penetrate by the
same δ and their static loads are in the ratio of their linear stiffnesses: the rear
roller's share is k₁/(k₀ + k₁).
"""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import ParameterError

ROW = tillvib.Implement.preset("row-unit")
K_FRONT = ROW.to_dict()["rollers"][0]["k"]


def imbalance(imp, field, speed):
    load = imp.equilibrium().roller_load
    return float(((load[0] - load[1]) / (load[0] + load[1])) ** 2)


def test_balanced_rollers_are_found():
    # the loads balance exactly when the rear stiffness equals the front one
    r = tillvib.optimize(ROW, {"rollers.1.k": (20000.0, 100000.0)}, "C", 2.0, objective=imbalance)
    assert r.params["rollers.1.k"] == pytest.approx(K_FRONT, rel=1e-5)
    assert r.objective < 1e-10 and r.start_objective == pytest.approx(1 / 9)
    assert r.improvement == pytest.approx(1.0, abs=1e-9)
    assert r.active_constraints == [] and r.active_bounds == []


def test_load_share_constraint_is_active_at_its_analytic_optimum():
    # the RMS depth deviation grows with the rear stiffness (softer is better), so the
    # least load share 0.3 binds: k1 / (k0 + k1) = 0.3
    share = 0.3
    r = tillvib.optimize(
        ROW,
        {"rollers.1.k": (10000.0, 60000.0)},
        "C",
        2.0,
        constraints={"min_load_share": share},
    )
    assert r.params["rollers.1.k"] == pytest.approx(share / (1 - share) * K_FRONT, rel=1e-6)
    assert r.metrics["load_share"] >= share * (1 - 1e-9)
    assert r.active_constraints == ["load_share >= 0.3"]
    assert r.feasible and 0.0 < r.improvement < 1.0
    assert r.objective < r.start_objective


def test_frequency_band_constraint_is_respected():
    # a stiffer front roller lowers the RMS but raises the natural frequency: keeping it
    # out of [f(k = 1e5), 30] Hz stops the optimum at k = 1e5
    f_lo = tillvib.design.with_params(ROW, {"rollers.0.k": 1e5}).modes()[0].natural_frequency
    r = tillvib.optimize(
        ROW,
        {"rollers.0.k": (20000.0, 200000.0)},
        "C",
        2.0,
        constraints={"frequency_outside": (f_lo, 30.0)},
    )
    assert r.params["rollers.0.k"] == pytest.approx(1e5, rel=1e-5)
    assert not (f_lo * (1 + 1e-9) < r.metrics["natural_frequency_1"] < 30.0)
    assert any("natural_frequency_1" in c for c in r.active_constraints)


def test_unconstrained_optimum_on_a_bound_is_reported():
    r = tillvib.optimize(ROW, {"rollers.0.k": (20000.0, 200000.0)}, "C", 2.0, starts=1)
    assert r.params["rollers.0.k"] == pytest.approx(200000.0)
    assert r.active_bounds == ["rollers.0.k (upper)"]
    assert "rollers.0.k" in str(r)


def test_two_parameters_with_invalid_regions():
    # h_a above ~0.56 m lifts both rollers: those points are infeasible, not crashes
    r = tillvib.optimize(
        ROW,
        {"h_a": (0.3, 0.9), "rollers.1.k": (10000.0, 60000.0)},
        "C",
        2.0,
        constraints={"min_load_share": 0.25, "max_liftoff_fraction_max": 0.05},
        starts=3,
    )
    assert r.feasible
    assert all(v >= -1e-9 for v in r.constraints.values())
    assert all(s["params"] for s in r.starts) and len(r.starts) == 4
    assert np.isfinite(r.objective)


def test_optimize_errors_name_the_problem():
    with pytest.raises(ParameterError, match="l_abx"):
        tillvib.optimize(ROW, {"l_abx": (0.2, 1.0)}, "C", 2.0)
    with pytest.raises(ParameterError, match="bounds"):
        tillvib.optimize(ROW, {"l_ab": (1.0, 0.2)}, "C", 2.0)
    with pytest.raises(ParameterError, match="min_rms_dep"):
        tillvib.optimize(ROW, {"l_ab": (0.2, 1.0)}, "C", 2.0, constraints={"min_rms_dep": 1})
    with pytest.raises(ParameterError, match="frequency_outside"):
        tillvib.optimize(
            ROW, {"l_ab": (0.2, 1.0)}, "C", 2.0, constraints={"frequency_outside": (5, 2)}
        )
    with pytest.raises(ParameterError, match="objective"):
        tillvib.optimize(ROW, {"l_ab": (0.2, 1.0)}, "C", 2.0, objective="rms")
