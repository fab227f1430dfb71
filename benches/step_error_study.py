"""Which part of the engine's discretisation moves the per-run statistics at a step dt
(issue 21, item 1): a study, not a test.

Per run, on the same surface, with the same warm-up:

- ``coarse``: the engine's integrator at dt (RK4, or the exact linear map);
- ``dp``: Dormand–Prince (rtol 1e-10) at dt, over the same input as ``coarse``;
- ``fine``: the reference, Dormand–Prince (rtol 1e-10) or the exact linear map at dt/8;
- ``sub``: the fine trace read only at the coarse step times (every 8th sample).

Then, each statistic's error ``coarse − fine`` splits exactly into

- *integrator* ``coarse − dp`` (RK4's own error on its input: the contact's kink
  inside a step; zero for the linear map),
- *input* ``dp − sub`` (the input the step sees: the heights held linear over the
  step, the mid stages at (u_n + u_{n+1})/2, the rate constant, the sample's forward
  rate),
- *counting* ``sub − fine`` (the statistic counted on the samples of the coarse grid
  rather than of the fine one: the end samples and the crossings not located).

Errors are printed as means over runs, in units of the 1000-run half-width
1.96 σ_run/√1000 of the statistic, σ_run its spread over the runs of a coarse batch.

    python benches/step_error_study.py [--runs 6] [--duration 20] [--dt 2e-3]

With ``--convergence 4e-3,2e-3,1e-3,5e-4``: per headline figure (the campaign's RMS,
time outside the tolerance, lift-off shares, nonlinear RK4), its bias at each step
against step/16 on the same runs, in 1000-run half-widths, and the observed order
``p`` of the per-run error between consecutive steps.
"""

from __future__ import annotations

import argparse

import numpy as np

import tillvib as tv

STATS = ("rms", "outside", "lift front", "lift rear")


def stats_of(trace: tv.Trace, every: int = 1) -> np.ndarray:
    """The per-run statistics of docs/model.md §2.7 from a trace's counted samples,
    read every ``every``-th sample (the coarse step times of a fine trace)."""
    keep = trace.t >= trace.warmup - 1e-12
    dh = trace.depth_deviation[keep][::every]
    force = trace.roller_force[keep][::every]
    return np.array(
        [
            np.sqrt(np.mean(dh**2)),
            np.mean(np.abs(dh) > trace.tolerance),
            np.mean(force[:, 0] <= 0.0),
            np.mean(force[:, 1] <= 0.0),
        ]
    )


def engine_stats(trace: tv.Trace) -> np.ndarray:
    """The engine's own per-run statistics of a trace."""
    st = trace.stats()
    lift = st["liftoff_fraction"]
    return np.array([st["rms_depth_deviation"], st["exceedance_fraction"], lift[0], lift[1]])


def study(name: str, cls: str, speed: float, runs: int, duration: float, dt: float) -> None:
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608(cls)
    warmup = 2.0
    spread = tv.batch(imp, field, speed, duration, runs=64, seed=0, dt=dt, warmup=warmup).stats
    sigma = np.array(
        [
            np.std(spread["rms_depth_deviation"], ddof=1),
            np.std(spread["exceedance_fraction"], ddof=1),
            np.std(spread["liftoff_fraction"][:, 0], ddof=1),
            np.std(spread["liftoff_fraction"][:, 1], ddof=1),
        ]
    )
    half = 1.96 * sigma / np.sqrt(1000.0)
    for model in ("nonlinear", "linear"):
        parts = {"total": [], "integrator": [], "input": [], "counting": []}
        for run in range(runs):
            kw = dict(speed=speed, duration=duration, warmup=warmup, seed=0, run=run, model=model)
            coarse = tv.simulate(imp, field, dt=dt, **kw)
            got = engine_stats(coarse)
            if model == "nonlinear":
                dp = engine_stats(tv.simulate(imp, field, dt=dt, method="dopri5", rtol=1e-10, **kw))
                fine_trace = tv.simulate(imp, field, dt=dt / 8, method="dopri5", rtol=1e-10, **kw)
            else:
                dp = got
                fine_trace = tv.simulate(imp, field, dt=dt / 8, **kw)
            fine = engine_stats(fine_trace)
            # the fine trace counted per sample on the coarse grid; where the engine
            # counts per sample too this splits input from counting, else (located
            # fractions) the two are reported together as "input"
            per_sample = np.allclose(stats_of(fine_trace)[1:], fine[1:], rtol=0, atol=1e-15)
            sub = stats_of(fine_trace, 8) if per_sample else fine
            parts["total"].append(got - fine)
            parts["integrator"].append(got - dp)
            parts["input"].append(dp - sub)
            parts["counting"].append(sub - fine)
        kmh, ms = speed * 3.6, dt * 1e3
        print(f"\n{name}, class {cls}, {kmh:.1f} km/h, {model}, dt = {ms:g} ms, {runs} runs")
        widths = ", ".join(f"{s} {h:.3g}" for s, h in zip(STATS, half, strict=True))
        print("  half-width (1000 runs): " + widths)
        print(f"  {'part':<11}" + "".join(f"{s:>26}" for s in STATS))
        for part, rows in parts.items():
            e = np.array(rows)
            mean, se = e.mean(axis=0), e.std(axis=0, ddof=1) / np.sqrt(len(rows))
            cells = []
            for k in range(len(STATS)):
                hw = mean[k] / half[k] if half[k] > 0 else float("nan")
                cells.append(f"{mean[k]:+.2e}±{se[k]:.0e} {hw:+7.2f}h")
            print(f"  {part:<11}" + "".join(f"{c:>26}" for c in cells))


