"""Identification of unstated inputs from H/T values (docs/model.md §1.4)."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib
from tillvib import paper

TRUE = {"c1": 26000.0, "k1": 60.0}
VARIANTS = [{"l_ab": v} for v in (1.0, 0.5, 0.1)] + [{"l_be": v} for v in (0.0, 0.1, 0.5)]
VARIANTS += [{"m3": v} for v in (10.0, 30.0, 50.0, 80.0)]


def synthetic(noise: float, seed: int) -> list[paper.Observation]:
    """H and T at A and B of each variant with the TRUE inputs, times (1 + noise·N(0, 1))."""
    rng = np.random.default_rng(seed)
    obs = []
    for v in VARIANTS:
        pts = paper.characteristic_points(**TRUE, **v)
        for q in paper.QUANTITIES:
            value = pts.value(q) * (1.0 + noise * rng.standard_normal())
            obs.append(paper.Observation(q, value, v, None, f"{v} {q}"))
    return obs


def test_exact_data_give_the_true_inputs():
    fit = paper.identify(["c1", "k1"], synthetic(0.0, 0))
    for name, value in TRUE.items():
        assert fit.estimates[name] == pytest.approx(value, rel=1e-7)
    assert fit.rms_relative_difference < 1e-8


def test_recovers_known_inputs_within_two_standard_errors():
    fit = paper.identify(["c1", "k1"], synthetic(0.02, seed=1))
    for name, value in TRUE.items():
        assert abs(fit.estimates[name] - value) < 2 * fit.standard_errors[name], name
    assert fit.dof == 4 * len(VARIANTS) - 2


def test_standard_errors_have_their_coverage():
    # Over many noisy data sets about 95 % of the ±2 s.e. intervals hold the true value;
    # demand 85 % of 40 so that the test fails only if the errors are badly estimated.
    hits = []
    for seed in range(20):
        fit = paper.identify(["c1", "k1"], synthetic(0.02, seed=100 + seed))
        hits += [abs(fit.estimates[n] - v) < 2 * fit.standard_errors[n] for n, v in TRUE.items()]
    assert np.mean(hits) >= 0.85


def test_absolute_sigma_uses_the_given_uncertainty():
    # with sigma the true noise level, s² ≈ 1, so both ways of scaling agree roughly
    obs = [
        paper.Observation(o.quantity, o.value, o.inputs, 0.02 * o.value, o.label)
        for o in synthetic(0.02, seed=7)
    ]
    scaled = paper.identify(["c1", "k1"], obs)
    absolute = paper.identify(["c1", "k1"], obs, absolute_sigma=True)
    assert scaled.estimates == absolute.estimates
    for n in TRUE:
        assert 0.6 < absolute.standard_errors[n] / scaled.standard_errors[n] < 1.6


def test_c1_alone_from_periods_only():
    obs = [o for o in synthetic(0.0, 0) if o.quantity.startswith("T")]
    fit = paper.identify("c1", obs, k1=TRUE["k1"])
    assert fit.estimates["c1"] == pytest.approx(TRUE["c1"], rel=1e-7)


def test_published_tables_give_a_c1_and_an_honest_misfit():
    fit = paper.identify()
    c1 = fit.estimates["c1"]
    assert c1 > paper.c1_threshold()
    assert len(fit.cells) == 24 and all(c.quantity.startswith("T") for c in fit.cells)
    assert 0 < fit.standard_errors["c1"] < 0.2 * c1
    # the tables have T_B ≠ 2 T_A, so no model of (6) fits every period: the misfit shows
    assert fit.rms_relative_difference > 0.1
    assert fit.inputs == {"c1": c1}
    assert "c1 =" in fit.format()


def test_unidentifiable_sets_are_refused():
    obs = synthetic(0.0, 0)
    # d depends on r_k + r_k1 only
    with pytest.raises(tillvib.ParameterError, match="cannot separate r_k, r_k1"):
        paper.identify(["r_k", "r_k1"], obs, c1=TRUE["c1"], k1=TRUE["k1"])
    # the periods do not depend on d at all
    periods = [o for o in obs if o.quantity.startswith("T")]
    with pytest.raises(tillvib.ParameterError, match="cannot identify p_x"):
        paper.identify(["c1", "p_x"], periods)


def test_bad_identification_requests():
    with pytest.raises(tillvib.ParameterError, match="`c9`"):
        paper.identify(["c9"])
    with pytest.raises(tillvib.ParameterError, match="more observations"):
        paper.identify(["c1", "k1"], synthetic(0.0, 0)[:2])
    with pytest.raises(tillvib.ParameterError, match="H_C"):
        paper.identify(quantities=("H_C",))
    with pytest.raises(tillvib.ParameterError, match="l_ab"):
        paper.identify(["l_ab"], c1=TRUE["c1"])  # Table 2 sets l_ab itself
    with pytest.raises(tillvib.ParameterError, match="`l_bx`"):
        paper.identify(l_bx=1.0)
    with pytest.raises(tillvib.ParameterError, match="`c1` is required"):
        paper.identify(["k1"])
    with pytest.raises(tillvib.ParameterError, match="`m3`"):
        paper.identify(m3=-1.0)
