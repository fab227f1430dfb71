"""The per-run statistics converge at second order in dt (issue 21, item 1).

Every nonlinear stage reads the surface at its own time (docs/model.md §4.2) and the
time fractions locate their crossings within the steps (§4.4), so a run's RMS depth
deviation, time outside the tolerance and lift-off shares at dt differ from those of a
same-input fine reference by C·dt^p with p ≥ 2 where the trace is smooth. The surface
is the same at every dt (§3.4), so a run at dt/16 is the same input, read more finely.

Per statistic, the error's RMS over the runs at dt₀, dt₀/2, dt₀/4 against the run at
dt₀/32; the observed order log2(E(dt)/E(dt/2)) over the two halvings is asserted ≥ 1.8
(measured: see each test's docstring; benches/step_error_study.py has the study)."""

from __future__ import annotations

import numpy as np
import pytest

import tillvib as tv

V12 = 12.0 / 3.6
RUNS = 6


def _stats(imp: tv.Implement, field: tv.Field, dt: float) -> np.ndarray:
    st = tv.batch(imp, field, V12, 12.0, runs=RUNS, seed=2, dt=dt, warmup=2.0).stats
    lift = st["liftoff_fraction"]
    return np.column_stack(
        [st["rms_depth_deviation"], st["exceedance_fraction"], lift[:, 0], lift[:, 1]]
    )


def _orders(name: str, cls: str, dt0: float) -> tuple[np.ndarray, np.ndarray]:
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608(cls)
    ref = _stats(imp, field, dt0 / 32)
    errors = np.array(
        [np.sqrt(np.mean((_stats(imp, field, dt0 / 2**k) - ref) ** 2, axis=0)) for k in range(3)]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        orders = np.log2(errors[:-1] / errors[1:])
    return orders, ref


@pytest.mark.parametrize("name", ["row-unit", "cultivator"])
def test_without_liftoff_every_statistic_converges_at_second_order(name):
    """Class A at 12 km/h: both rollers stay loaded, the right-hand side is smooth. The
    RMS's error falls at order ≥ 1.8 (measured on the row unit 3.5 from 4 to 2 ms, 5.2
    from 2 to 1 ms, then about 2 below 1 ms, where the surface's knots d_c/256 apart
    and the trapezoid rule's O(dt²) take over; before, the line between two samples at
    the points' offsets made the error 1.5e-3 of the RMS at 2 ms, now 1.7e-5), and the
    time outside the band at ≥ 1.8 where any run leaves it."""
    orders, ref = _orders(name, "A", 2e-3)
    assert np.all(ref[:, 2:] == 0.0), "a roller lifted on class A"
    assert np.all(orders[:, 0] >= 1.8), orders
    if np.any(ref[:, 1] > 0):
        assert np.all(orders[:, 1] >= 1.8), orders


@pytest.mark.xfail(
    strict=True,
    reason="with lift-off, RK4 steps across the landing's force jump (0 to c·δ̇ at δ = 0), "
    "not located within its step: the trace converges at about first order and erratically "
    "(measured on the row unit, class C, 12 km/h: RMS order 0.04 then 0.74 from 2 ms; the "
    "lift-off shares 1.5-2.9). Needs the contact events located inside the integrator's step.",
)
@pytest.mark.parametrize(("name", "cls"), [("row-unit", "C"), ("cultivator", "E")])
def test_with_liftoff_the_statistics_converge_at_second_order(name, cls):
    """Rollers lift at times (the row unit on class C, the cultivator on class E, at
    12 km/h): the RMS, the time outside the band and every roller that lifts in the
    reference should converge at observed order ≥ 1.8 from 2 ms. They do not yet (see
    the mark): the time fractions are located within the steps, but the trace they are
    taken from carries RK4's first-order error after each landing."""
    orders, ref = _orders(name, cls, 2e-3)
    lifting = [k for k in (2, 3) if np.any(ref[:, k] > 0)]
    assert lifting, "no roller lifted: the test needs a rougher field"
    for k in [0, 1, *lifting]:
        assert np.all(orders[:, k] >= 1.8), (k, orders)
