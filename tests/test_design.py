"""Design sweeps and metrics (issue 7): parameter paths, the analytic sweep against
depth_variance, the Gaussian roller-force statistics against a time-domain response,
invalid grid points, and errors naming what is wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.signal import lsim

import tillvib
import tillvib.field
from tillvib import ParameterError
from tillvib.design import get_param, linear_metrics, numeric_paths, with_params
from tillvib.design.identify import state_space
from tillvib.field import DEFAULT_BAND

ROW = tillvib.Implement.preset("row-unit")
CULT = tillvib.Implement.preset("cultivator")
CLASS_C = {"gd0": 256e-6, "w": 2.0, "band": (0.011, 2.83)}


def test_paths_get_and_set_nested_parameters():
    assert get_param(ROW, "l_ab") == ROW.to_dict()["l_ab"]
    assert get_param(ROW, "rollers.1.k") == ROW.to_dict()["rollers"][1]["k"]
    assert get_param(ROW, "e.0") == ROW.to_dict()["e"][0]
    changed = with_params(ROW, {"rollers.0.x": -0.3, "e.1": -0.2})
    d = changed.to_dict()
    assert d["rollers"][0]["x"] == -0.3 and d["e"][1] == -0.2
    assert ROW.to_dict()["rollers"][0]["x"] != -0.3  # the original is untouched
    paths = numeric_paths(ROW)
    assert {"l_ab", "e.0", "w.1", "rollers.0.k", "rollers.1.f", "tau_h"} <= set(paths)
    assert "hitch" not in paths


@pytest.mark.parametrize(
    ("path", "named"),
    [
        ("l_abc", "l_abc"),
        ("rollers.2.k", "rollers.2"),
        ("rollers.0.kk", "rollers.0.kk"),
        ("e.x", "e.x"),
        ("l_ab.0", "l_ab"),
        ("rollers", "group"),
    ],
)
def test_bad_paths_name_the_path(path, named):
    with pytest.raises(ParameterError, match=named.replace(".", r"\.")):
        get_param(ROW, path)
    with pytest.raises(ParameterError, match="parameter path"):
        tillvib.sweep(ROW, {path: [1.0]}, "C", 2.0)


def test_sweep_rejects_bad_metric_method_values():
    with pytest.raises(ParameterError, match="rms_dept"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, metric="rms_dept")
    with pytest.raises(ParameterError, match="method"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, method="exact")
    with pytest.raises(ParameterError, match="l_ab"):
        tillvib.sweep(ROW, {"l_ab": []}, "C", 2.0)
    with pytest.raises(ParameterError, match="field"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "Z", 2.0)
    with pytest.raises(ParameterError, match="runs"):
        tillvib.sweep(ROW, {"l_ab": [0.4]}, "C", 2.0, runs=10)


def test_iso_class_letters_follow_the_spec():
    # docs/model.md §3.1: G_d(n0) = 16 * 4^k * 1e-6 m^3, k = 0 (A) ... 7 (H); a letter
    # means the same field in the design layer as everywhere else
    for k, cls in enumerate("ABCDEFGH"):
        field = tillvib.field.as_field(cls)
        assert field.gd0 == pytest.approx(16e-6 * 4**k, rel=1e-15)
        assert field.psd_at(0.1) == pytest.approx(16e-6 * 4**k, rel=1e-15)
        assert field.band == DEFAULT_BAND
        assert linear_metrics(ROW, cls, 3.0)["rms_depth_deviation"] == ROW.depth_rms(
            3.0, tillvib.Field.iso8608(cls)
        )


def test_analytic_sweep_equals_depth_variance_point_by_point():
    l_ab = [0.3, 0.5, 0.8]
    speeds = [1.5, 3.0]
    table = tillvib.sweep(
        ROW, {"l_ab": l_ab, "speed": speeds}, CLASS_C, 2.0, metric="rms_depth_deviation"
    )
    assert table.shape == (3, 2) and table["valid"].all()
    for i, la in enumerate(l_ab):
        for j, v in enumerate(speeds):
            sigma = math.sqrt(with_params(ROW, {"l_ab": la}).depth_variance(v, CLASS_C))
            assert table.grid("rms_depth_deviation")[i, j] == pytest.approx(sigma, rel=1e-12)
            assert table.grid("l_ab")[i, j] == la and table.grid("speed")[i, j] == v


def test_exceedance_is_the_gaussian_tail_of_depth_variance():
    tol = 0.004
    table = tillvib.sweep(
        ROW, {"h_a": [0.45, 0.5]}, "E", 3.0, metric="exceedance_fraction", tolerance=tol
    )
    for h_a, p in zip(table["h_a"], table["exceedance_fraction"], strict=True):
        sigma = math.sqrt(with_params(ROW, {"h_a": h_a}).depth_variance(3.0, "E"))
        # P(|X| > tol) for X ~ N(0, sigma^2), written with the normal CDF
        phi = 0.5 * (1.0 + math.erf(tol / (sigma * math.sqrt(2.0))))
        assert p == pytest.approx(2.0 * (1.0 - phi), rel=1e-9)
        assert 0.0 < p < 1.0


@pytest.mark.parametrize("imp", [ROW, CULT], ids=["row-unit", "cultivator"])
def test_roller_force_transfer_matches_a_harmonic_time_response(imp):
    """The linear roller force in the time domain (lsim of the state-space model, with
    the rear points reading the profile later) settles to |H_F| e^{i arg H_F} of the
    frequency-domain transfer used for the lift-off statistics."""
    speed, n = 2.0, 0.7  # cycles/m -> 1.4 Hz
    f = speed * n
    omega = 2 * np.pi * f
    lin = imp.linearize()
    delays = np.asarray(imp.track_delays(speed))
    hf, hh = imp.roller_force_frf([f], speed), imp.depth_frf([f], speed)
    a, b, c, d, minv_bd = state_space(lin)
    t = np.arange(0.0, 30.0, 1e-3)
    u = np.sin(omega * (t[:, None] - delays[None, :]))  # each point sees the track later
    udot = omega * np.cos(omega * (t[:, None] - delays[None, :]))
    _, y, x = lsim((a, b, c, d), u, t)
    dof = lin.dof
    dq = x[:, :dof]
    dqd = x[:, dof:] + u @ minv_bd.T
    rq = np.asarray(lin.roller_q)
    force = lin.roller_stiffness * (u[:, :2] - dq @ rq.T) + lin.roller_damping * (
        udot[:, :2] - dqd @ rq.T
    )
    late = t > 20.0  # transients decayed (slowest decay time well under 2 s)
    for i in range(2):
        expected = np.imag(hf[0, i] * np.exp(1j * omega * t[late]))
        scale = abs(hf[0, i])
        assert np.max(np.abs(force[late, i] - expected)) < 1e-3 * scale
    expected = np.imag(hh[0] * np.exp(1j * omega * t[late]))
    assert np.max(np.abs(y[late] - expected)) < 1e-3 * abs(hh[0])


def test_liftoff_probability_is_the_gaussian_tail_of_the_roller_force():
    m = linear_metrics(ROW, "F", 3.0)
    for side in ("front", "rear"):
        load, sigma = m[f"roller_load_{side}"], m[f"rms_roller_force_{side}"]
        expected = 0.5 * (1.0 + math.erf(-load / (sigma * math.sqrt(2.0))))
        assert m[f"liftoff_fraction_{side}"] == pytest.approx(expected, rel=1e-9, abs=1e-300)
    assert m["liftoff_fraction_max"] == max(m["liftoff_fraction_front"], m["liftoff_fraction_rear"])


def test_invalid_grid_points_are_rows_with_a_reason():
    table = tillvib.sweep(ROW, {"h_a": [0.5, 0.8], "l_ab": [0.4, -0.1]}, "C", 2.0)
    assert table["valid"].tolist() == [True, False, False, False]
    assert table["reason"][0] == ""
    assert "lift" in table["reason"][2] and "roller" in table["reason"][2]
    assert "l_ab" in table["reason"][1]
    assert np.isnan(table["rms_depth_deviation"][1:]).all()
    best = table.best("rms_depth_deviation")
    assert best["h_a"] == 0.5 and best["l_ab"] == 0.4


def test_parallel_sweep_equals_serial_and_table_exports(tmp_path):
    grid = {"l_ab": np.linspace(0.3, 0.9, 4), "rollers.0.x": [-0.25, -0.2, -0.15, -0.1]}
    serial = tillvib.sweep(ROW, grid, "D", 2.5, workers=1)
    parallel = tillvib.sweep(ROW, grid, "D", 2.5, workers=2)
    for k in serial.metrics:
        np.testing.assert_array_equal(serial[k], parallel[k])
    serial.to_csv(tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert lines[0].startswith("l_ab,rollers.0.x,rms_depth_deviation") and len(lines) == 17
    assert "rms_depth_deviation" in serial.to_text()
    try:
        import pandas  # noqa: F401
    except ImportError:
        return
    frame = serial.to_pandas()
    assert list(frame.columns) == serial.keys() and len(frame) == 16


def test_callable_metric():
    def total_load(imp, field, speed):
        return float(np.sum(imp.equilibrium().roller_load))

    table = tillvib.sweep(ROW, {"tau_h": [200.0, 240.0]}, "C", 2.0, metric=total_load)
    assert table.metrics == ["metric"]
    assert table["metric"][1] == pytest.approx(
        float(np.sum(with_params(ROW, {"tau_h": 240.0}).equilibrium().roller_load))
    )


def test_sweep_plots(tmp_path):
    one = tillvib.sweep(ROW, {"l_ab": [0.3, 0.5, 0.7]}, "C", 2.0)
    two = tillvib.sweep(ROW, {"l_ab": [0.3, 0.5, 0.7], "speed": [1.5, 3.0]}, "C", 2.0)
    one.plot(path=tmp_path / "line.png")
    two.plot(path=tmp_path / "heat.png")
    from tillvib.plotting.design import plot_sweep

    plot_sweep(two, "liftoff_fraction_max", tmp_path / "lines.png", kind="lines")
    for name in ("line.png", "heat.png", "lines.png"):
        assert (tmp_path / name).stat().st_size > 5000


@given(
    path=st.sampled_from(numeric_paths(CULT)),
    value=st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
)
def test_set_then_get_round_trips_any_path(path, value):
    from tillvib.design.paths import set_params

    params = set_params(CULT.to_dict(), {path: value})
    assert get_param(params, path) == value
    # nothing else changed
    others = [p for p in numeric_paths(CULT) if p != path]
    assert all(get_param(params, p) == get_param(CULT, p) for p in others)
