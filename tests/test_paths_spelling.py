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


@pytest.mark.parametrize(
    ("given", "parts"),
    [
        ("rollers[1][0]", ["rollers", "1", "0"]),
        ("a[x].b", ["a[x]", "b"]),  # only a bracketed number is an index
        ("a[]", ["a[]"]),
        ("a[12]b", ["a", "12b"]),
        ("[3]", ["", "3"]),
        ("a[1", ["a[1"]),
    ],
)
def test_the_parser_reads_brackets_as_the_regex_it_replaces_did(given, parts):
    # the rule it replaces, written out independently: \[(\d+)\] -> .\1, then split
    import re

    assert parse(given) == parts == re.sub(r"\[(\d+)\]", r".\1", given).split(".")


def test_the_checkpoint_names_differences_by_the_one_spelling(tmp_path):
    """A checkpoint refused for other parameters names each difference by its path in
    the one spelling (tillvib.paths.flatten), an entry of a list included."""
    from tillvib.checkpoint import Checkpoint, differences

    old = {"implement": ROW.to_dict(), "field": {"band": [0.05, 10.0]}}
    new = {
        "implement": with_params(ROW, {"rollers[1].k": 12345.0}).to_dict(),
        "field": {"band": [0.05, 8.0]},
    }
    lines = differences(old, new)
    assert any(line.startswith("implement.rollers.1.k: checkpoint has ") for line in lines)
    assert any(line.startswith("field.band.1: checkpoint has 10.0") for line in lines)
    assert all("[" not in line.split(":")[0] for line in lines)
    Checkpoint(tmp_path, old).close()
    with pytest.raises(tillvib.ParameterError, match=r"implement\.rollers\.1\.k: checkpoint has"):
        Checkpoint(tmp_path, new)


def test_a_checkpoint_manifest_of_the_previous_release_still_resumes(tmp_path):
    """The manifest's layout and hash are unchanged: a manifest as the previous code wrote
    it (its hash computed here from its definition, SHA-256 of the sorted compact JSON) is
    accepted for the same parameters."""
    import hashlib
    import json

    from tillvib.checkpoint import MANIFEST, Checkpoint

    params = {"implement": ROW.to_dict(), "campaign": {"runs": 3, "seed": 1}}
    text = json.dumps(params, sort_keys=True, separators=(",", ":"))
    body = {
        "tillvib_version": tillvib.__version__,
        "parameter_hash": hashlib.sha256(text.encode()).hexdigest(),
        "parameters": json.loads(text),
    }
    (tmp_path / MANIFEST).write_text(json.dumps(body, indent=2, sort_keys=True))
    Checkpoint(tmp_path, params).close()  # accepted: no error
