"""Implement construction: MODEL.md §2.6 names, validation errors that name the
parameter, TOML and dict round trips, pickling, presets."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tillvib
from tillvib import Implement, ParameterError


def preset_dict(name: str = "cultivator") -> dict:
    return Implement.preset(name).to_dict()


def numeric_leaves(d: dict):
    """(name as the error spells it, setter) of every number in a parameter dict."""
    for key, value in d.items():
        if key in ("e", "w"):
            for i, axis in enumerate("xz"):
                yield f"{key}.{axis}", (lambda v, key=key, i=i: d[key].__setitem__(i, v))
        elif key == "rollers":
            for i, roller in enumerate(value):
                for rk in roller:
                    yield f"rollers[{i}].{rk}", (lambda v, r=roller, rk=rk: r.__setitem__(rk, v))
        elif isinstance(value, float):
            yield key, (lambda v, key=key: d.__setitem__(key, v))


def test_dict_has_exactly_the_model_names():
    d = preset_dict()
    assert set(d) == {
        "hitch", "h_a", "l_ab", "phi0", "m", "i_e", "e", "w", "rollers",
        "c3", "k3", "p_z", "p_x", "k_h", "c_h", "tau_h",
    }  # fmt: skip
    assert [set(r) for r in d["rollers"]] == [set("xzrkcpf")] * 2
    assert Implement.from_dict(d).to_dict() == d


@pytest.mark.parametrize("name", Implement.PRESETS)
def test_nan_anywhere_is_named(name):
    names = [n for n, _ in numeric_leaves(preset_dict(name))]
    assert len(names) == 12 + 4 + 2 * 7  # scalars, the e and w pairs, two rollers
    for target in names:
        d = preset_dict(name)
        setter = dict(numeric_leaves(d))[target]
        setter(math.nan)
        with pytest.raises(ParameterError) as err:
            Implement.from_dict(d)
        assert f"`{target}`" in str(err.value) and "NaN" in str(err.value), str(err.value)


@pytest.mark.parametrize(
    ("change", "name", "value"),
    [
        (lambda d: d.update(m=-75.0), "m", "-75"),
        (lambda d: d.update(i_e=0.0), "i_e", "0"),
        (lambda d: d["rollers"][0].update(r=0.0), "rollers[0].r", "0"),
        (lambda d: d["rollers"][1].update(k=-1.0), "rollers[1].k", "-1"),
        (lambda d: d["rollers"][1].update(p=0.5), "rollers[1].p", "0.5"),
        (lambda d: d.update(l_ab=-0.4), "l_ab", "-0.4"),
        (lambda d: d.update(hitch="pinn"), "hitch", "pinn"),
        (lambda d: d.update(m="heavy"), "m", "heavy"),
        (lambda d: d.update(k_h=True), "k_h", "True"),
        (lambda d: d.update(e=[0.1]), "e", "0.1"),
    ],
)
def test_bad_values_are_named(change, name, value):
    d = preset_dict()
    change(d)
    with pytest.raises(ParameterError) as err:
        Implement.from_dict(d)
    msg = str(err.value)
    assert f"`{name}`" in msg and value in msg, msg


def test_three_rollers_unknown_and_missing_keys():
    d = preset_dict()
    d["rollers"].append(dict(d["rollers"][1]))
    with pytest.raises(ParameterError, match="exactly two rollers"):
        Implement.from_dict(d)
    d = preset_dict()
    d["mass"] = 3.0
    with pytest.raises(ParameterError, match="unknown parameter `mass`"):
        Implement.from_dict(d)
    d = preset_dict()
    d["rollers"][0]["radius"] = 0.2
    with pytest.raises(ParameterError, match=r"unknown parameter `rollers\[0\].radius`"):
        Implement.from_dict(d)
    d = preset_dict()
    del d["l_ab"]
    with pytest.raises(ParameterError, match="`l_ab` is required"):
        Implement.from_dict(d)
    with pytest.raises(ParameterError, match="preset"):
        Implement.preset("plough")


def test_toml_round_trip_and_errors(tmp_path):
    imp = Implement.preset("row-unit")
    path = tmp_path / "unit.toml"
    imp.to_toml(path)
    back = Implement.from_toml(path)
    assert isinstance(back, Implement)
    assert back.to_dict() == imp.to_dict()
    text = path.read_text()
    (tmp_path / "extra.toml").write_text(text.replace("m = ", "mass = 1.0\nm = ", 1))
    with pytest.raises(ParameterError, match="`mass`"):
        Implement.from_toml(tmp_path / "extra.toml")
    (tmp_path / "type.toml").write_text(text.replace("l_ab = 0.4", 'l_ab = "0.4"'))
    with pytest.raises(ParameterError, match=r"`l_ab`.*must be a number"):
        Implement.from_toml(tmp_path / "type.toml")
    (tmp_path / "broken.toml").write_text("m = = 3")
    with pytest.raises(ParameterError, match="not valid TOML"):
        Implement.from_toml(tmp_path / "broken.toml")


def test_phi0_deg_is_accepted():
    d = preset_dict()
    phi0 = d.pop("phi0")
    d["phi0_deg"] = math.degrees(phi0)
    assert Implement.from_dict(d).to_dict()["phi0"] == pytest.approx(phi0, rel=1e-15)


def assert_static_equilibrium(imp, eq, heights=(0.0, 0.0, 0.0)):
    """An independent check of `eq.residual`: at q*, at rest on the same soil, the
    nonlinear model's accelerations times the mass matrix (the generalized-force
    residual) must vanish to 1e-9 of the weight's moment m·g·l_ab. M is the linear
    model's M0, which is M(q) at the flat-ground equilibrium; on other heights it
    differs from M(q*) by O(|q* - q0|), which only rescales a residual measured at
    round-off (~1e-14 of m·g·l_ab)."""
    q = list(eq.q) + [0.0] * (2 - imp.dof)
    out = imp.accelerations(q, [0.0, 0.0], list(heights), [0.0, 0.0, 0.0])
    qdd = np.asarray(out.qdd)[: imp.dof]
    force = np.atleast_2d(imp.linearize().m) @ qdd
    d = imp.to_dict()
    scale = d["m"] * 9.81 * d["l_ab"]
    assert np.max(np.abs(force)) < 1e-9 * scale, (force, scale)


def test_pickle_keeps_the_class_and_parameters():
    for name in Implement.PRESETS:
        imp = Implement.preset(name)
        back = pickle.loads(pickle.dumps(imp))
        assert type(back) is Implement
        assert back.to_dict() == imp.to_dict()
    core = tillvib._core.Implement.preset("row-unit")
    assert type(pickle.loads(pickle.dumps(core))) is tillvib._core.Implement


def test_presets_meet_their_requirements():
    for name, hitch in (("row-unit", "parallelogram"), ("cultivator", "pin")):
        imp = Implement.preset(name)
        assert imp.hitch == hitch
        eq = imp.equilibrium()
        assert eq.in_contact == (True, True) and not eq.warnings
        loads = np.asarray(eq.roller_load)
        assert np.all(loads >= 0.15 * loads.sum()), loads
        assert 0.03 <= eq.working_depth <= 0.08
        assert eq.residual < 1e-9
        assert_static_equilibrium(imp, eq)
        # fast enough for RK4 at dt = 1 ms, and sensibly damped
        freqs = [m.natural_frequency for m in imp.modes()]
        assert 1.0 < min(freqs) and max(freqs) < 40.0
        assert all(0.05 < m.damping_ratio < 0.7 for m in imp.modes())


def test_state_arguments_are_checked():
    imp = Implement.preset("cultivator")
    with pytest.raises(ParameterError, match="`heights`"):
        imp.accelerations([0, 0], [0, 0], [0.0, math.nan, 0.0])
    with pytest.raises(ParameterError, match="`q`"):
        imp.accelerations([0, 0, 0], [0, 0])
    with pytest.raises(ParameterError, match="`speed`"):
        imp.depth_frf([1.0], 0.0)
    with pytest.raises(ParameterError, match="hitch"):
        imp.coefficients()


@pytest.mark.parametrize(("name", "i"), [("row-unit", 1), ("cultivator", 0), ("cultivator", 1)])
def test_equilibrium_exactly_at_the_contact_kink(name, i):
    """Lift roller i, read its clearance at equilibrium, lower it by exactly that: the
    same posture is then an equilibrium with the roller touching at δ = 0, where the
    contact force has its kink. The solver must land on it."""
    d = preset_dict(name)
    d["rollers"][i]["z"] += 0.3
    lifted = Implement.from_dict(d).equilibrium()
    assert not lifted.in_contact[i] and lifted.in_contact[1 - i] and len(lifted.warnings) == 1
    # the offset is in body axes: its vertical effect is scaled by cos γ*
    gamma = float(lifted.q[1]) if len(lifted.q) == 2 else 0.0
    d["rollers"][i]["z"] += float(lifted.penetration[i]) / math.cos(gamma)
    imp = Implement.from_dict(d)
    eq = imp.equilibrium()
    assert eq.residual < 1e-9
    assert_static_equilibrium(imp, eq)
    np.testing.assert_allclose(eq.q, lifted.q, atol=1e-9)
    assert abs(eq.penetration[i]) < 1e-9
    assert eq.roller_load[i] < 1e-9 * eq.roller_load[1 - i]


@pytest.mark.parametrize("name", Implement.PRESETS)
@given(
    scale=st.lists(st.floats(0.3, 3.0), min_size=6, max_size=6),
    heights=st.tuples(*[st.floats(-0.05, 0.05)] * 3),
)
def test_equilibrium_converges_or_says_why(name, scale, heights):
    d = preset_dict(name)
    d["m"] *= scale[0]
    d["tau_h"] *= scale[1]
    d["rollers"][0]["k"] *= scale[2]
    d["rollers"][1]["k"] *= scale[3]
    d["c3"] *= scale[4]
    d["p_x"] *= scale[5]
    imp = Implement.from_dict(d)
    try:
        eq = imp.equilibrium(list(heights))
    except tillvib.UnstableError as err:
        assert "equilibrium" in str(err) or "unstable" in str(err)
        return
    assert eq.residual < 1e-9
    assert_static_equilibrium(imp, eq, heights)
    out = imp.accelerations(list(eq.q) + [0.0] * (2 - imp.dof), [0.0, 0.0], list(heights))
    np.testing.assert_allclose(out.roller_force, eq.roller_load, rtol=1e-9, atol=1e-9)


def test_from_toml_reads_the_one_schema_and_locates_errors(tmp_path):
    row = Implement.preset("row-unit")
    top = tmp_path / "top.toml"
    row.to_toml(top)
    assert Implement.from_toml(top).to_dict() == row.to_dict()
    table = tmp_path / "table.toml"
    table.write_text(
        '[implement]\npreset = "row-unit"\n"rollers.0.k" = 70000.0\n', encoding="utf-8"
    )
    assert Implement.from_toml(table).to_dict()["rollers"][0]["k"] == 70000.0
    bad = tmp_path / "bad.toml"
    bad.write_text('[implement]\npreset = "row-unit"\nl_ab = -0.5\n', encoding="utf-8")
    with pytest.raises(tillvib.ParameterError) as err:
        Implement.from_toml(bad)
    assert (err.value.path, err.value.line, err.value.parameter) == (str(bad), 3, "implement.l_ab")
