"""The one [implement] / [field] schema of every tillvib TOML file: a campaign file
(tillvib.config.load_campaign) and a design-study file (tillvib.design.config.load_study)
read the same tables to the same objects, and report the same errors with the file,
line and full key as attributes."""

from __future__ import annotations

import copy
import math

import pytest

import tillvib
from tillvib import ParameterError, TillvibError, _core
from tillvib.config import load_campaign
from tillvib.design.config import load_study
from tillvib.field import DEFAULT_BAND

# what a study file needs besides [implement] and [field]
SWEEP = "\n[sweep]\nspeed = 2.0\n[sweep.params]\nl_ab = [0.4]\n"


def campaign(tmp_path, text):
    path = tmp_path / "campaign.toml"
    path.write_text(text, encoding="utf-8")
    return path, load_campaign(path)


def study(tmp_path, text):
    path = tmp_path / "study.toml"
    path.write_text(text + SWEEP, encoding="utf-8")
    return path, load_study(path, "sweep")


def both(tmp_path, text):
    """(implement, field) of the text as a campaign file and as a study file."""
    _, c = campaign(tmp_path, text)
    _, s = study(tmp_path, text)
    return (c.implement, c.field), (s["implement"], s["field"])


def row_unit():
    return tillvib.Implement.preset("row-unit").to_dict()


# ---------------------------------------------------------------- the parameter names


def test_the_parameter_names_are_the_cores():
    for name in tillvib.Implement.PRESETS:
        d = tillvib.Implement.preset(name).to_dict()
        # the core's names in the core's order; an optional table (soil_force) only
        # when it is set
        assert list(d) == [n for n in _core.IMPLEMENT_PARAMETERS if n in d]
        assert set(_core.IMPLEMENT_PARAMETERS) - set(d) == {"soil_force"}
        for roller in d["rollers"]:
            assert list(roller) == list(_core.ROLLER_PARAMETERS)
    assert list(_core.IMPLEMENT_PARAMETER_ALIASES) == ["phi0_deg"]
    assert list(_core.PAIR_COMPONENTS) == ["x", "z"]


# ---------------------------------------------------------------- one implement schema

TABLES = """\
[implement]
preset = "row-unit"
m = 82.0
e = [-0.3, -0.12]
[[implement.rollers]]
k = 70000.0
[[implement.rollers]]
c = 650.0
"""

PATHS = """\
[implement]
preset = "row-unit"
m = 82.0
"e.0" = -0.3
"e.1" = -0.12
"rollers.0.k" = 70000.0
"rollers.1.c" = 650.0
"""


def expected_change():
    d = row_unit()
    d["m"] = 82.0
    d["e"] = [-0.3, -0.12]
    d["rollers"][0]["k"] = 70000.0
    d["rollers"][1]["c"] = 650.0
    return d


@pytest.mark.parametrize("text", [TABLES, PATHS], ids=["tables", "dotted-paths"])
def test_the_same_implement_loads_equal_from_both_kinds_of_file(tmp_path, text):
    (ci, _), (si, _) = both(tmp_path, text)
    assert ci.to_dict() == si.to_dict() == expected_change()


def test_tables_and_dotted_paths_mean_the_same(tmp_path):
    (a, _), _ = both(tmp_path, TABLES)
    _, (b, _) = both(tmp_path, PATHS)
    assert a.to_dict() == b.to_dict()


def test_the_full_to_dict_form_without_a_preset(tmp_path):
    d = tillvib.Implement.preset("cultivator").to_dict()
    d["tau_h"] = 12.5
    source = tillvib.Implement.from_dict(d)
    source.to_toml(tmp_path / "implement.toml")
    body = (tmp_path / "implement.toml").read_text()
    # Implement.to_toml writes the table as the file's root: nest it under [implement]
    text = "[implement]\n" + body.replace("[[rollers]]", "[[implement.rollers]]")
    (ci, _), (si, _) = both(tmp_path, text)
    assert ci.to_dict() == si.to_dict() == d


def test_dotted_paths_apply_after_the_tables(tmp_path):
    text = TABLES.replace("m = 82.0\n", 'm = 82.0\n"rollers.0.k" = 71000.0\n')
    (ci, _), (si, _) = both(tmp_path, text)
    d = expected_change()
    d["rollers"][0]["k"] = 71000.0
    assert ci.to_dict() == si.to_dict() == d


def test_phi0_deg_replaces_the_presets_phi0(tmp_path):
    (ci, _), (si, _) = both(tmp_path, '[implement]\npreset = "row-unit"\nphi0_deg = 10.0\n')
    d = row_unit()
    d["phi0"] = math.radians(10.0)
    for got in (ci.to_dict(), si.to_dict()):
        assert got.pop("phi0") == pytest.approx(d["phi0"], rel=1e-15)
        assert got == {k: v for k, v in d.items() if k != "phi0"}


