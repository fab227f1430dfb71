"""Importance sampling's efficiency against plain sampling, per threshold, from the same
runs (issue 21, item 3; docs/model.md §4.10), and estimates inside their intervals.

- :func:`tillvib.tails.efficiency` against its definition on a case with a known answer.
- The :class:`tillvib.EstimatorWarning` fires where the nonlinear response leaves the
  linear design points (class E, row-unit, 2 m/s, the threshold at the linear 1e-4
  level) and not on class C at the same level, where importance sampling gains.
- No tail estimate outside its printed interval, none outside [0, 1].
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import tillvib
from tillvib.campaign_stats import Interval
from tillvib.tails import efficiency, probability, tail_campaign

ROW = tillvib.Implement.preset("row-unit")


def test_efficiency_of_plain_runs_is_one_and_of_a_good_proposal_large():
    rng = np.random.default_rng(4)
    # plain sampling (every weight 1): the two variances are the same estimator's,
    # p(1 − p) at the sample mean against the sample variance (n − 1 vs n: n/(n − 1))
    f = (rng.random(4000) < 0.2).astype(float)
    w = np.ones_like(f)
    assert efficiency(w * f, w, f) == pytest.approx((f.size - 1) / f.size, rel=1e-12)
    # an exact proposal for P(U < q), U uniform: draw U from q·uniform with w = q, so
    # w·1 = q in every run, a zero-variance estimator: unboundedly better than plain
    q = 1e-3
    w = np.full(100, q)
    one = np.ones(100)
    assert efficiency(w * one, w, one) > 1e12  # zero variance up to rounding
    # a proposal twice as likely to hit: p = 0.01 drawn at 0.02, w = 1/2 on hits,
    # (1 − 0.01)/(1 − 0.02) off; variance of w·1 is 0.02·0.25 − 1e-4 = 4.9e-3 against the
    # plain 0.01·0.99 = 9.9e-3: efficiency 2.02 (an independent computation)
    n = 400_000
    hit = rng.random(n) < 0.02
    w = np.where(hit, 0.5, 0.99 / 0.98)
    e = efficiency(w * hit, w, hit.astype(float))
    assert e == pytest.approx(0.0099 / 0.0049, rel=0.03)


def test_probability_projects_the_estimate_and_keeps_the_half_width():
    # the 1.029 beside [0.976, 1.000]: projected to 1, the interval [0.947, 1]
    iv = probability(Interval(1.029, 0.976, 1.082, 0.027))
    assert iv.estimate == 1.0 and iv.high == 1.0
    assert iv.low == pytest.approx(1.0 - 0.053, rel=1e-12)
    # an interval entirely above 1 keeps a width (clipping the ends alone gave [1, 1])
    iv = probability(Interval(1.0053, 1.0004, 1.0102, 0.0025))
    assert iv.high == 1.0 and iv.low == pytest.approx(1.0 - 0.0049, rel=1e-12)
    iv = probability(Interval(-1e-7, -3e-7, 1e-7, 1e-7))
    assert iv.low == 0.0 == iv.estimate and iv.high == pytest.approx(2e-7)


def test_projection_keeps_the_coverage():
    # t intervals of a mean of [0, 1.2]-valued draws whose mean is 1 (a probability at
    # its edge): the projected interval covers 1 at least whenever the raw one does
    rng = np.random.default_rng(8)
    raw = proj = 0
    from tillvib.campaign_stats import mean_interval

    for _ in range(2000):
        x = rng.uniform(0.8, 1.2, 10)
        iv = mean_interval(x)
        raw += iv.contains(1.0)
        p = probability(iv)
        proj += p.contains(1.0)
        assert p.low <= p.estimate <= p.high
    assert proj >= raw


def _tails(field: str, seed: int) -> tillvib.tails.TailResult:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = tail_campaign(
            ROW, field, 2.0, duration=DURATION, runs=RUNS, seed=seed, probabilities=(1e-4,)
        )
    res.extra["warnings"] = [w for w in caught if issubclass(w.category, tillvib.EstimatorWarning)]
    return res


DURATION, RUNS = 10.0, 600


def test_the_warning_fires_on_class_e_and_not_on_class_c():
    e = _tails("E", 1)
    c = _tails("C", 1)
    pe, pc = e.points[0], c.points[0]
    for name, r, p in (("E", e, pe), ("C", c, pc)):
        print(f"{name}: efficiency {p.efficiency:.3g}, max {p.max_efficiency:.3g}, ", end="")
        print(f"ESS {r.effective_sample_size:.0f}")
    assert pe.efficiency < 1.0 and e.extra["warnings"], "class E: IS should be flagged"
    assert "a = " in str(e.extra["warnings"][0].message)
    assert pc.efficiency > 3.0 and not c.extra["warnings"], "class C: IS gains"
    # the typed field is in the record and the printed table
    assert e.to_dict()["points"][0]["efficiency"] == pe.efficiency
    assert "vs plain" in e.summary()
    for res in (e, c):
        for p in res.points:
            for iv in (p.exceedance, p.max_exceedance, p.plain_exceedance):
                assert 0.0 <= iv.low <= iv.estimate <= iv.high <= 1.0, iv


def test_p_max_at_a_level_every_run_reaches_stays_in_its_interval():
    # a threshold every run of 8 s exceeds: P(max |Δh| > a) = 1, which the weighted mean
    # of w·1 overshoots whenever the weights average above 1
    with pytest.warns(tillvib.EstimatorWarning, match="a = 1 mm"):  # plain runs see it
        res = tail_campaign(
            ROW, "C", 3.33, duration=8.0, runs=40, seed=8, thresholds=[1e-3], model="linear"
        )
    mx = res.points[0].max_exceedance
    w = np.exp(res.log_weights)
    raw = float(np.mean(w * (res.extra["maxima"] > 1e-3)))
    assert raw > 1.0  # the weighted mean overshoots here (seed 8)
    assert 0.0 <= mx.low <= mx.estimate <= mx.high <= 1.0, mx
    assert mx.estimate == 1.0 and mx.low < 1.0  # a width, not the point [1, 1]


def test_adapted_levels_make_class_e_gain():
    """The pilot (adapt=True) lowers the level on class E, where the nonlinear response
    exceeds a with a smaller linear one, and importance sampling becomes better than
    plain there (measured at seed 1: 0.53 → 1.48; 1000 runs of 30 s, seed 0, at the five
    default thresholds: 0.053–0.78 → 0.71–1.35); the estimate agrees with the
    unadapted one (both unbiased: within 4 combined standard errors)."""
    plain = _tails("E", 1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        adapted = tail_campaign(
            ROW, "E", 2.0, duration=DURATION, runs=RUNS, seed=1, probabilities=(1e-4,), adapt=True
        )
    p, q = plain.points[0], adapted.points[0]
    print(f"efficiency {p.efficiency:.3g} -> {q.efficiency:.3g}, levels {adapted.levels}")
    assert adapted.extra["adaptation"]["best_scale"][0] < 1.0
    assert adapted.levels[0] < plain.levels[0]
    assert q.efficiency > 1.0 > p.efficiency
    assert not [w for w in caught if issubclass(w.category, tillvib.EstimatorWarning)]
    se = (p.exceedance.stderr**2 + q.exceedance.stderr**2) ** 0.5
    assert abs(p.exceedance.estimate - q.exceedance.estimate) < 4 * se
    with pytest.raises(tillvib.ParameterError, match="adapt"):
        tail_campaign(ROW, "E", 2.0, duration=4.0, runs=4, adapt="yes")
