"""The report's lines say what a user can act on (issue 21, part 4): no interval that has
width prints as a point; an empty exceedance says what was seen; a nonlinear campaign
states its gap to the linear model over the same surfaces with its own interval."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy import stats

import tillvib
from tillvib.plotting.montecarlo import display_bins
from tillvib.report import _ci_mm, _pct, build_report, format_report


@pytest.fixture(scope="module")
def campaign() -> tillvib.MonteCarloResult:
    return tillvib.monte_carlo(
        tillvib.Implement.preset("row-unit"), "C", 12 / 3.6, 6.0, 48, seed=3, progress=False
    )


def _numbers(text: str) -> list[str]:
    return re.findall(r"-?\d+\.\d+", text)


@pytest.mark.parametrize(
    ("estimate", "half"), [(1.8430e-3, 4e-7), (1.8430e-3, 3e-9), (2e-2, 1e-5), (0.5e-3, 0.2e-3)]
)
def test_no_interval_with_width_prints_as_a_point(estimate: float, half: float) -> None:
    text = _ci_mm({"mean": estimate, "ci_low": estimate - half, "ci_high": estimate + half})
    est, low, high = _numbers(text)
    assert low != high and low != est != high, text
    # and the printed bounds are the interval's to within a fifth of its half-width
    assert abs(float(low) * 1e-3 - (estimate - half)) <= 0.2 * half
    assert abs(float(high) * 1e-3 - (estimate + half)) <= 0.2 * half


def test_shares_print_their_interval_resolved() -> None:
    text = _pct({"estimate": 8.61e-4, "low": 8.54e-4, "high": 8.68e-4})
    est, low, high = _numbers(text)
    # two significant digits of the half-width (0.0007 %)
    assert (est, low, high) == ("0.08610", "0.08540", "0.08680")
    text = _pct({"estimate": 0.0754, "low": 0.07539, "high": 0.07541})
    assert len(set(_numbers(text))) == 3, text


def test_an_empty_exceedance_says_what_was_seen(campaign: tillvib.MonteCarloResult) -> None:
    text = format_report(build_report(campaign))
    largest = float(np.max(campaign.table["max_abs_depth_deviation"]))
    assert largest < campaign.tolerance  # class C at 12 km/h: far inside ±20 mm
    line = next(x for x in text.splitlines() if "P(|Δh| > 20 mm)" in x and "sample" in x)
    assert f"largest |Δh| {largest * 1e3:.3f} mm" in line
    assert "no sample exceeded" in line and "--tails" in line


def test_the_nonlinear_gap_is_paired_over_the_same_surfaces(
    campaign: tillvib.MonteCarloResult,
) -> None:
    gap = campaign.summary()["linear_reference"]["same_surfaces"]
    # independently: D = √mean(m_nl) − √mean(m_lin), its standard error by the delta
    # method on the paired per-run mean squares, a t interval on R − 1 dof
    m_nl = np.square(campaign.table["rms_depth_deviation"])
    m_lin = np.asarray(campaign.table["control_mean_square"])
    a, b = math.sqrt(m_lin.mean()), math.sqrt(m_nl.mean())
    z = m_nl / (2 * b) - m_lin / (2 * a)
    se = z.std(ddof=1) / math.sqrt(z.size)
    half = stats.t.ppf(0.975, z.size - 1) * se
    d = gap["difference"]
    assert d["estimate"] == pytest.approx(b - a, rel=1e-12, abs=1e-15)
    assert d["high"] - d["estimate"] == pytest.approx(half, rel=1e-9)
    assert gap["a"]["estimate"] == pytest.approx(a, rel=1e-12)
    text = format_report(build_report(campaign))
    assert "nonlinear − linear on the same surfaces" in text
    assert "standard errors from it" not in text


def test_a_linear_campaign_says_whether_sigma_is_inside_its_interval() -> None:
    r = tillvib.monte_carlo(
        tillvib.Implement.preset("row-unit"),
        "C",
        12 / 3.6,
        6.0,
        16,
        seed=1,
        model="linear",
        progress=False,
    )
    lin = r.summary()["linear_reference"]
    assert "same_surfaces" not in lin
    text = format_report(build_report(r))
    inside = lin["ci_low"] <= lin["analytic_sigma"] <= lin["ci_high"]
    assert ("σ lies inside its interval" in text) == inside


def test_the_histogram_resolves_the_row_unit_s_distribution(
    campaign: tillvib.MonteCarloResult,
) -> None:
    # the engine's bins: an eighth of the pooled σ or finer at the default tolerance (the
    # old tolerance/10 bins were 2 mm against a σ of 1.86 mm; now 0.2 mm)
    edges, counts = campaign.histogram_edges, campaign.histogram_counts
    centres = 0.5 * (edges[:-1] + edges[1:])
    sd = math.sqrt(np.dot(counts, centres**2) / counts.sum())
    assert np.diff(edges).max() <= sd / 8
    shown, merged = display_bins(edges, counts, campaign.tolerance)
    assert merged.sum() == counts.sum()
    assert np.diff(shown).max() <= sd / 5
    # at least twenty bins across ±2σ, each holding samples
    inside = (shown[:-1] >= -2 * sd) & (shown[1:] <= 2 * sd)
    assert inside.sum() >= 20 and (merged[inside] > 0).all()


@pytest.mark.parametrize("per", [10, 100])  # the old file layout and the engine's
def test_the_displayed_bins_keep_zero_and_the_tolerance_and_the_density(per: int) -> None:
    tol = 0.02
    edges = tol * (np.arange(20 * per + 1) / per - 10.0)
    rng = np.random.default_rng(4)
    sd = 0.025
    x = np.clip(rng.normal(0.0, sd, 400_000), edges[0], edges[-1] - 1e-12)
    counts = np.histogram(x, edges)[0]
    shown, merged = display_bins(edges, counts, tol)
    assert merged.sum() == counts.sum()
    width = np.diff(shown)
    assert np.allclose(width, width[0]) and width[0] <= sd / 5
    assert width[0] > np.diff(edges)[0] or per == 10  # merged when finer than needed
    for a in (0.0, tol, -tol):
        assert np.isclose(shown, a, rtol=0, atol=1e-15).any()
    # the merged density is the normal's within 4 Poisson standard errors, bin by bin
    mids = 0.5 * (shown[:-1] + shown[1:])
    p = stats.norm.cdf(shown[1:], 0, sd) - stats.norm.cdf(shown[:-1], 0, sd)
    near = np.abs(mids) < 2 * sd
    z = (merged[near] - x.size * p[near]) / np.sqrt(x.size * p[near])
    assert np.abs(z).max() < 4.5