def test_no_implement_table_is_the_row_unit(tmp_path):
    (ci, cf), (si, sf) = both(tmp_path, "")
    assert ci.to_dict() == si.to_dict() == row_unit()
    assert cf == sf == tillvib.Field.iso8608("C")


def test_study_tables_do_not_change_the_preset(tmp_path):
    before = copy.deepcopy(row_unit())
    both(tmp_path, PATHS)
    assert row_unit() == before


# ---------------------------------------------------------------- one field schema


@pytest.mark.parametrize(
    ("table", "expected"),
    [
        ('class = "C"', lambda: tillvib.Field.iso8608("C")),
        ('class = "D"\nw = 2.5', lambda: tillvib.Field.iso8608("D", 2.5)),
        ('class = "B"\nband = [0.1, 8.0]', lambda: tillvib.Field.iso8608("B", band=(0.1, 8.0))),
        ("gd0 = 1e-4\nw = 2.0\nband = [0.1, 5]", lambda: tillvib.Field.psd(1e-4, 2.0, (0.1, 5.0))),
        ("gd0 = 1e-4", lambda: tillvib.Field.psd(1e-4, 2.0, DEFAULT_BAND)),
        (
            'measured = "survey.csv"',
            lambda: tillvib.Field.measured([0.0, 0.5, 1.0, 1.5], [0.0, 0.01, -0.02, 0.0]),
        ),
    ],
)
def test_a_field_loads_equal_from_both_kinds_of_file(tmp_path, table, expected):
    (tmp_path / "survey.csv").write_text("x,z\n0,0\n0.5,0.01\n1.0,-0.02\n1.5,0\n")
    (_, cf), (_, sf) = both(tmp_path, f"[field]\n{table}\n")
    assert cf == sf == expected()


def test_a_class_means_the_default_band_in_both(tmp_path):
    (_, cf), (_, sf) = both(tmp_path, '[field]\nclass = "C"\n')
    assert cf.band == sf.band == DEFAULT_BAND == tuple(_core.DEFAULT_BAND)


# ---------------------------------------------------------------- errors as attributes

IMPLEMENT_ERRORS = [
    # (text, line, full key): the model's own validation, located
    ('[implement]\npreset = "row-unit"\n\nm = -5.0\n', 4, "implement.m"),
    (
        '[implement]\npreset = "cultivator"\n[[implement.rollers]]\n'
        "[[implement.rollers]]\nr = -0.1\n",
        5,
        "implement.rollers[1].r",
    ),
    ('[implement]\npreset = "row-unit"\n"rollers.1.r" = -0.1\n', 3, "implement.rollers[1].r"),
    ('[implement]\npreset = "row-unit"\n"e.1" = nan\n', 3, "implement.e.z"),
    ('[implement]\npreset = "row-unit"\ne = [0.1, inf]\n', 3, "implement.e.z"),
    ('[implement]\npreset = "row-unit"\ne = [0.1]\n', 3, "implement.e"),
    ('[implement]\npreset = "harrow"\n', 2, "implement.preset"),
    ("[implement]\npreset = 3\n", 2, "implement.preset"),
    ('[implement]\nhitch = "pin"\nm = 50.0\n', 1, "implement.phi0"),  # missing: the table
    ('[implement]\nhitch = "hinge"\n', 2, "implement.hitch"),
    ('[implement]\npreset = "row-unit"\nphi0 = 0.1\nphi0_deg = 5.0\n', 4, "implement.phi0_deg"),
    # the file's own structure
    ('[implement]\npreset = "row-unit"\nmass = 3.0\n', 3, "implement.mass"),
    ('[implement]\npreset = "row-unit"\n"mass.0" = 3.0\n', 3, "implement.mass.0"),
    ('[implement]\npreset = "row-unit"\n"rollers.3.k" = 1.0\n', 3, "implement.rollers.3.k"),
    ('[implement]\npreset = "row-unit"\n"rollers.0.k" = "7e4"\n', 3, "implement.rollers.0.k"),
    ('[implement]\npreset = "row-unit"\n[[implement.rollers]]\nk = 1e5\n', 3, "implement.rollers"),
    (
        '[implement]\npreset = "row-unit"\n[[implement.rollers]]\nk = 1e5\n'
        "[[implement.rollers]]\nkk = 1\n",
        6,
        "implement.rollers[1].kk",
    ),
    ("implement = 3\n", 1, "implement"),
]

FIELD_ERRORS = [
    ('[field]\nclass = "Z"\n', 2, "field.class"),
    ('[field]\nclass = "C"\ngd0 = 1e-4\n', 1, "field"),
    ('[field]\nclass = "C"\nband = [5.0, 0.1]\n', 3, "field.band"),
    ('[field]\nclass = "C"\nw = "two"\n', 3, "field.w"),
    ('[field]\nclas = "C"\n', 2, "field.clas"),
    ("[field]\ngd0 = -1e-4\n", 2, "field.gd0"),
    ('[field]\n\nmeasured = "nowhere.csv"\n', 3, "field.measured"),
    ('[field]\nmeasured = "survey.csv"\nw = 2.0\n', 1, "field"),
]


