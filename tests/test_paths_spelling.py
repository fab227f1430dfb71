"""One spelling of parameter paths (issue 20, part 3): dotted is canonical, the indexed
spelling of the core's messages and TOML array tables is accepted on input."""

from __future__ import annotations

import pytest

import tillvib
from tillvib.design.paths import canonical_path, flatten, get_param, parse, with_params

ROW = tillvib.Implement.preset("row-unit")


@pytest.mark.parametrize(
    ("given", "canonical"),
    [
        ("l_ab", "l_ab"),
        ("rollers.1.k", "rollers.1.k"),
        ("rollers[1].k", "rollers.1.k"),
        ("implement.rollers[0].r", "implement.rollers.0.r"),
        ("e.0", "e.0"),
        ("e[0]", "e.0"),
    ],
)
def test_both_spellings_parse_to_the_canonical_one(given, canonical):
    assert canonical_path(given) == canonical
    assert parse(given) == canonical.split(".")


def test_both_spellings_name_the_same_parameter():
    d = ROW.to_dict()
    for j in (0, 1):
        for name in ("k", "r", "c"):
            assert get_param(ROW, f"rollers[{j}].{name}") == d["rollers"][j][name]
            assert get_param(ROW, f"rollers.{j}.{name}") == d["rollers"][j][name]
    stiffer = with_params(ROW, {"rollers[1].k": 2 * d["rollers"][1]["k"]})
    assert stiffer.to_dict()["rollers"][1]["k"] == 2 * d["rollers"][1]["k"]
    assert stiffer.to_dict()["rollers"][0] == d["rollers"][0]


def test_flatten_gives_every_leaf_by_its_canonical_path():
    d = ROW.to_dict()
    flat = flatten(d)
    assert flat["rollers.1.k"] == d["rollers"][1]["k"]
    assert flat["e.1"] == d["e"][1]
    assert all("[" not in key for key in flat)
    # every leaf path reads back through get_param, in either spelling
    for path, value in flat.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            assert get_param(d, path) == value
    assert flatten({"a": [1, {"b": 2}]}, "x") == {"x.a.0": 1, "x.a.1.b": 2}


def test_the_indexed_spelling_and_a_flattening_that_keeps_lists_whole():
    from tillvib.design.paths import indexed_path

    assert indexed_path("implement.rollers.1.k") == "implement.rollers[1].k"
    assert indexed_path("implement.rollers[1].k") == "implement.rollers[1].k"
    assert canonical_path(indexed_path("rollers.0.r")) == "rollers.0.r"
    table = {"m": 1.0, "rollers": [{"k": 2.0}], "e": {"0": 0.1}}
    assert flatten(table, lists=False) == {"m": 1.0, "rollers": [{"k": 2.0}], "e.0": 0.1}
