"""The paper layer's inputs, coefficients (7)–(10), tables and study (docs/model.md §1.1, §1.2,
§1.4), as users call them."""

from __future__ import annotations

import math

import mpmath as mp
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tillvib
from tillvib import paper

mp.mp.dps = 40


def printed_coefficients(p: dict[str, float]) -> tuple[float, float, float, float]:
    """(7)–(10) transcribed from the paper's text in 40-digit arithmetic, independently of
    the code under test. Degrees everywhere ("180" is 180°); the unstated symbols take
    the docs/model.md §1.1 defaults unless given."""
    v = {k: mp.mpf(x) for k, x in p.items()}

    def cos(deg):
        return mp.cos(deg * mp.pi / 180)

    def sin(deg):
        return mp.sin(deg * mp.pi / 180)

    l_AB, l_BE, l_BD, l_BD1 = v["l_ab"], v["l_be"], v["l_bd"], v["l_bd1"]
    l_ON, l_BN, l_OD, l_O1D1 = v["l_on"], v["l_bn"], v["l_od"], v["l_o1d1"]
    k3, c3, M3 = v["k3"], v["c3"], v["m3"]
    phi0, gam0, th0, rho0 = v["phi0_deg"], v["gamma0_deg"], v["theta0_deg"], v["rho0_deg"]
    d_0, d_01 = v["d0_deg"], v["d01_deg"]
    P_z, R_k, P_x = v["p_z"], v["r_k"], v["p_x"]
    c1 = v["c1"]
    k1 = v.get("k1", v["k_k"])
    Q = v.get("q", M3)
    R_x, R_z = v.get("r_x", P_x), v.get("r_z", P_z)
    R_k1 = v.get("r_k1", R_k)
    L_ON, L_OD, L_O1D1 = v.get("L_ON", l_ON), v.get("L_OD", l_OD), v.get("L_O1D1", l_O1D1)
    theta = v.get("theta_deg", th0)

    den = cos(180 - gam0 - d_0 - th0)
    a = 4 * l_AB**2 * l_BE * M3 * sin(phi0 + gam0) / ((l_BD + L_ON) * den) + l_AB**2 * M3
    b = 3 * k3 * l_AB + 4 * l_AB**2 * k1 * cos(phi0) * cos(th0)
    c = (
        l_AB * l_BN * (c1 + k1)
        + 4 * l_AB * c3 * cos(phi0) * cos(theta)
        - 4 * c3 * l_AB**2 * l_BN * cos(phi0 - 180 - d_0 - gam0) / ((l_BN + L_ON) * den)
        - 4 * c3 * l_AB**2 * l_BD * cos(phi0 + 180 - rho0 - gam0) / ((l_BD + L_OD) * den)
        - 4 * c3 * l_AB**2 * l_BD1 * cos(phi0 - 180 - d_01 - gam0) / ((l_BD1 + L_O1D1) * den)
        - 3 * c3 * l_AB
    )
    d = (
        (Q - P_z - R_k - R_k1) * l_AB * cos(phi0)
        - R_x * sin(phi0)
        - 4 * l_AB * l_BD1 * cos(180 - rho0 - gam0) * R_x / ((l_BD + l_OD) * den)
        + (
            4 * R_z * l_AB * l_ON * cos(180 - rho0 - gam0)
            - 4 * l_AB * l_BE * Q * cos(phi0)
            - 4 * R_x * l_AB * l_OD * sin(gam0)
            - 4 * l_AB * l_O1D1 * sin(gam0)
        )
        / ((l_BD + l_BD1) * den)
    )
    return float(a), float(b), float(c), float(d)


# The Table 1 values as docs/model.md §1.1 lists them, typed in again here.
MODEL_TABLE1 = {
    "l_ab": 0.5, "l_be": 0.25, "l_bd": 0.24, "l_bd1": 0.3, "l_on": 0.24, "l_bn": 0.25,
    "l_od": 0.22, "l_o1d1": 0.37, "k3": 10, "k_k": 18, "c3": 1000, "phi0_deg": 15,
    "gamma0_deg": 40, "theta0_deg": 0, "rho0_deg": 75, "d0_deg": 70, "d01_deg": 80,
    "m3": 100, "p_z": 100, "r_k": 100, "p_x": 20,
}  # fmt: skip

VARIANTS = [{}] + [
    {name: v}
    for name, values in (("l_ab", (1.0, 0.5, 0.1)), ("l_be", (0, 0.1, 0.25, 0.5)))
    for v in values
] + [{"m3": v} for v in (10, 30, 50, 80, 100)]  # fmt: skip


def close(x: float, y: float, rel: float = 1e-12) -> bool:
    return abs(x - y) <= rel * max(abs(x), abs(y))


def test_table1_is_model_md():
    assert paper.TABLE1 == MODEL_TABLE1
    assert tillvib.paper is paper


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: str(v) or "table1")
@pytest.mark.parametrize("c1", [0.0, 26000.0])
def test_coefficients_are_the_printed_formulas(variant, c1):
    got = paper.coefficients(c1=c1, **variant).as_tuple()
    want = printed_coefficients({**MODEL_TABLE1, **variant, "c1": c1})
    for g, w, name in zip(got, want, "abcd", strict=True):
        assert close(g, w), (name, g, w)


