"""Campaign TOML files: layout, defaults, the [campaign] table, and errors that carry the
file, line and key as attributes. The [implement] and [field] tables, shared with the
study files, are tested in test_config_schema.py."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import montecarlo_double as double
import tillvib
from tillvib import ParameterError
from tillvib.config import Campaign, default_campaign, load_campaign, parse_campaign

GOOD = """\
[implement]
preset = "cultivator"
m = 61.5
phi0_deg = 20

[field]
class = "D"
w = 2.5

[campaign]
speed_kmh = 9.0
duration = 12.0
runs = 40
seed = 3
model = "linear"
tolerance = 0.025
shard_size = 8
checkpoint = "ckpt"
"""


def write(tmp_path, text, name="campaign.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_full_file(tmp_path):
    c = load_campaign(write(tmp_path, GOOD))
    assert isinstance(c, Campaign)
    expected = tillvib.Implement.preset("cultivator").to_dict()
    expected.update(m=61.5, phi0=math.radians(20))
    got = c.implement.to_dict()
    assert got.pop("phi0") == pytest.approx(expected.pop("phi0"), rel=1e-15)
    assert got == expected  # the preset, then the overrides
    assert c.field == tillvib.Field.iso8608("D", w=2.5)
    assert c.speed == pytest.approx(2.5) and c.duration == 12.0 and c.runs == 40
    assert (c.seed, c.model, c.tolerance, c.shard_size) == (3, "linear", 0.025, 8)
    assert c.checkpoint == tmp_path / "ckpt"  # relative to the file
    assert c.source == str(tmp_path / "campaign.toml")


def test_missing_sections_take_the_default_campaign():
    c = parse_campaign("[campaign]\nruns = 5\n")
    d = default_campaign()
    assert c.runs == 5
    assert c.implement.to_dict() == d.implement.to_dict()
    assert c.implement.to_dict() == tillvib.Implement.preset("row-unit").to_dict()
    assert c.field == d.field == tillvib.Field.iso8608("C")
    assert d.field.band == tillvib.field.DEFAULT_BAND
    assert d.speed == pytest.approx(12 / 3.6) and d.runs == 1000 and d.duration == 30.0
    assert d.model == "nonlinear" and d.tolerance == 0.02


def test_a_psd_field_and_a_speed_in_metres_per_second():
    c = parse_campaign("[field]\ngd0 = 1e-4\nw = 2.0\nband = [0.1, 5.0]\n[campaign]\nspeed = 3\n")
    assert c.field.gd0 == 1e-4 and c.field.band == (0.1, 5.0) and c.speed == 3.0


@pytest.mark.parametrize(
    ("text", "line", "key"),
    [
        ("[campaign]\nruns = 5\nrunz = 6\n", 3, "campaign.runz"),
        ("[campaign]\nruns = 'ten'\n", 2, "campaign.runs"),
        ("[campaign]\nruns = 2.0\n", 2, "campaign.runs"),
        ("[campaign]\n\nruns = 0\n", 3, "campaign.runs"),
        ("[campaign]\nspeed = -3.0\n", 2, "campaign.speed"),
        ("[campaign]\nduration = true\n", 2, "campaign.duration"),
        ("[campaign]\nmodel = 'quadratic'\n", 2, "campaign.model"),
        ("[campaign]\nspeed = 3.0\nspeed_kmh = 10.0\n", 3, "campaign.speed_kmh"),
        ("[campaign]\ntolerance = nan\n", 2, "campaign.tolerance"),
        ("[campaign]\nseed = -1\n", 2, "campaign.seed"),
        ("[campaign]\ncheckpoint = 3\n", 2, "campaign.checkpoint"),
        ("[campaign]\ncontrol = 1\n", 2, "campaign.control"),
        ("[campaing]\nruns = 5\n", 1, "campaing"),
        ("runs = 5\n", 1, "runs"),
        ("[campaign]\nruns = 5\n[sweep]\nspeed = 1.0\n", 3, "sweep"),
    ],
)
def test_bad_campaign_tables_carry_file_line_and_key(tmp_path, text, line, key):
    path = write(tmp_path, text)
    with pytest.raises(ParameterError) as err:
        load_campaign(path)
    assert (err.value.path, err.value.line, err.value.parameter) == (str(path), line, key)


def test_parse_campaign_names_its_source():
    with pytest.raises(ParameterError) as err:
        parse_campaign("[campaign]\nruns = 0\n", source="inline.toml")
    where = (err.value.path, err.value.line, err.value.parameter)
    assert where == ("inline.toml", 2, "campaign.runs")


def test_toml_syntax_errors_give_file_and_line(tmp_path):
    path = write(tmp_path, "[campaign]\nruns = = 5\n")
    with pytest.raises(ParameterError) as err:
        load_campaign(path)
    assert (err.value.path, err.value.line, err.value.parameter) == (str(path), 2, None)


def test_missing_file_is_a_parameter_error(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ParameterError) as err:
        load_campaign(path)
    assert (err.value.path, err.value.line) == (str(path), None)


def test_campaign_run_passes_every_setting(tmp_path, monkeypatch):
    double.install(monkeypatch)  # the engine double: this checks the plumbing only
    c = load_campaign(write(tmp_path, GOOD))
    r = c.run(progress=False, runs=6, duration=1.0)
    assert r.runs == 6 and r.model == "linear" and r.seed == 3 and r.tolerance == 0.025
    assert (tmp_path / "ckpt" / "manifest.json").exists()


def test_the_example_campaign_loads():
    example = Path(__file__).resolve().parents[1] / "examples" / "campaign.toml"
    c = load_campaign(example)
    assert c.runs >= 1
    assert c.implement.to_dict() != tillvib.Implement.preset("row-unit").to_dict()
