"""``tillvib sweep`` and ``tillvib optimize`` from study files (issue 7)."""

from __future__ import annotations

import textwrap

import pytest

import tillvib
from tillvib.cli import main

SWEEP = """
[implement]
preset = "row-unit"
"rollers.0.k" = 70000.0
[field]
class = "C"
[sweep]
speed_kmh = 7.2
metric = ["rms_depth_deviation", "liftoff_share"]
csv = "s.csv"
plot = "s.png"
[sweep.params]
l_ab = {start = 0.3, stop = 0.9, num = 3}
h_a = [0.5, 0.6]
"""

OPTIMIZE = """
[implement]
preset = "row-unit"
[field]
gd0 = 2.56e-4
band = [0.011, 2.83]
[optimize]
speed = 2.0
output = "opt.toml"
[optimize.bounds]
"rollers.1.k" = [10000, 60000]
[optimize.constraints]
min_load_share = 0.3
"""


def write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_sweep_command_prints_table_and_writes_files(tmp_path, capsys):
    path = write(tmp_path, SWEEP)
    assert main(["sweep", str(path)]) == 0
    out = capsys.readouterr().out
    assert "rms_depth_deviation" in out and "6 points, 3 valid" in out
    assert "lifted at equilibrium" in out  # h_a = 0.6 lifts the rollers
    assert (tmp_path / "s.csv").read_text().count("\n") == 7
    assert (tmp_path / "s.png").stat().st_size > 5000
    # the table is the API's, over the field the file means
    table = tillvib.sweep(
        tillvib.design.with_params(tillvib.Implement.preset("row-unit"), {"rollers.0.k": 7e4}),
        {"l_ab": [0.3, 0.6, 0.9], "h_a": [0.5, 0.6]},
        tillvib.Field.iso8608("C"),  # [field] class = "C": the one ISO 8608 class C
        2.0,
        metric=["rms_depth_deviation", "liftoff_share"],
    )
    assert f"{table['rms_depth_deviation'][0]:.6g}" in out


def test_optimize_command(tmp_path, capsys):
    path = write(tmp_path, OPTIMIZE)
    assert main(["optimize", str(path)]) == 0
    out = capsys.readouterr().out
    assert "rollers.1.k = 25714.3" in out and "active constraints: load_share >= 0.3" in out
    opt = tillvib.Implement.from_toml(tmp_path / "opt.toml")
    assert opt.to_dict()["rollers"][1]["k"] == pytest.approx(0.3 / 0.7 * 60000, rel=1e-6)


@pytest.mark.parametrize(
    ("edit", "named"),
    [
        (("[sweep]\n", "[sweep]\nspeeed = 2.0\n"), "sweep.speeed"),
        (("[field]\n", "[field]\nclas = 'C'\n"), "clas"),
        (('preset = "row-unit"\n', 'preset = "row-unit"\nl_abb = 1.0\n'), "l_abb"),
        (("[sweep.params]\n", '[sweep.params]\n"rollers.3.k" = [1.0]\n'), "rollers.3"),
        (("[implement]", "[implements]\nx=1\n[implement]"), "implements"),
        (("num = 3}", "num = 3, step = 1}"), "step"),
    ],
)
def test_unknown_keys_are_errors_naming_the_key(tmp_path, capsys, edit, named):
    path = write(tmp_path, SWEEP.replace(*edit, 1))
    assert main(["sweep", str(path)]) == 1
    err = capsys.readouterr().err
    assert named in err and "error" in err


def test_optimize_unknown_constraint_and_bad_toml(tmp_path, capsys):
    path = write(tmp_path, OPTIMIZE.replace("min_load_share", "min_load_sharing"))
    assert main(["optimize", str(path)]) == 1
    assert "min_load_sharing" in capsys.readouterr().err
    path = write(tmp_path, "[implement\n", "bad.toml")
    assert main(["optimize", str(path)]) == 1
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["optimize", str(tmp_path / "missing.toml")]) == 1
    assert "no such file" in capsys.readouterr().err


def test_sweep_command_montecarlo(tmp_path, capsys):
    text = SWEEP.replace("[sweep]\n", '[sweep]\nmethod = "montecarlo"\nruns = 3\nduration = 4.0\n')
    text = text.replace("h_a = [0.5, 0.6]", "h_a = [0.5]").replace("num = 3", "num = 2")
    path = write(tmp_path, text)
    assert main(["sweep", str(path)]) == 0
    out = capsys.readouterr().out
    assert "rms_depth_deviation_ci_low" in out and "2 points, 2 valid" in out
