"""Soil that varies along the row (issue 16, part 2; docs/model.md §3.8): the field's
``soil`` description (constructors, dict/TOML round trip, errors naming the key), the
factor as a simulation reads it, linear campaigns over surface and soil against the
analytic σ with its split, the nonlinear engine's response, and what refuses it."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

import tillvib
from tillvib import ParameterError, SoilVariability, campaign_stats
from tillvib.config import load_campaign
from tillvib.field import as_field
from tillvib.montecarlo import monte_carlo

SOIL = SoilVariability(0.3, 5.0, rollers=True)


# ---------------------------------------------------------------- the description


def test_a_field_with_soil_round_trips_through_its_dict_and_as_field():
    f = tillvib.Field.iso8608("C", soil=SOIL)
    assert f.soil == SOIL and f.soil.rollers
    d = f.to_dict()
    assert d["soil"] == {"cv": 0.3, "correlation_length": 5.0, "rollers": True}
    assert tillvib.Field.from_dict(d) == f
    table = {"cv": 0.3, "correlation_length": 5.0, "rollers": True}
    assert as_field({"class": "C", "soil": table}) == f
    # without soil the dict is what it always was, and the two fields differ
    plain = tillvib.Field.iso8608("C")
    assert "soil" not in plain.to_dict() and plain.soil is None
    assert plain != f and f.with_soil(None) == plain and plain.with_soil(SOIL) == f
    # the default reaches the working body only
    psd = tillvib.Field.psd(256e-6, soil={"cv": 0.2, "correlation_length": 2.0})
    assert psd.soil is not None and psd.soil.rollers is False
    assert "soil=SoilVariability(cv=0.3" in repr(f)


def test_a_toml_field_takes_a_soil_table(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        textwrap.dedent(
            """
            [field]
            class = "C"
            soil = {cv = 0.2, correlation_length = 3.0}
            [campaign]
            speed = 3.0
            duration = 4.0
            runs = 2
            """
        )
    )
    campaign = load_campaign(path)
    assert campaign.field.soil == SoilVariability(0.2, 3.0)


@pytest.mark.parametrize(
    ("soil", "parameter"),
    [
        ({"cv": 0.0, "correlation_length": 5.0}, "field.soil.cv"),
        ({"cv": 3.0, "correlation_length": 5.0}, "field.soil.cv"),
        ({"cv": 0.3, "correlation_length": -1.0}, "field.soil.correlation_length"),
        ({"cv": 0.3}, "field.soil.correlation_length"),
        ({"cv": 0.3, "correlation_length": 5.0, "rollers": 1}, "field.soil.rollers"),
        ({"cv": 0.3, "correlation_length": 5.0, "length": 1}, "field.soil.length"),
        ("wet", "field.soil"),
    ],
)
def test_bad_soil_is_refused_naming_the_key(soil, parameter):
    with pytest.raises(ParameterError) as err:
        as_field({"class": "C", "soil": soil})
    assert err.value.parameter == parameter
    assert err.value.fix


# ---------------------------------------------------------------- the process


def test_the_factor_is_lognormal_with_unit_mean_and_the_cv_at_the_nodes():
    # at the nodes (dx = d) f is exactly lognormal: ln f ~ N(−s²/2, s²); 64 runs of 2048
    # nodes, the per-run means' spread as the standard error
    s = SoilVariability(0.4, 2.0)
    means, variances = [], []
    for run in range(64):
        f = s.sample(5, run, s.spacing, 2048)
        means.append(f.mean())
        variances.append(np.mean((f - 1.0) ** 2))
    for est, want in ((means, 1.0), (variances, 0.16)):
        se = np.std(est, ddof=1) / math.sqrt(len(est))
        assert abs(np.mean(est) - want) < 3 * se, (np.mean(est), want, se)
    assert s.log_variance == pytest.approx(math.log1p(0.16), rel=1e-15)
    # reproducible per (seed, run), another run another factor
    a = s.sample(5, 3, 0.01, 1000)
    assert np.array_equal(a, s.sample(5, 3, 0.01, 1000))
    assert not np.array_equal(a, s.sample(5, 4, 0.01, 1000))


def test_the_spectrum_tends_to_the_continuous_exponential_one():
    s = SoilVariability(0.3, 5.0)
    omega = np.array([0.0, 0.01, 0.1, 0.5])
    ratio = s.psd(omega) / s.continuous_psd(omega)
    # d/L = 1/32: within (ωd)² + (d/L)² of 1
    d = s.spacing
    assert np.all(np.abs(ratio - 1.0) <= (omega * d) ** 2 + (d / 5.0) ** 2)
    assert s.continuous_psd(np.array([0.0]))[0] == pytest.approx(2 * math.log1p(0.09) * 5.0)


# ---------------------------------------------------------------- linear campaigns


@pytest.mark.parametrize("preset", ["row-unit", "cultivator"])
@pytest.mark.parametrize("speed", [2.0, 3.33])
def test_linear_campaigns_over_surface_and_soil_match_the_analytic_sigma(preset, speed):
    implement = tillvib.Implement.preset(preset)
    field = tillvib.Field.iso8608("C", soil=SoilVariability(0.3, 2.0, rollers=True))
    r = monte_carlo(implement, field, speed, 30.0, 48, seed=23, model="linear", progress=False)
    rms = campaign_stats.rms_interval(r.table["rms_depth_deviation"])
    sigma = r.analytic_sigma()
    assert abs(rms.estimate - sigma) <= 3 * rms.stderr, (rms, sigma)
    # the split: the surface's part is the uniform-soil field's variance, the parts add
    lin = r.summary()["linear_reference"]
    surface = implement.depth_variance(speed, tillvib.Field.iso8608("C"))
    soil = implement.soil_variance(speed, field)
    assert lin["surface_variance"] == pytest.approx(surface, rel=1e-9)
    assert lin["soil_variance"] == soil.depth
    assert lin["surface_variance"] + lin["soil_variance"] == pytest.approx(sigma**2, rel=1e-12)
    assert 0.0 < lin["soil_share"] < 1.0
    # the roller forces' variances add likewise
    total = implement.variance(speed, field)
    plain = implement.variance(speed, tillvib.Field.iso8608("C"))
    for i in range(2):
        assert total.roller_force[i] == pytest.approx(plain.roller_force[i] + soil.roller_force[i])


def test_uniform_soil_has_no_soil_part_and_the_report_shows_the_share():
    implement = tillvib.Implement.preset("row-unit")
    assert implement.soil_variance(3.0, "C") is None
    field = tillvib.Field.iso8608("C", soil=SOIL)
    r = monte_carlo(implement, field, 3.0, 6.0, 4, seed=2, progress=False)
    from tillvib.report import build_report, format_report

    text = format_report(build_report(r))
    assert "soil variability" in text and "share of its variance" in text
    # the nonlinear campaign keeps control statistics over the varying soil (issue 20)
    assert r.summary()["control_variates"]["enabled"] is True


# ---------------------------------------------------------------- the nonlinear engine


def test_the_gauge_wheel_force_variance_rises_with_the_soil_cv():
    # common random numbers: the same surfaces with and without soil variability (the
    # soil's stream is its own), so the per-run difference of the gauge-wheel (front
    # roller) force's variance isolates the soil's part; 16 runs, mean > 3 standard
    # errors (measured: 8.4e3 ± 0.9e3 N² at CV 0.4, L = 2 m, 12 km/h)
    implement = tillvib.Implement.preset("row-unit")
    plain = tillvib.Field.iso8608("C")
    varied = plain.with_soil(SoilVariability(0.4, 2.0, rollers=True))
    diff = []
    for run in range(16):
        v = []
        for field in (plain, varied):
            r = tillvib.simulate(implement, field, 3.33, 20.0, seed=1, run=run)
            v.append(r.roller_force[r.t >= 2.0, 0].var())
        diff.append(v[1] - v[0])
    se = np.std(diff, ddof=1) / math.sqrt(len(diff))
    assert np.mean(diff) > 3 * se, (np.mean(diff), se)


# ---------------------------------------------------------------- design


def test_sensitivity_ranks_the_soil_parameters_beside_the_implement_s():
    implement = tillvib.Implement.preset("row-unit")
    field = tillvib.Field.iso8608("C", soil=SoilVariability(0.3, 5.0))
    r = tillvib.sensitivity(implement, field, 3.0)
    assert "field.soil.cv" in r.params and "field.soil.correlation_length" in r.params
    # σ_h² = surface + soil, the soil's part ∝ s² = ln(1 + CV²) for a fixed L, so
    # ∂ln σ_h/∂ln CV = share · (CV² / ((1 + CV²) ln(1 + CV²))), by hand
    total = implement.depth_variance(3.0, field)
    soil = implement.soil_variance(3.0, field)
    assert soil is not None
    share = soil.depth / total
    want = share * 0.09 / (1.09 * math.log1p(0.09))
    assert r["field.soil.cv"] == pytest.approx(want, rel=1e-4)
    # without soil variability the paths are not offered, and asking for them is an error
    plain = tillvib.sensitivity(implement, "C", 3.0, params=["l_ab"])
    assert plain.params == ["l_ab"]
    with pytest.raises(ParameterError) as err:
        tillvib.sensitivity(implement, "C", 3.0, params=["field.soil.cv"])
    assert err.value.parameter == "params"
