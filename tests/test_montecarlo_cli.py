"""``tillvib run`` and ``tillvib montecarlo`` as a user calls them, on a tiny campaign
(with the engine double; test_montecarlo_engine.py runs the real engine)."""

from __future__ import annotations

import json

import pytest

import montecarlo_double as double
from tillvib.cli import main
from tillvib.montecarlo import MonteCarloResult

TINY = """\
[implement]
preset = "row-unit"
[field]
class = "C"
[campaign]
speed_kmh = 12.0
duration = 1.0
runs = 6
model = "nonlinear"
"""


@pytest.fixture(autouse=True)
def engine(monkeypatch):
    double.install(monkeypatch)


def test_run_writes_the_report(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for words in (
        "Static equilibrium",
        "Modes",
        "95 % Student t",
        "Analytic linear σ",
        "run-steps/s",
        "report.json",
    ):
        assert words in text, words
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["statistics"]["campaign"]["runs"] == 6
    assert report["parameters"]["campaign"]["speed"] == pytest.approx(12 / 3.6)
    assert (out / "report.png").stat().st_size > 10_000
    assert "Control variates (control-variate (regression) estimator" in text
    assert "variance reduction x" in text
    cv = report["statistics"]["control_variates"]
    assert cv["enabled"] and cv["rms_depth_deviation"]["method"] == "control variate"


def test_no_control_on_the_command_line_and_in_the_file(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY, encoding="utf-8")
    assert main(["run", str(config), "--out", str(tmp_path / "a"), "--no-control"]) == 0
    assert "Control variates: off (the campaign ran with control=False)" in capsys.readouterr().out
    config.write_text(TINY + "control = false\n", encoding="utf-8")
    out = tmp_path / "b"
    assert main(["montecarlo", str(config), "--out", str(out), "--no-plot"]) == 0
    saved = MonteCarloResult.load(out / "result.npz")
    assert saved.control is False and saved.parameters["campaign"]["control"] is False


def test_montecarlo_with_options_and_checkpoint(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY, encoding="utf-8")
    out = tmp_path / "out"
    ckpt = tmp_path / "ckpt"
    args = [
        "montecarlo",
        str(config),
        "--runs",
        "5",
        "--seed",
        "4",
        "--shard-size",
        "2",
        "--checkpoint",
        str(ckpt),
        "--out",
        str(out),
        "--no-plot",
        "--model",
        "linear",
    ]
    assert main(args) == 0
    first = MonteCarloResult.load(out / "result.npz")
    assert (first.runs, first.seed, first.model) == (5, 4, "linear")
    assert len(list(ckpt.glob("shard-*.npz"))) == 3
    assert main(args) == 0  # resumes from the checkpoint: nothing left to compute
    assert MonteCarloResult.load(out / "result.npz").computed_runs == 0


def test_bad_config_is_a_message_and_exit_code_1(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text("[campaign]\nruns = -1\n", encoding="utf-8")
    assert main(["run", str(config), "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "bad.toml, line 2: parameter `campaign.runs` = -1 is invalid: must be >= 1" in err