@pytest.mark.parametrize(("text", "line", "key"), IMPLEMENT_ERRORS + FIELD_ERRORS)
@pytest.mark.parametrize("loader", [campaign, study])
def test_errors_carry_file_line_and_key(tmp_path, loader, text, line, key):
    (tmp_path / "survey.csv").write_text("0,0\n1,0.01\n")
    with pytest.raises(TillvibError) as err:
        loader(tmp_path, text)
    path = tmp_path / ("campaign.toml" if loader is campaign else "study.toml")
    assert isinstance(err.value, ParameterError)
    assert (err.value.path, err.value.line, err.value.parameter) == (str(path), line, key)


def test_a_core_error_keeps_its_value_and_fix(tmp_path):
    with pytest.raises(ParameterError) as err:
        campaign(tmp_path, '[implement]\npreset = "row-unit"\nm = -5.0\n')
    assert err.value.parameter == "implement.m" and err.value.value == "-5"
    with pytest.raises(ParameterError) as direct:
        tillvib.Implement.from_dict({**row_unit(), "m": -5.0})
    assert err.value.fix == direct.value.fix is not None


# ---------------------------------------------------------------- files that are not TOML


def not_toml(tmp_path, content: bytes, loader):
    path = tmp_path / ("campaign.toml" if loader is campaign else "study.toml")
    path.write_bytes(content)
    with pytest.raises(ParameterError) as err:
        if loader is campaign:
            load_campaign(path)
        else:
            load_study(path, "sweep")
    assert err.value.path == str(path)
    return err.value


@pytest.mark.parametrize("loader", [campaign, study])
def test_a_binary_file(tmp_path, loader):
    err = not_toml(tmp_path, bytes(range(256)) * 4, loader)
    assert err.line == 2  # byte 10 is a newline; byte 128, the first not UTF-8, follows it


@pytest.mark.parametrize("loader", [campaign, study])
def test_a_text_file_with_nul_bytes(tmp_path, loader):
    not_toml(tmp_path, b"[campaign]\nruns = 5\x00\n", loader)


@pytest.mark.parametrize("loader", [campaign, study])
def test_a_latin1_file_names_the_line(tmp_path, loader):
    err = not_toml(tmp_path, '[field]\nclass = "C"\n# Schälpflug\n'.encode("latin-1"), loader)
    assert err.line == 3


@pytest.mark.parametrize("depth", [200, 5000, 100_000])
@pytest.mark.parametrize("loader", [campaign, study])
def test_deeply_nested_values(tmp_path, loader, depth):
    text = "[implement]\nm = " + "[" * depth + "]" * depth + "\n"
    not_toml(tmp_path, text.encode(), loader)


@pytest.mark.parametrize("loader", [campaign, study])
def test_deeply_nested_tables(tmp_path, loader):
    text = "[implement]\nm = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n"
    not_toml(tmp_path, text.encode(), loader)


def test_the_example_files_load():
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples"
    c = load_campaign(examples / "campaign.toml")
    s = load_study(examples / "sweep.toml", "sweep")
    assert c.implement.to_dict() == tillvib.Implement.preset("cultivator").to_dict()
    d = row_unit()
    d["rollers"][1]["c"] = 600.0
    assert s["implement"].to_dict() == d
    assert s["field"] == c.field == tillvib.Field.iso8608("C")
    assert s["params"]["l_ab"] == pytest.approx([0.3, 0.4, 0.5, 0.6, 0.7], rel=1e-15)


def test_unquoted_dotted_paths_mean_the_quoted_ones(tmp_path):
    # TOML reads an unquoted dotted key as nested tables; the schema flattens them back
    text = PATHS.replace('"e.0"', "e.0").replace('"rollers.0.k"', "rollers.0.k")
    (ci, _), (si, _) = both(tmp_path, text)
    assert ci.to_dict() == si.to_dict() == expected_change()
    with pytest.raises(ParameterError) as err:
        campaign(tmp_path, text.replace("rollers.0.k = 70000.0", "rollers.0.k = -7.0"))
    assert (err.value.line, err.value.parameter) == (6, "implement.rollers[0].k")


def test_the_to_dict_form_of_a_field(tmp_path):
    d = tillvib.Field.psd(2e-4, 2.5, (0.1, 4.0)).to_dict()
    text = "[field]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in d.items())
    (_, cf), (_, sf) = both(tmp_path, text)
    assert cf == sf == tillvib.Field.psd(2e-4, 2.5, (0.1, 4.0))
