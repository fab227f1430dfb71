"""The working body's speed- and depth-dependent soil force (ASAE D497, docs/model.md
§2.12) seen from Python: its parameter table, TOML and errors; the nonlinear forces at
the depth of the moment against the parallelogram balance written out by hand; the
speed binding of every analysis; linear campaigns against the exact expectation of the
linear model that includes the soil's stiffness.

The core's own tests check the equilibrium against the hand balance with the draft
equation typed in (``mechanism::soil_force::statics``) and K, C, B, B_d against central
differences of the nonlinear model (``mechanism::tests::linearisation_matches_central_
differences``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tillvib
from tillvib import _core
from tillvib.config import implement_from_table, read_document

G = 9.81
OPENER = {
    "a": 20.0,
    "b": 3.0,
    "c": 0.3,
    "texture_factor": 1.0,
    "width": 1.0,
    "per_depth": True,
    "vertical_ratio": 1.4,
}


def opener(**changes: float) -> tillvib.Implement:
    params = tillvib.Implement.preset("row-unit").to_dict()
    params.update(p_x=50.0, p_z=80.0, soil_force=dict(OPENER))
    params.update(changes)
    return tillvib.Implement.from_dict(params)


def test_the_table_round_trips_and_a_d497_row_resolves_to_its_numbers() -> None:
    imp = opener()
    assert imp.soil_force == OPENER
    again = tillvib.Implement.from_dict(imp.to_dict())
    assert again.to_dict() == imp.to_dict()
    params = tillvib.Implement.preset("cultivator").to_dict()
    params["soil_force"] = {
        "implement": "field-cultivator-primary",
        "texture": "coarse",
        "width": 7,
        "vertical_ratio": -0.2,
    }
    cult = tillvib.Implement.from_dict(params)
    row = _core.SOIL_FORCE_D497["field-cultivator-primary"]
    assert cult.soil_force == {
        "a": row["a"],
        "b": row["b"],
        "c": row["c"],
        "texture_factor": row["texture"][2],
        "width": 7.0,
        "per_depth": True,
        "vertical_ratio": -0.2,
    }
    # D497.4's field cultivator: 46 + 2.8 S N per tool per cm, F3 = 0.65
    assert (row["a"], row["b"], row["texture"][2]) == (46.0, 2.8, 0.65)


@pytest.mark.parametrize(
    ("table", "name"),
    [
        ({"implement": "harrow"}, "soil_force.implement"),
        ({"implement": "chisel-plow", "texture": "loam"}, "soil_force.texture"),
        ({"implement": "chisel-plow", "a": 3.0}, "soil_force.a"),
        ({"a": 10.0, "per_depth": 1}, "soil_force.per_depth"),
        ({"a": 10.0}, "soil_force.per_depth"),
        ({"a": 10.0, "per_depth": True, "width": -1.0}, "soil_force.width"),
        ({"a": 10.0, "per_depth": True, "vertical_ratio": math.nan}, "soil_force.vertical_ratio"),
        ({"a": 10.0, "c": -1.0, "per_depth": True}, "soil_force"),
        ("chisel-plow", "soil_force"),
    ],
)
def test_a_bad_table_names_its_key(table: object, name: str) -> None:
    params = tillvib.Implement.preset("row-unit").to_dict()
    params["soil_force"] = table
    with pytest.raises(tillvib.ParameterError) as err:
        tillvib.Implement.from_dict(params)
    assert err.value.parameter == name


def test_an_analysis_without_a_speed_is_refused_until_one_is_bound() -> None:
    imp = opener()
    for call in (imp.equilibrium, imp.modes, imp.linearize):
        with pytest.raises(tillvib.ParameterError) as err:
            call()
        assert err.value.parameter == "speed" and "at_speed" in str(err.value.fix)
    bound = imp.at_speed(3.0)
    assert type(bound) is tillvib.Implement and bound.speed == 3.0
    assert bound.equilibrium().residual < 1e-9
    # the analyses that take a speed bind it themselves, to the same numbers
    assert imp.depth_rms(3.0, "C") == bound.depth_rms(3.0, "C")
    frf = imp.depth_frf([1.0, 4.0], 2.0)
    assert np.array_equal(frf, imp.at_speed(2.0).depth_frf([1.0, 4.0], 2.0))
    # the analysis's speed wins over a bound one; the 3 m/s soil law is another model
    assert np.array_equal(frf, bound.depth_frf([1.0, 4.0], 2.0))
    assert not np.array_equal(frf, bound.linearize().depth_frf(np.array([1.0, 4.0]), 2.0))
    with pytest.raises(tillvib.ParameterError) as err:
        imp.at_speed(-1.0)
    assert err.value.parameter == "speed"


def _qdd_by_hand(imp: tillvib.Implement, phi: float, phid: float, h: list, hd: list) -> float:
    """φ̈ of the parallelogram unit (a translating body: M = m l², h = 0) from the
    forces written out from docs/model.md §2.2 and §2.12, with the draft law at the
    depth of the moment."""
    p = imp.to_dict()
    speed = imp.speed
    alpha = p["phi0"] + phi
    arm = p["l_ab"]
    z_b = p["h_a"] - arm * math.sin(alpha)
    zd_b = -arm * math.cos(alpha) * phid  # dZ_B/dt
    fx, fz = 0.0, -p["m"] * G
    for i, r in enumerate(p["rollers"]):
        delta = h[i] - (z_b + r["z"] - r["r"])
        rate = hd[i] - zd_b
        force = max(0.0, r["k"] * delta + r["c"] * rate) if delta > 0 else 0.0
        fx -= r["f"] * force
        fz += force
    depth = h[2] - (z_b + p["w"][1])
    depth_rate = hd[2] - zd_b
    s = p["soil_force"]
    kmh = 3.6 * speed
    draft = s["texture_factor"] * (s["a"] + s["b"] * kmh + s["c"] * kmh**2) * s["width"]
    draft *= 100.0 * max(depth, 0.0)
    set_depth = imp.set_depth
    fx -= p["p_x"] + draft
    fz += (
        p["p_z"]
        + s["vertical_ratio"] * draft
        + p["c3"] * (depth - set_depth)
        + p["k3"] * depth_rate
    )
    q_phi = arm * math.sin(alpha) * fx - arm * math.cos(alpha) * fz
    q_phi += p["tau_h"] - p["k_h"] * phi - p["c_h"] * phid
    return q_phi / (p["m"] * arm * arm)


@pytest.mark.parametrize("kmh", [6.0, 12.0])
@pytest.mark.parametrize(
    ("dphi", "phid", "h", "hd"),
    [
        (0.01, 0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        (-0.02, 0.3, [0.004, -0.002, 0.01], [0.05, -0.02, 0.1]),
        (0.03, -0.5, [-0.01, 0.003, -0.02], [0.0, 0.1, -0.2]),
    ],
)
def test_the_nonlinear_forces_follow_the_depth_of_the_moment(kmh, dphi, phid, h, hd) -> None:
    imp = opener().at_speed(kmh / 3.6)
    phi = imp.equilibrium().q[0] + dphi
    got = imp.accelerations([phi], [phid], heights=h, rates=hd).qdd[0]
    want = _qdd_by_hand(imp, phi, phid, h, hd)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9 * G / imp.to_dict()["l_ab"])


def test_a_campaign_is_bound_to_its_speed_and_its_linear_runs_match_the_exact_expectation() -> None:
    imp = opener()
    for speed in (2.0, 3.33):
        sim = _core.Simulation(imp, tillvib.field.as_field("C"), speed, 30.0, model="linear")
        exp = sim.control_expectations()
        ms = np.asarray(sim.batch(7, list(range(1500))).statistics["rms_depth_deviation"]) ** 2
        se = ms.std(ddof=1) / math.sqrt(ms.size)
        z = (ms.mean() - exp.mean_square) / se
        assert abs(z) < 3, f"{speed} m/s: z = {z:.2f}"
        # the expectation is that of the linear model at this speed, soil stiffness and
        # all: the continuous-spectrum σ² of the bound implement is within 1 % of it
        sigma2 = imp.at_speed(speed).depth_variance(speed, "C")
        assert abs(sigma2 / exp.mean_square - 1) < 1e-2
    mc = tillvib.monte_carlo(imp, "C", 3.33, 5.0, runs=6, progress=False)
    assert mc.implement.speed == 3.33
    assert math.isfinite(mc.analytic_sigma())
    ref = mc.summary()["linear_reference"]
    assert ref["analytic_sigma"] == math.sqrt(imp.at_speed(3.33).depth_variance(3.33, "C"))


def test_an_implement_toml_takes_a_soil_force_table(tmp_path) -> None:
    path = tmp_path / "campaign.toml"
    path.write_text(
        '[implement]\npreset = "cultivator"\np_x = 0.0\np_z = 0.0\n\n'
        "[implement.soil_force]\n"
        'implement = "chisel-plow"\ntexture = "medium"\nwidth = 3\nvertical_ratio = -0.1\n'
    )
    doc = read_document(path)
    imp = implement_from_table(doc, doc.data["implement"])
    assert imp.soil_force["a"] == 91.0 and imp.soil_force["texture_factor"] == 0.85
    path.write_text(
        '[implement]\npreset = "cultivator"\n\n[implement.soil_force]\nimplement = "chisel-plow"\n'
        'texture = "sand"\n'
    )
    doc = read_document(path)
    with pytest.raises(tillvib.ParameterError) as err:
        implement_from_table(doc, doc.data["implement"])
    assert err.value.parameter is not None and "soil_force.texture" in err.value.parameter


def test_the_notebook_display_shows_the_law_and_says_why_there_is_no_equilibrium() -> None:
    from html.parser import HTMLParser

    cells: list[str] = []

    class Cells(HTMLParser):
        def handle_data(self, data: str) -> None:
            cells.append(data.strip())

    Cells().feed(opener()._repr_html_())
    assert "soil_force.vertical_ratio" in cells and "1.4" in cells
    assert any("at_speed" in c for c in cells)
    cells.clear()
    Cells().feed(opener().at_speed(3.0)._repr_html_())
    assert not any("at_speed" in c for c in cells)
    assert any("Hz" in c for c in cells)  # the modes at 3 m/s
