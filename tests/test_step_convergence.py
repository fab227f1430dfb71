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
    reason="with lift-off, a run's error is erratic: a short bounce is seen at one step and "
    "not at the next. After the landings' sub-steps and the quadratic location (row unit, "
    "class C: RMS 4.05 then 1.31, where its error is 5e-7 of the RMS; lift-off 3.82/1.69 and "
    "1.90/2.73) the cultivator's rear roller on class E, lifted 62 % of the time, still "
    "converges per run at 1.5 then 1.4. The campaign figures meet the target (the test below).",
)
@pytest.mark.parametrize(("name", "cls"), [("row-unit", "C"), ("cultivator", "E")])
def test_with_liftoff_the_statistics_converge_at_second_order(name, cls):
    """Rollers lift at times (the row unit on class C, the cultivator on class E, at
    12 km/h): the RMS, the time outside the band and every roller that lifts in the
    reference should converge run by run at observed order ≥ 1.8 from 2 ms. They do
    not everywhere yet (see the mark)."""
    orders, ref = _orders(name, cls, 2e-3)
    lifting = [k for k in (2, 3) if np.any(ref[:, k] > 0)]
    assert lifting, "no roller lifted: the test needs a rougher field"
    for k in [0, 1, *lifting]:
        assert np.all(orders[:, k] >= 1.8), (k, orders)


@pytest.mark.parametrize(
    ("name", "cls", "carrier"),
    [
        ("row-unit", "C", None),
        ("cultivator", "C", None),
        ("cultivator", "E", None),
        ("row-unit", "C", "row-crop-tractor"),
        ("cultivator", "E", "row-crop-tractor"),
    ],
)
def test_at_the_default_step_each_figure_is_within_a_fifth_of_its_half_width(name, cls, carrier):
    """Issue 21's target: at the default step (2 ms at 12 km/h), each headline figure's
    bias — the mean over 16 runs of the paired difference from the same runs at 2 ms/32
    — is within 0.2 of its 1000-run half-width 1.96 σ/√1000 (σ the runs' spread), for the
    RMS, the time outside the band and each roller's lift-off share. Measured
    (`python benches/step_error_study.py --convergence 4e-3,2e-3,1e-3 --runs 16`): at
    most 0.08 (row unit, class C, rear), 0.02 (cultivator, class C, rear) and 0.12
    (cultivator, class E, rear) half-widths; before the landings' sub-steps and the
    quadratic location 0.45 (front), 0.94 and 1.14 (front). Those cases were the worst of
    the eight in docs/model.md §4.1. On the row-crop tractor (the carrier's RK4): at most
    0.03 and 0.10 (cultivator, class E, rear), before 0.51 and 0.78 (both front)."""
    imp, field = tv.Implement.preset(name, carrier=carrier), tv.Field.iso8608(cls)

    def figures(dt: float | None) -> tuple[float, np.ndarray]:
        kw = {} if dt is None else {"dt": dt}
        b = tv.batch(imp, field, V12, 20.0, runs=16, seed=0, warmup=2.0, **kw)
        lift = b.stats["liftoff_fraction"]
        st = b.stats
        return b.dt, np.column_stack(
            [st["rms_depth_deviation"], st["exceedance_fraction"], lift[:, 0], lift[:, 1]]
        )

    dt, coarse = figures(None)
    assert dt == 2e-3
    _, ref = figures(dt / 32)
    half = 1.96 * ref.std(axis=0, ddof=1) / np.sqrt(1000.0)
    bias = (coarse - ref).mean(axis=0)
    seen = half > 0
    assert np.all(np.abs(bias[seen]) <= 0.2 * half[seen]), bias / np.where(seen, half, 1.0)
