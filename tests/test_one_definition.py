"""One question, one number (issue 12): the analytic RMS depth deviation of one
implement at one speed over one field is the same — to 1e-12 relative — whether the
field is given as a class letter, a table, a :class:`tillvib.Field`, a campaign TOML or
a study TOML, and whichever entry point answers: ``depth_rms``, ``sweep``,
``optimize``'s start value, ``sensitivity``'s nominal value, ``monte_carlo``'s
``analytic_sigma`` and the CLI's ``report.json``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import tillvib
from tillvib.cli import main
from tillvib.config import load_campaign
from tillvib.design.config import load_study

ROW = tillvib.Implement.preset("row-unit")
SPEED = 3.0

FORMS = {
    "letter": "C",
    "table": {"class": "C"},
    "gd0 table": {"gd0": 256e-6, "w": 2.0, "band": [0.05, 10.0]},
    "Field": tillvib.Field.iso8608("C"),
    "Field.psd": tillvib.Field.psd(256e-6, 2.0, (0.05, 10.0)),
}

CAMPAIGN = """
[implement]
preset = "row-unit"
[field]
class = "C"
[campaign]
speed = 3.0
duration = 2.0
runs = 2
seed = 0
model = "linear"
"""

STUDY = """
[implement]
preset = "row-unit"
[field]
class = "C"
[sweep]
speed = 3.0
metric = ["rms_depth_deviation"]
[sweep.params]
l_ab = [{l_ab}]
"""


@pytest.fixture(scope="module")
def reference() -> float:
    return ROW.depth_rms(SPEED, tillvib.Field.iso8608("C"))


def close(x: float, ref: float) -> bool:
    return math.isfinite(x) and abs(x - ref) <= 1e-12 * ref


@pytest.mark.parametrize("form", FORMS)
def test_every_form_and_entry_point_gives_the_same_sigma(form, reference):
    field = FORMS[form]
    l_ab = ROW.to_dict()["l_ab"]
    answers = {
        "depth_rms": ROW.depth_rms(SPEED, field),
        "sqrt(depth_variance)": math.sqrt(ROW.depth_variance(SPEED, field)),
        "variance().depth_rms": ROW.variance(SPEED, field).depth_rms,
        "sweep": float(
            tillvib.sweep(ROW, {"l_ab": [l_ab]}, field, SPEED, metric="rms_depth_deviation")[
                "rms_depth_deviation"
            ][0]
        ),
        "optimize start": tillvib.optimize(
            ROW, {"l_ab": (0.5 * l_ab, 2.0 * l_ab)}, field, SPEED, starts=0, maxiter=1
        ).start_objective,
        "sensitivity nominal": tillvib.sensitivity(ROW, field, SPEED, params=["l_ab"]).nominal,
        "monte_carlo analytic_sigma": tillvib.monte_carlo(
            ROW, field, SPEED, 1.0, 2, model="linear", progress=False
        ).analytic_sigma(),
    }
    wrong = {k: v for k, v in answers.items() if not close(v, reference)}
    assert not wrong, f"reference {reference!r}: {wrong}"


def test_campaign_and_study_files_mean_the_same_field(tmp_path: Path, reference):
    campaign_file = tmp_path / "campaign.toml"
    campaign_file.write_text(CAMPAIGN, encoding="utf-8")
    study_file = tmp_path / "study.toml"
    study_file.write_text(STUDY.format(l_ab=ROW.to_dict()["l_ab"]), encoding="utf-8")
    campaign = load_campaign(campaign_file)
    study = load_study(study_file, "sweep")
    assert campaign.field == study["field"] == tillvib.Field.iso8608("C")
    assert close(campaign.implement.depth_rms(campaign.speed, campaign.field), reference)
    # the CLI's report.json carries the same analytic σ
    out = tmp_path / "out"
    assert main(["montecarlo", str(campaign_file), "--out", str(out), "--no-plot"]) == 0
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert close(report["statistics"]["linear_reference"]["analytic_sigma"], reference)
    # and the sweep command's table
    csv_out = tmp_path / "sweep.csv"
    assert main(["sweep", str(study_file), "--csv", str(csv_out)]) == 0
    header, row = csv_out.read_text(encoding="utf-8").splitlines()[:2]
    value = float(row.split(",")[header.split(",").index("rms_depth_deviation")])
    assert close(value, reference)  # the CSV keeps every digit
