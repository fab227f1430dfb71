"""Paired comparisons over common random numbers (issue 14, item 4): ``tillvib.compare``,
``tillvib compare`` and the paired differences of ``sweep(method="montecarlo")``.

The truth of the coverage test is the linear model's analytic σ at two speeds
(``Implement.variance(speed, field).depth_rms``). The linear engine's RMS matches it to
within 3 standard errors of 48 runs of 20 s (tests/test_montecarlo_engine.py); measured
on 20 000 runs of 10 s per side (seed 777, row-unit, class C, 2 and 3 m/s), the engine's
difference σ(3) − σ(2) is 0.2571 mm against 0.2579 mm analytic: a gap of 0.8 µm,
1.4 standard errors of that long campaign, against a paired standard error of about
20 µm for the small campaigns below. Using it as the truth shifts their coverage by far
less than the test's 90–99 % window.
"""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest
from scipy import stats

import tillvib
from test_hostile_inputs import HOSTILE
from tillvib import ParameterError, campaign_stats
from tillvib.cli import main
from tillvib.compare import FIGURES, Comparison, paired
from tillvib.design.paths import with_params
from tillvib.montecarlo import monte_carlo

ROW = tillvib.Implement.preset("row-unit")
FIELD = tillvib.Field.iso8608("C")
Z = 1.959963984540054  # the normal 97.5 % quantile


# ---------------------------------------------------------------- the statistics


def test_paired_mean_difference_is_the_paired_t_interval():
    """Against scipy's paired t test (ttest_rel) and Welch's unpaired one (ttest_ind)."""
    rng = np.random.default_rng(4)
    common = rng.normal(size=12)
    a = 3.0 + common + 0.2 * rng.normal(size=12)
    b = 3.5 + common + 0.2 * rng.normal(size=12)
    p = campaign_stats.paired_mean_difference(a, b)
    ci = stats.ttest_rel(b, a).confidence_interval(0.95)
    assert p.difference.estimate == pytest.approx(np.mean(b - a), rel=1e-12)
    assert (p.difference.low, p.difference.high) == pytest.approx((ci.low, ci.high), rel=1e-12)
    welch = stats.ttest_ind(b, a, equal_var=False).confidence_interval(0.95)
    assert (p.unpaired.low, p.unpaired.high) == pytest.approx((welch.low, welch.high), rel=1e-12)
    assert p.correlation == pytest.approx(stats.pearsonr(a, b).statistic, rel=1e-12)
    assert p.width_ratio < 0.5  # strongly correlated sides


def test_paired_rms_difference_by_the_delta_method():
    """The delta-method variance written the other way round: the gradient of
    √m̄_b − √m̄_a against the sample covariance matrix of the paired mean squares."""
    rng = np.random.default_rng(9)
    common = rng.gamma(20.0, size=10)
    ra = np.sqrt(common * (1 + 0.05 * rng.normal(size=10)))
    rb = np.sqrt(1.3 * common * (1 + 0.05 * rng.normal(size=10)))
    p = campaign_stats.paired_rms_difference(ra, rb)
    ma, mb = ra**2, rb**2
    d = math.sqrt(mb.mean()) - math.sqrt(ma.mean())
    grad = np.array([-1 / (2 * math.sqrt(ma.mean())), 1 / (2 * math.sqrt(mb.mean()))])
    var = grad @ np.cov(np.vstack([ma, mb])) @ grad / ma.size
    half = stats.t.ppf(0.975, ma.size - 1) * math.sqrt(var)
    assert p.difference.estimate == pytest.approx(d, rel=1e-12)
    assert (p.difference.low, p.difference.high) == pytest.approx((d - half, d + half), rel=1e-9)
    # each side is the campaign's own pooled RMS interval
    assert p.a == campaign_stats.rms_interval(ra) and p.b == campaign_stats.rms_interval(rb)
    se_u = math.sqrt(np.var(ma, ddof=1) / (4 * ma.mean()) + np.var(mb, ddof=1) / (4 * mb.mean()))
    assert p.unpaired.stderr == pytest.approx(se_u / math.sqrt(ma.size), rel=1e-12)


