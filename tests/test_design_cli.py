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
metric = ["rms_depth_deviation", "liftoff_fraction_max"]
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
        metric=["rms_depth_deviation", "liftoff_fraction_max"],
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


def line_of(text, needle):
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


@pytest.mark.parametrize(
    ("kind", "edit", "needle", "key"),
    [
        ("sweep", ("[sweep]\n", "[sweep]\nspeeed = 2.0\n"), "speeed", "sweep.speeed"),
        ("sweep", ("speed_kmh = 7.2\n", "speed_kmh = -7.2\n"), "speed_kmh", "sweep.speed_kmh"),
        ("sweep", ("speed_kmh = 7.2\n", ""), "[sweep]", "sweep.speed"),
        ("sweep", ('metric = ["rms', 'metric = ["rms_dept", "rms'), "metric", "sweep.metric"),
        ("sweep", ("[sweep]\n", "[sweep]\nruns = 3\n"), "runs", "sweep.runs"),
        ("sweep", ("[sweep]\n", '[sweep]\nmethod = "exact"\n'), "method", "sweep.method"),
        (
            "sweep",
            ("[sweep.params]\n", '[sweep.params]\n"rollers.3.k" = [1.0]\n'),
            "rollers.3.k",
            "sweep.params.rollers.3.k",
        ),
        ("sweep", ("num = 3}", "num = 3, step = 1}"), "step", "sweep.params.l_ab.step"),
        ("sweep", ("num = 3}", "num = 0}"), "num = 0", "sweep.params.l_ab.num"),
        ("sweep", ("h_a = [0.5, 0.6]", "h_a = [0.5, 'x']"), "h_a", "sweep.params.h_a[1]"),
        ("sweep", ('csv = "s.csv"', "csv = 1"), "csv", "sweep.csv"),
        ("sweep", ('class = "C"', 'class = "Z"'), "class", "field.class"),
        ("sweep", ("70000.0", "-1.0"), "rollers.0.k", "implement.rollers[0].k"),
        (
            "optimize",
            ("min_load_share", "min_load_sharing"),
            "min_load",
            "optimize.constraints.min_load_sharing",
        ),
        (
            "optimize",
            ("[10000, 60000]", "[60000, 10000]"),
            "rollers.1.k",
            "optimize.bounds.rollers.1.k",
        ),
        ("optimize", ("[10000, 60000]", "[10000]"), "rollers.1.k", "optimize.bounds.rollers.1.k"),
        (
            "optimize",
            ("[optimize]\n", '[optimize]\nobjective = "speed"\n'),
            "objective",
            "optimize.objective",
        ),
        ("optimize", ("[optimize]\n", "[optimize]\nstarts = -1\n"), "starts", "optimize.starts"),
    ],
)
def test_study_errors_carry_file_line_and_key(tmp_path, kind, edit, needle, key):
    from tillvib.design.config import load_study

    text = textwrap.dedent(SWEEP if kind == "sweep" else OPTIMIZE).replace(*edit, 1)
    assert text != textwrap.dedent(SWEEP if kind == "sweep" else OPTIMIZE)
    path = write(tmp_path, text)
    with pytest.raises(tillvib.ParameterError) as err:
        load_study(path, kind)
    assert (err.value.path, err.value.line, err.value.parameter) == (
        str(path),
        line_of(text, needle),
        key,
    )


@pytest.mark.parametrize("kind", ["sweep", "optimize"])
def test_a_study_file_without_its_table(tmp_path, kind):
    from tillvib.design.config import load_study

    path = write(tmp_path, '[implement]\npreset = "row-unit"\n')
    with pytest.raises(tillvib.ParameterError) as err:
        load_study(path, kind)
    assert (err.value.path, err.value.line, err.value.parameter) == (str(path), None, kind)
