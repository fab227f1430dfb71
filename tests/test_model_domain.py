"""The model's domain at rest (issue 13): a hitch point at or below the ground is
refused, a working body out of the soil at equilibrium is named, a lifted roller is a
:class:`tillvib.ModelWarning` when simulating — and an implement inside the domain
raises none of them."""

from __future__ import annotations

import warnings

import pytest

import tillvib

ROW = tillvib.Implement.preset("row-unit")
C = tillvib.Field.iso8608("C")


def variant(**changes):
    d = ROW.to_dict()
    rollers = changes.pop("rollers", None)
    if rollers is not None:
        for i, r in rollers.items():
            d["rollers"][i].update(r)
    d.update(changes)
    return tillvib.Implement(**d)


@pytest.mark.parametrize("h_a", [0.0, -0.1, float("nan")])
def test_a_hitch_point_at_or_below_the_ground_is_refused(h_a):
    with pytest.raises(tillvib.ParameterError) as err:
        variant(h_a=h_a)
    assert err.value.parameter == "h_a" and "above the soil" in str(err.value)


def test_a_working_body_out_of_the_soil_is_named_on_the_equilibrium():
    high = variant(h_a=2.0)
    eq = high.equilibrium()
    assert eq.working_depth <= 0.0
    assert any("out of the soil" in w for w in eq.warnings)
    assert not any("out of the soil" in w for w in ROW.equilibrium().warnings)


def test_a_lifted_roller_warns_when_simulating():
    lifted = variant(rollers={1: {"z": 0.2}})
    assert not all(lifted.equilibrium().in_contact)
    with pytest.warns(tillvib.ModelWarning, match="lifted"):
        tillvib.simulate(lifted, C, 3.0, 1.0)
    with pytest.warns(tillvib.ModelWarning, match="lifted"):
        tillvib.monte_carlo(lifted, C, 3.0, 1.0, 2, progress=False)


def test_the_presets_simulate_without_a_model_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", tillvib.ModelWarning)
        for name in tillvib.Implement.PRESETS:
            tillvib.simulate(tillvib.Implement.preset(name), C, 3.0, 1.0)