def test_a_fraction_no_run_shows_is_bounded_not_zero():
    """Neither side exceeds a 1 m tolerance: the difference is 0 within ±(Wilson upper
    bound of 0 of R runs) = ±z²/(R + z²), not the collapsed [0, 0]."""
    c = tillvib.compare(
        {"speed": 2.0},
        {"speed": 3.0},
        implement=ROW,
        field=FIELD,
        duration=4.0,
        runs=16,
        seed=2,
        model="linear",
        tolerance=1.0,
        figures=["exceedance_fraction"],
    )
    d = c["exceedance_fraction"].difference
    bound = Z**2 / (16 + Z**2)
    assert d.estimate == 0.0 and (d.low, d.high) == pytest.approx((-bound, bound), rel=1e-12)


# ---------------------------------------------------------------- the campaigns


def test_paired_interval_of_two_speeds_covers_the_truth():
    """200 small linear campaigns (8 runs of 4 s per side, both speeds over the same runs
    of each seed): the paired 95 % interval of σ(3 m/s) − σ(2 m/s) should cover the
    analytic difference in 95 % of them; Binomial(200, 0.95) lies in 180–198 with
    probability > 0.99. The test can fail: the unpaired interval over these campaigns
    covers the truth in about 99.5 % (measured 995 of 1000; it ignores the positive
    correlation), and 1000 campaigns gave 950 for the paired one."""
    truth = ROW.variance(3.0, FIELD).depth_rms - ROW.variance(2.0, FIELD).depth_rms
    covered = 0
    for seed in range(200):
        c = tillvib.compare(
            {"speed": 2.0},
            {"speed": 3.0},
            implement=ROW,
            field=FIELD,
            duration=4.0,
            runs=8,
            seed=5000 + seed,
            model="linear",
            figures=["rms_depth_deviation"],
        )
        covered += c["rms_depth_deviation"].difference.contains(truth)
    assert 180 <= covered <= 198, covered


def test_nonlinear_paired_intervals_cover_a_long_campaigns_difference():
    """The nonlinear model has no analytic answer: the truth is one long paired campaign
    (2000 runs of 4 s per side, seed 99999; its standard errors are 1/16 of the small
    campaigns' paired ones, so using it as the truth moves their coverage by < 0.5 %).
    200 small campaigns of 8 runs (seeds 20000…) at 2 and 3 m/s: each figure's paired
    interval should cover it in 180–198 of them (Binomial(200, 0.95), > 0.99 each).
    Measured: 190 (RMS), 188 (rear lift-off share), 189 (mean max |Δh|); the unpaired
    intervals covered 199, 200 and 196."""
    figures = ["rms_depth_deviation", "liftoff_fraction_rear", "max_abs_depth_deviation"]
    kw = dict(implement=ROW, field=FIELD, duration=4.0, figures=figures)
    long = tillvib.compare({"speed": 2.0}, {"speed": 3.0}, runs=2000, seed=99999, **kw)
    covered = dict.fromkeys(figures, 0)
    for seed in range(200):
        c = tillvib.compare({"speed": 2.0}, {"speed": 3.0}, runs=8, seed=20000 + seed, **kw)
        for f in figures:
            covered[f] += c[f].difference.contains(long[f].difference.estimate)
    assert all(180 <= n <= 198 for n in covered.values()), covered


@pytest.fixture(scope="module")
def link_lengths() -> Comparison:
    """Two nearby link lengths (0.40 and 0.42 m), nonlinear, over the same runs."""
    longer = with_params(ROW, {"l_ab": 0.42})
    return tillvib.compare(
        {"implement": ROW},
        {"implement": longer},
        field=FIELD,
        speed=3.0,
        duration=4.0,
        runs=16,
        seed=3,
    )


def test_pairing_narrows_the_interval_of_nearby_designs(link_lengths):
    d = link_lengths["rms_depth_deviation"]
    assert d.correlation > 0.99
    assert d.width_ratio < 0.1, d  # measured 0.005: 200 times narrower
    assert d.unpaired.low < d.difference.low < d.difference.high < d.unpaired.high
    # the sides' own intervals overlap almost entirely, yet the difference is resolved
    assert d.a.contains(d.b.estimate) and d.b.contains(d.a.estimate)
    assert link_lengths.changed == {"implement.l_ab": (0.4, 0.42)}