def convergence(
    name: str, cls: str, speed: float, runs: int, duration: float, steps: list[float]
) -> None:
    """Each headline figure's bias at each step against the step/16 reference on the same
    runs (the campaign mean's bias is the mean of the paired per-run differences), in
    1000-run half-widths 1.96 σ_run/√1000, and the observed order between steps."""
    imp = tv.Implement.preset(name)
    field = tv.Field.iso8608(cls)
    warmup = 2.0

    def figures(dt: float) -> np.ndarray:
        st = tv.batch(imp, field, speed, duration, runs=runs, seed=0, dt=dt, warmup=warmup).stats
        lift = st["liftoff_fraction"]
        return np.column_stack(
            [st["rms_depth_deviation"], st["exceedance_fraction"], lift[:, 0], lift[:, 1]]
        )

    ref = figures(min(steps) / 16)
    half = 1.96 * ref.std(axis=0, ddof=1) / np.sqrt(1000.0)
    kmh = speed * 3.6
    print(f"\n{name}, class {cls}, {kmh:.1f} km/h, nonlinear RK4, {runs} runs of {duration:g} s")
    print(
        "  reference dt = %g ms; half-width (1000 runs): " % (min(steps) / 16 * 1e3)
        + ", ".join(f"{s} {h:.3g}" for s, h in zip(STATS, half, strict=True))
    )
    print(f"  {'dt, ms':<8}" + "".join(f"{s:>30}" for s in STATS))
    previous = None
    for dt in sorted(steps, reverse=True):
        try:
            d = figures(dt) - ref
        except tv.TillvibError as e:
            print(f"  {dt * 1e3:<8g} refused: {str(e).splitlines()[0][:100]}")
            continue
        bias, se = d.mean(axis=0), d.std(axis=0, ddof=1) / np.sqrt(runs)
        size = np.sqrt(np.mean(d**2, axis=0))
        cells = []
        for k in range(len(STATS)):
            hw = bias[k] / half[k] if half[k] > 0 else float("nan")
            order = (
                np.log2(previous[k] / size[k])
                if previous is not None and size[k] > 0
                else float("nan")
            )
            cells.append(f"{bias[k]:+.2e}±{se[k]:.0e} {hw:+6.2f}h p{order:4.1f}")
        previous = size
        print(f"  {dt * 1e3:<8g}" + "".join(f"{c:>30}" for c in cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--dt", type=float, default=2e-3)
    ap.add_argument("--presets", default="row-unit,cultivator")
    ap.add_argument("--classes", default="C,E")
    ap.add_argument("--speeds", default="12")
    ap.add_argument(
        "--convergence",
        default="",
        help="steps in s, e.g. 4e-3,2e-3,1e-3: the bias-vs-dt table instead",
    )
    a = ap.parse_args()
    for name in a.presets.split(","):
        for cls in a.classes.split(","):
            for kmh in a.speeds.split(","):
                if a.convergence:
                    steps = [float(v) for v in a.convergence.split(",")]
                    convergence(name, cls, float(kmh) / 3.6, a.runs, a.duration, steps)
                else:
                    study(name, cls, float(kmh) / 3.6, a.runs, a.duration, a.dt)


if __name__ == "__main__":
    main()
