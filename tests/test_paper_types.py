"""The paper layer's result types (MODEL.md §1): frozen objects from the Rust core whose
attributes are checked against the paper's printed formulas (7)–(12) and Tables 1–4,
computed here independently of the code under test."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import tillvib
from test_paper import MODEL_TABLE1, printed_coefficients
from tillvib import _core, paper

C1 = 26000.0

# Table 2 of the paper, typed in from the paper: l_AB (m) and H (m), T (s) at A1 and B1.
TABLE2 = {
    1.0: {"H_A": 0.14, "T_A": 1.1, "H_B": 0.04, "T_B": 2.4},
    0.5: {"H_A": 0.03, "T_A": 0.7, "H_B": 0.01, "T_B": 1.6},
    0.1: {"H_A": 0.1, "T_A": 0.4, "H_B": 0.05, "T_B": 0.6},
}

# Where the symbols that Table 1 does not give take their value from (docs/paper.md).
SAME_AS = {
    "k1": "k_k",
    "q": "m3",
    "r_x": "p_x",
    "r_z": "p_z",
    "r_k1": "r_k",
    "L_ON": "l_on",
    "L_OD": "l_od",
    "L_O1D1": "l_o1d1",
    "theta_deg": "theta0_deg",
}


def close(x: float, y: float, rel: float) -> bool:
    return abs(x - y) <= rel * max(abs(x), abs(y))


def points_by_eq12(inputs: dict[str, float]) -> dict[str, float]:
    """n, k, φ∞, ω_d and A, B of the paper's (12) from the printed coefficients: φ̇ ∝
    e^(−nt) sin ωt vanishes first at T_A = π/ω and then at T_B = 2π/ω, where φ = φ∞ (1 +
    e^(−nπ/ω)) and φ∞ (1 − e^(−2nπ/ω)); Δz = l_AB [sin(φ₀ + φ) − sin(φ₀ + φ∞)]."""
    p = {**MODEL_TABLE1, **inputs}
    a, b, c, d = printed_coefficients(p)
    n, k = b / (2 * a), math.sqrt(c / a)
    w = math.sqrt(k * k - n * n)
    phi_inf = d / c
    phi0 = math.radians(p["phi0_deg"])
    out = {"n": n, "k": k, "phi_inf": phi_inf, "damped_frequency": w}
    for name, t, phi in (
        ("A", math.pi / w, phi_inf * (1 + math.exp(-n * math.pi / w))),
        ("B", 2 * math.pi / w, phi_inf * (1 - math.exp(-2 * n * math.pi / w))),
    ):
        dz = p["l_ab"] * (math.sin(phi0 + phi) - math.sin(phi0 + phi_inf))
        out |= {f"T_{name}": t, f"phi_{name}": phi, f"dz_{name}": dz, f"H_{name}": abs(dz)}
    return out


def test_input_specs_are_table1_and_the_stated_defaults():
    specs = {s.name: s for s in paper.INPUTS}
    assert {n for n, s in specs.items() if s.in_table1} == set(MODEL_TABLE1)
    for name, value in MODEL_TABLE1.items():
        s = specs[name]
        assert (s.default, s.same_as, s.required) == (value, None, None)
    for name, source in SAME_AS.items():
        s = specs[name]
        assert (s.default, s.same_as, s.required, s.in_table1) == (None, source, None, False)
    c1 = specs["c1"]
    assert c1.default is None and c1.same_as is None and "identify" in (c1.required or "")
    assert set(specs) == set(MODEL_TABLE1) | set(SAME_AS) | {"c1"}
    assert specs["l_ab"].symbol == "l_AB" and specs["l_ab"].unit == "m"
    assert {s.rule for s in paper.INPUTS} == {"finite", "positive", "non-negative"}
    assert specs["m3"].rule == "positive" and specs["c1"].rule == "non-negative"
    assert isinstance(specs["l_ab"], paper.InputSpec)


def test_resolved_inputs_are_attributes_and_a_mapping():
    r = paper.resolve(c1=C1, m3=30.0)
    assert isinstance(r, paper.Inputs)
    assert r.keys() == [s.name for s in paper.INPUTS] == list(r)
    assert len(r) == len(paper.INPUTS) and "L_ON" in r and "l_xx" not in r
    for name, value in {**MODEL_TABLE1, "m3": 30.0, "c1": C1}.items():
        assert getattr(r, name) == r[name] == value
    for name, source in SAME_AS.items():
        # q follows m3 = 30, the others their Table 1 source
        assert getattr(r, name) == r[source] == r[name]
    assert r.to_dict() == dict(r.items()) == dict(zip(r.keys(), r.values(), strict=True))
    assert paper.resolve(**r) == r  # it is valid input again
    assert r.get("q") == 30.0 and r.get("l_xx") is None and r.get("l_xx", 1.0) == 1.0
    assert paper.resolve(**{**r.to_dict(), "q": 5.0}).q == 5.0
    with pytest.raises(KeyError):
        r["l_xx"]


@pytest.mark.parametrize("variant", [{}, {"l_ab": 1.0}, {"m3": 10.0}, {"l_be": 0.0}])
def test_coefficients_are_attributes_of_the_printed_formulas(variant):
    k = paper.coefficients(c1=C1, **variant)
    assert isinstance(k, paper.Coefficients)
    want = printed_coefficients({**MODEL_TABLE1, **variant, "c1": C1})
    for name, w in zip("abcd", want, strict=True):
        assert close(getattr(k, name), w, 1e-12), name
    assert k.as_tuple() == (k.a, k.b, k.c, k.d)
    assert paper.Coefficients(*want) == paper.Coefficients(*want)
    assert paper.Coefficients(*want).scaled(2.0).as_tuple() == tuple(2.0 * v for v in want)


@pytest.mark.parametrize("variant", [{}, {"l_ab": 1.0}, {"m3": 10.0}, {"l_be": 0.5}])
def test_characteristic_points_are_those_of_equation_12(variant):
    pts = paper.characteristic_points(c1=C1, **variant)
    want = points_by_eq12({**variant, "c1": C1})
    assert isinstance(pts, paper.CharacteristicPoints) and pts.regime == "underdamped"
    assert pts.periodic
    for name in ("n", "k", "phi_inf"):
        assert close(getattr(pts, name), want[name], 1e-11), name
    assert pts.damped_frequency is not None
    assert close(pts.damped_frequency, want["damped_frequency"], 1e-11)
    for name, pt in (("A", pts.A), ("B", pts.B)):
        assert isinstance(pt, paper.Point) and paper.Point is paper.CharacteristicPoint
        assert close(pt.time, want[f"T_{name}"], 1e-11)
        assert close(pt.phi, want[f"phi_{name}"], 1e-10)
        assert close(pt.delta_z, want[f"dz_{name}"], 1e-9)
        assert pt.height == abs(pt.delta_z)
        assert pts.value(f"H_{name}") == pt.height and pts.value(f"T_{name}") == pt.time
    assert f"T = {pts.A.time:.4f} s" in pts.statement


def test_an_unknown_quantity_is_an_error_with_attributes():
    pts = paper.characteristic_points(c1=C1)
    with pytest.raises(tillvib.ParameterError, match="H_C") as err:
        pts.value("H_C")
    assert err.value.parameter == "quantity" and "T_A" in err.value.fix


def test_published_cells_are_table2_with_provenance():
    cells = [c for c in paper.PUBLISHED if c.table == 2]
    assert len(cells) == 12 and all(isinstance(c, paper.PublishedCell) for c in cells)
    for c in cells:
        assert c.variable == "l_ab" and c.point == c.point_kind + "1"
        assert c.key == f"{c.quantity}_{c.point_kind}"
        assert c.value == TABLE2[c.value_of_variable][c.key] == float(c.printed)
        assert c.label == f"Table 2, l_ab = {c.value_of_variable:g}, {c.point} {c.quantity}"
    assert {c.key for c in paper.PUBLISHED} == set(paper.QUANTITIES)
    assert {c.point_kind for c in paper.PUBLISHED} == {"A", "B"}


def test_study_rows_are_the_variants_by_the_printed_formulas():
    s = paper.study(c1=C1)
    assert all(isinstance(r, paper.StudyRow) for r in s.rows)
    for r in s.rows:
        variant = {r.variable: r.value}
        assert r.inputs == paper.resolve(c1=C1, **variant) and r.inputs[r.variable] == r.value
        want = printed_coefficients({**MODEL_TABLE1, **variant, "c1": C1})
        assert all(close(g, w, 1e-12) for g, w in zip(r.coefficients.as_tuple(), want, strict=True))
        assert r.points is not None and not r.statically_unstable
        assert r.note == r.points.statement
        eq12 = points_by_eq12({**variant, "c1": C1})
        assert [c.quantity for c in r.cells] == list(paper.QUANTITIES)
        for c in r.cells:
            assert isinstance(c, paper.StudyCell)
            assert (c.table, c.variable, c.value_of_variable) == (r.table, r.variable, r.value)
            assert c.model is not None and close(c.model, eq12[c.quantity], 1e-9)
            assert c.published == float(c.printed)
            if r.table == 2:
                assert c.published == TABLE2[r.value][c.quantity]
            assert c.relative_difference == pytest.approx(
                (c.model - c.published) / c.published, rel=1e-12
            )


def test_unstable_study_rows_say_which_c1_they_need():
    s = paper.study(c1=0.0)
    unstable = [r for r in s.rows if r.statically_unstable]
    assert unstable
    for r in s.rows:
        p = {**MODEL_TABLE1, r.variable: r.value}
        c_at_zero = printed_coefficients({**p, "c1": 0.0})[2]
        # c is linear in c1 with slope l_AB·l_BN by (9): it vanishes at the threshold
        assert close(r.c1_threshold, -c_at_zero / (p["l_ab"] * p["l_bn"]), 1e-9)
        assert r.statically_unstable == (c_at_zero <= 0.0)
        if r.statically_unstable:
            assert r.points is None and "statically unstable" in r.note
            assert all(c.model is None and c.relative_difference is None for c in r.cells)
            assert f"needs c1 > {r.c1_threshold:.4g}" in s.format()


def _results():
    s = paper.study(c1=C1)
    pts = paper.characteristic_points(c1=C1)
    return [
        (paper.INPUTS[0], "name"),
        (paper.resolve(c1=C1), "l_ab"),
        (paper.coefficients(c1=C1), "a"),
        (pts, "regime"),
        (pts, "A"),
        (pts.A, "time"),
        (paper.PUBLISHED[0], "value"),
        (s.rows[0], "points"),
        (s.rows[0], "inputs"),
        (s.rows[0].cells[0], "model"),
    ]


@pytest.mark.parametrize(("obj", "name"), _results(), ids=lambda x: type(x).__name__)
def test_results_are_immutable(obj, name):
    before = getattr(obj, name)
    with pytest.raises(AttributeError):
        setattr(obj, name, before)
    with pytest.raises(AttributeError):
        obj.extra = 1.0  # no new attributes either
    assert type(obj).__module__ == "tillvib._core"
    # registered under its own name, not shadowed by another class of the flat _core
    assert getattr(_core, type(obj).__name__) is type(obj)


def test_equal_results_hash_alike_as_the_dataclasses_they_replace():
    assert len(set(paper.PUBLISHED)) == 48 and len(set(paper.INPUTS)) == len(paper.INPUTS)
    s = paper.study(c1=C1)
    assert len(set(s.cells)) == 48
    # the Table 1 variant recurs in Tables 2, 3 and 4 with the same model values
    base = [r for r in s.rows if r.inputs == paper.resolve(c1=C1)]
    assert len(base) == 3 and len({r.points for r in base}) == 1
    assert len({r.coefficients for r in base} | {paper.coefficients(c1=C1)}) == 1
    assert hash(paper.Coefficients(0.0, 1.0, 2.0, 3.0)) == hash(paper.Coefficients(-0.0, 1, 2, 3))
    assert hash(paper.resolve(c1=C1)) == hash(base[0].inputs)


def test_resolved_inputs_cannot_be_assigned_to():
    r = paper.resolve(c1=C1)
    with pytest.raises(TypeError):
        r["c1"] = 1.0  # type: ignore[index]
    row = paper.study(c1=C1).rows[0]
    with pytest.raises(AttributeError):
        row.inputs.c1 = 1.0  # type: ignore[misc]
    assert row.inputs.c1 == C1


def test_python_errors_of_the_paper_layer_carry_attributes():
    with pytest.raises(tillvib.ParameterError) as err:
        paper.identify(["c9"])
    assert err.value.parameter == "c9" and "c1" in err.value.fix
    with pytest.raises(tillvib.ParameterError) as err:
        paper.transient([0.1], coeffs=(1.0, 1.0, 1.0, 1.0), m3=3.0)
    assert err.value.parameter == "m3"
    with pytest.raises(tillvib.ParameterError) as err:
        paper.transient([0.1], coeffs="abcd")
    assert err.value.parameter == "coeffs"


def test_the_stub_types_every_paper_result():
    stub = (Path(_core.__file__).parent / "_core.pyi").read_text(encoding="utf-8")
    block = stub.split("# ---- paper (MODEL.md §1) ----")[1].split("# ---- mechanism")[0]
    assert "def paper_study" in block
    assert "dict[str, object]" not in block and "Any" not in block