def test_each_side_is_the_plain_campaign(link_lengths):
    again = monte_carlo(ROW, FIELD, 3.0, 4.0, 16, seed=3, progress=False)
    for key in ("run", "rms_depth_deviation", "liftoff_fraction"):
        assert np.array_equal(link_lengths.a.table[key], again.table[key])
    s = again.summary()

    def numbers(e):
        return (e.estimate, e.low, e.high, e.stderr)

    assert numbers(link_lengths["rms_depth_deviation"].a) == numbers(s.pooled_rms)
    assert numbers(link_lengths["exceedance_fraction"].a) == numbers(s.exceedance_fraction)
    front = s.rollers["front"].liftoff_fraction
    assert numbers(link_lengths["liftoff_fraction_front"].a) == numbers(front)


def test_result_object(link_lengths):
    assert link_lengths.figures == list(FIGURES)
    text = link_lengths.summary()
    assert "implement.l_ab: a = 0.4, b = 0.42" in text
    assert all(name in text for name in FIGURES)
    assert "rms_depth_deviation" in repr(link_lengths) and "width ratio" in repr(link_lengths)
    doc = json.loads(json.dumps(link_lengths.to_dict()))
    assert doc["runs"] == 16 and doc["seed"] == 3
    assert set(doc["figures"]) == set(FIGURES)
    rms = doc["figures"]["rms_depth_deviation"]
    assert rms["difference"]["estimate"] == link_lengths["rms_depth_deviation"].difference.estimate
    # finished campaigns compare the same way
    again = tillvib.compare(link_lengths.a, link_lengths.b, figures=["rms_depth_deviation"])
    assert again["rms_depth_deviation"] == link_lengths["rms_depth_deviation"]


def test_a_side_beside_a_finished_campaign_starts_from_its_settings(link_lengths):
    c = tillvib.compare(link_lengths.a, {"speed": 2.0}, figures=["mean_depth_deviation"])
    assert c.changed == {"campaign.speed": (3.0, 2.0)}
    assert c.b.runs == 16 and c.b.seed == 3 and c.b.duration == 4.0


# ---------------------------------------------------------------- hostile inputs


def _side(**kw):
    return {"implement": ROW, "field": FIELD, "speed": 2.0, "duration": 1.0, **kw}


@pytest.mark.parametrize(
    ("a", "b", "kw", "parameter"),
    [
        (_side(runs=4), _side(runs=5), {}, "b.runs"),
        (_side(), _side(seed=1), {"runs": 4}, "b.seed"),
        (_side(seed=1), {}, {"runs": 4}, "a.seed"),
        (_side(), _side(), {}, "runs"),
        (_side(), _side(sped=3.0), {"runs": 4}, "b.sped"),
        (_side(), _side(), {"runs": 4, "figures": ["rms"]}, "figures"),
        (_side(), _side(speed=-1.0), {"runs": 4}, "b.speed"),
        ({"speed": 2.0}, {"speed": 3.0}, {"runs": 4}, "a.implement"),
        (_side(), 3.0, {"runs": 4}, "b"),
        (_side(), _side(), {"runs": 4, "nonsense": 1}, "nonsense"),
    ],
)
def test_hostile_inputs_name_the_parameter(a, b, kw, parameter):
    with pytest.raises(ParameterError) as err:
        tillvib.compare(a, b, **kw)
    assert err.value.parameter == parameter, err.value
    assert err.value.fix


def test_finished_campaigns_of_other_runs_are_refused(link_lengths):
    fewer = monte_carlo(ROW, FIELD, 3.0, 4.0, 8, seed=3, progress=False)
    with pytest.raises(ParameterError) as err:
        paired(link_lengths.a, fewer)
    assert err.value.parameter == "b.runs" and "runs=16" in err.value.fix
    other = monte_carlo(ROW, FIELD, 3.0, 4.0, 16, seed=4, progress=False)
    with pytest.raises(ParameterError) as err:
        tillvib.compare(link_lengths.a, other)
    assert err.value.parameter == "b.seed" and "run it again with seed=3" in err.value.fix
    with pytest.raises(ParameterError) as err:
        tillvib.compare(link_lengths.a, link_lengths.b, runs=8)
    assert err.value.parameter == "runs" and "finished campaigns" in err.value.fix
    with pytest.raises(ParameterError) as err:
        link_lengths["nope"]
    assert err.value.parameter == "figure"