@given(
    st.fixed_dictionaries(
        {
            "l_ab": st.floats(0.05, 2.0),
            "l_be": st.floats(0.0, 1.0),
            "m3": st.floats(1.0, 500.0),
            "phi0_deg": st.floats(0.0, 60.0),
            # keeps cos(180° − γ₀ − d₀ − θ₀) ≥ 0.08: near its zero the printed formulas are
            # ill-conditioned and no two evaluations agree to 1e-12
            "gamma0_deg": st.floats(25.0, 60.0),
            "k1": st.floats(0.0, 100.0),
            "q": st.floats(0.0, 300.0),
            "r_x": st.floats(-50.0, 50.0),
            "L_ON": st.floats(0.05, 1.0),
            "theta_deg": st.floats(-30.0, 30.0),
            "c1": st.floats(0.0, 1e5),
        }
    )
)
def test_coefficients_match_for_any_inputs(inputs):
    got = paper.coefficients(**inputs).as_tuple()
    want = printed_coefficients({**MODEL_TABLE1, **inputs})
    for g, w, name in zip(got, want, "abcd", strict=True):
        assert close(g, w), (name, g, w)


def test_unstated_inputs_default_as_model_md_says():
    r = paper.resolve(c1=1.0)
    assert (r["k1"], r["q"], r["r_x"], r["r_z"], r["r_k1"]) == (18, 100, 20, 100, 100)
    assert (r["L_ON"], r["L_OD"], r["L_O1D1"], r["theta_deg"]) == (0.24, 0.22, 0.37, 0)
    # defaults follow their source when the study varies it
    assert paper.resolve(c1=1.0, m3=30)["q"] == 30
    assert paper.resolve(c1=1.0, m3=30, q=5)["q"] == 5


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"c1": 1.0, "l_ab": math.nan}, "l_ab"),
        ({"c1": 1.0, "l_ab": 0.0}, "l_ab"),
        ({"c1": 1.0, "l_bd": -0.2}, "l_bd"),
        ({"c1": 1.0, "m3": 0.0}, "m3"),
        ({"c1": 1.0, "m3": -10.0}, "m3"),
        ({"c1": math.inf}, "c1"),
        ({"c1": 1.0, "l_bx": 1.0}, "l_bx"),
        ({"c1": 1.0, "k3": "ten"}, "k3"),
        ({}, "c1"),
    ],
)
def test_bad_input_names_the_input(kwargs, name):
    for call in (
        lambda: paper.coefficients(**kwargs),
        lambda: paper.transient([0.1], **kwargs),
        lambda: paper.characteristic_points(**kwargs),
        lambda: paper.study(**kwargs),
    ):
        with pytest.raises(tillvib.ParameterError, match=f"`{name}`"):
            call()


def test_missing_c1_points_to_identify():
    with pytest.raises(tillvib.ParameterError, match="identify"):
        paper.coefficients()


def test_vanishing_denominator_is_refused():
    with pytest.raises(tillvib.ParameterError, match="gamma0_deg"):
        paper.coefficients(c1=1.0, d0_deg=50.0)  # 180 − 40 − 50 − 0 = 90°


def test_published_tables_have_provenance():
    assert len(paper.PUBLISHED) == 48
    t2 = paper.TABLES[2]
    assert t2["variable"] == "l_ab" and t2["values"] == (1.0, 0.5, 0.1)
    assert t2["cells"]["H_A"] == (0.14, 0.03, 0.1) and t2["cells"]["T_B"] == (2.4, 1.6, 0.6)
    assert paper.TABLES[3]["cells"]["H_B"] == (0.055, 0.067, 0.001, 0.028)
    assert paper.TABLES[4]["cells"]["T_A"] == (0.2, 0.3, 0.4, 0.6, 0.7)
    cell = next(c for c in paper.PUBLISHED if c.table == 3 and c.value_of_variable == 0.25)
    assert (cell.point, cell.variable, cell.printed) == ("A2", "l_be", "0.033")
    assert all(float(c.printed) == c.value for c in paper.PUBLISHED)


def test_study_puts_the_model_beside_the_paper():
    s = paper.study(c1=26000.0)
    assert [(r.table, r.variable, r.value) for r in s.rows][:4] == [
        (2, "l_ab", 1.0),
        (2, "l_ab", 0.5),
        (2, "l_ab", 0.1),
        (3, "l_be", 0.0),
    ]
    assert len(s.rows) == 12 and len(s.cells) == 48
    for r in s.rows:
        pts = paper.characteristic_points(c1=26000.0, **{r.variable: r.value})
        for c in r.cells:
            model = pts.value(c.quantity)
            assert c.model == model
            assert c.relative_difference == pytest.approx((model - c.published) / c.published)
    text = s.format()
    assert "Table 2" in text and "Table 4" in text and "0.033" in text


def test_study_reports_unstable_variants_as_rows():
    s = paper.study(c1=0.0)
    assert any(r.points is None and "c1 >" in r.note for r in s.rows)
    assert all(c.model is None for r in s.rows if r.points is None for c in r.cells)