# ---------------------------------------------------------------- the command line

CAMPAIGN = """
[implement]
preset = "row-unit"
[field]
class = "C"
[campaign]
speed = 2.0
duration = 2.0
runs = {runs}
seed = 1
model = "linear"
"""


def write(tmp_path, name, runs=6):
    path = tmp_path / name
    path.write_text(textwrap.dedent(CAMPAIGN.format(runs=runs)))
    return path


def test_cli_one_file_with_a_speed_pair(tmp_path, capsys):
    path = write(tmp_path, "a.toml")
    out = tmp_path / "cmp.json"
    code = main(["compare", str(path), "--speed", "2.0,3.0", "--json", str(out), "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert "campaign.speed: a = 2.0, b = 3.0" in text and "rms_depth_deviation" in text
    doc = json.loads(out.read_text())
    api = tillvib.compare(
        {"speed": 2.0},
        {"speed": 3.0},
        implement=ROW,
        field=FIELD,
        duration=2.0,
        runs=6,
        seed=1,
        model="linear",
    )
    assert doc["figures"] == json.loads(json.dumps(api.to_dict()))["figures"]


def test_cli_two_files_and_a_parameter_pair(tmp_path, capsys):
    a, b = write(tmp_path, "a.toml"), write(tmp_path, "b.toml")
    code = main(
        [
            "compare",
            str(a),
            str(b),
            "--set",
            "l_ab=0.40,0.42",
            "--figures",
            "rms_depth_deviation,liftoff_fraction_rear",
            "--no-progress",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "implement.l_ab: a = 0.4, b = 0.42" in text
    assert "liftoff_fraction_rear" in text and "max_abs_depth_deviation" not in text


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["{a}"], "second file"),
        (["{a}", "{b6}", "--speed", "2.0"], "--speed"),
        (["{a}", "--speed", "2.0,x"], "--speed"),
        (["{a}", "{b8}"], "campaign.runs"),
        (["{a}", "--speed", "2,3", "--figures", "rms"], "figures"),
        (["{a}", "--set", "l_abc=0.4,0.5"], "l_abc"),
        (["{a}", "{missing}"], "missing.toml"),
        (["{a}", "{a}", "--runs", "0"], "runs"),
    ],
)
def test_cli_refusals_are_one_line(tmp_path, capsys, args, words):
    files = {"a": write(tmp_path, "a.toml"), "b6": write(tmp_path, "b6.toml")}
    files["b8"] = write(tmp_path, "b8.toml", runs=8)
    files["missing"] = tmp_path / "missing.toml"
    argv = ["compare", *(x.format(**files) for x in args), "--no-progress"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err, err
    if words == "campaign.runs":
        assert "b8.toml" in err


# ---------------------------------------------------------------- the sweep


def test_montecarlo_sweep_reports_paired_differences_from_the_reference_point():
    table = tillvib.sweep(
        ROW,
        {"l_ab": [0.40, 0.42]},
        FIELD,
        3.0,
        method="montecarlo",
        metric=["rms_depth_deviation", "liftoff_fraction_rear"],
        runs=16,
        duration=4.0,
        seed=3,
    )
    assert list(table["reference"]) == [True, False]
    for m in ("rms_depth_deviation", "liftoff_fraction_rear"):
        assert (table[f"{m}_diff"][0], table[f"{m}_diff_ci_low"][0]) == (0.0, 0.0)
    # the same numbers as a paired comparison of the two points over the same runs
    c = tillvib.compare(
        {"implement": ROW},
        {"implement": with_params(ROW, {"l_ab": 0.42})},
        field=FIELD,
        speed=3.0,
        duration=4.0,
        runs=16,
        seed=3,
    )
    for m, figure in (
        ("rms_depth_deviation", "rms_depth_deviation"),
        ("liftoff_fraction_rear", "liftoff_fraction_rear"),
    ):
        d = c[figure]
        assert table[m][1] == d.b.estimate and table[f"{m}_ci_high"][1] == d.b.high
        assert table[f"{m}_diff"][1] == d.difference.estimate
        assert table[f"{m}_diff_ci_low"][1] == d.difference.low
        assert table[f"{m}_diff_ci_high"][1] == d.difference.high
        assert table[f"{m}_diff_width_ratio"][1] == d.width_ratio < 0.2


def test_montecarlo_sweep_of_an_invalid_reference_uses_the_first_valid_point():
    table = tillvib.sweep(
        ROW,
        {"h_a": [0.6, 0.2]},  # h_a = 0.6 lifts the rollers at equilibrium
        FIELD,
        3.0,
        method="montecarlo",
        metric=["rms_depth_deviation"],
        runs=4,
        duration=2.0,
    )
    assert list(table["valid"]) == [False, True]
    assert list(table["reference"]) == [False, True]
    assert math.isnan(table["rms_depth_deviation_diff"][0])
    assert table["rms_depth_deviation_diff"][1] == 0.0


def test_sweep_cli_csv_has_the_paired_columns(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(
        textwrap.dedent(
            """
            [implement]
            preset = "row-unit"
            [field]
            class = "C"
            [sweep]
            speed = 3.0
            method = "montecarlo"
            metric = ["rms_depth_deviation"]
            runs = 4
            duration = 2.0
            csv = "s.csv"
            [sweep.params]
            l_ab = [0.40, 0.42]
            """
        )
    )
    assert main(["sweep", str(study)]) == 0
    header = (tmp_path / "s.csv").read_text().splitlines()[0].split(",")
    for column in (
        "reference",
        "rms_depth_deviation_diff",
        "rms_depth_deviation_diff_ci_low",
        "rms_depth_deviation_diff_ci_high",
        "rms_depth_deviation_diff_width_ratio",
    ):
        assert column in header


# ---------------------------------------------------------------- hostile values
# the hostile values of the API suite (tests/test_hostile_inputs.py), into compare()

#: Values that cannot be meant for a number, a flag or a campaign side.
NOT_A_NUMBER = {"True", "False", "str", "numeric-str", "bytes", "empty-list", "list"}
NOT_A_NUMBER |= {"empty-dict", "dict", "object", "nan", "inf", "-inf", "None"}
BASE = {"implement": ROW, "field": FIELD, "speed": 2.0, "duration": 0.5, "model": "linear"}


def _call(parameter, value):
    kw = {**BASE, "runs": 2, "figures": ["rms_depth_deviation"]}
    a, b = {}, {"speed": 2.5}
    if parameter == "a":
        a = value
    elif parameter == "b":
        b = value
    elif parameter == "b.speed":
        b = {"speed": value}
    else:
        kw[parameter] = value
    return tillvib.compare(a, b, **kw)


@pytest.mark.parametrize("label", sorted(HOSTILE))
@pytest.mark.parametrize(
    "parameter",
    ["a", "b", "b.speed", "runs", "seed", "figures", "duration", "progress", "shard_size"],
)
def test_hostile_values_end_in_an_error_naming_the_parameter(parameter, label):
    if parameter == "b.speed" and label in ("1e300", "2**70"):
        pytest.skip("as in the API suite: the step count names duration (see test_hostile_inputs)")
    value = HOSTILE[label]
    optional = parameter in ("figures", "seed", "shard_size") and label == "None"
    try:
        result = _call(parameter, value)
    except tillvib.TillvibError as err:
        named = err.parameter or ""
        assert (
            named == parameter
            or named.endswith("." + parameter.split(".")[-1])
            or (parameter in ("a", "b") and named.startswith(parameter + "."))
        ), (named, err)
        return
    assert isinstance(result, Comparison)
    if parameter in ("a", "b"):
        assert label in ("empty-dict",), label  # {}: the side is the shared settings
    elif parameter == "progress":
        assert label in ("True", "False", "np.bool_(True)"), label
    else:
        assert optional or label not in NOT_A_NUMBER, label
