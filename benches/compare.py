"""Times tillvib's batch engine against what a user would otherwise write for the same
implement, profiles and step, and prints each alternative as a ratio to tillvib measured
in the same process (the machine may be shared: only the ratios are meaningful). Every
figure is the best of ``--repeat`` rounds that run all the alternatives in turn.

- tillvib ``batch`` (nonlinear RK4 and exact linear), end to end: profile synthesis,
  integration and per-run statistics (plus its pooled histogram).
- numba, nonlinear (``benches/numba_model.py``): the *same nonlinear model* ported to
  ``@njit`` (exactly ``Implement::evaluate``: exact kinematics, unilateral contact with
  exponent p, gravity, hitch torque, working body), a fixed-step RK4 run in parallel
  over runs (``prange``, ``numba.set_num_threads(--threads)``) with tillvib's
  first-order-hold input (heights at the step times under O, O1, W, linear in
  between, constant rate over the step) and step, each run from rest in the
  equilibrium on its heights at t = 0, and streaming per-run statistics after the
  warm-up (mean/RMS/max |Δh|, exceedance, lift-off time and count, min/RMS roller
  force; no per-step allocation, no histogram). Timed (a) integration only, profiles
  pre-sampled and start equilibria computed beforehand, also compiled again with
  ``fastmath=True``, and (b) end to end: profile synthesis with ``Field.sample_runs``
  (parallel; each row is exactly ``Field.sample``), or with a ``Field.sample`` loop,
  then the start equilibria and the integration.
  Before any timing its right-hand side is checked against ``Implement.accelerations``
  at random states (1e-10 relative, both presets, also with p != 1), and its per-run
  statistics are compared with tillvib's for the same seed and runs (RMS Δh to 1e-6
  relative; they agree to round-off); the script exits non-zero if either fails. The
  profile length per run is read from ``tillvib._core.Simulation``, so the profiles
  are tillvib's own.
- numba, linear ODE: RK4 over the implement's *linear* model, same profiles, input and
  step, from rest at the flat equilibrium, profiles pre-sampled, not timed. Its
  right-hand side is cheaper than the nonlinear one; compare it with tillvib linear.
- a per-run ``scipy.integrate.solve_ivp`` loop (RK45, rtol 1e-6) over the same
  nonlinear model (``Implement.accelerations``) and sampled profile.

Build the extension optimised first: ``maturin develop --release``. Then
``python benches/compare.py [--runs 64] [--duration 30] [--threads 2]``.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from pathlib import Path

import numpy as np

import tillvib as tv

SPEED = 3.0
DT = 1e-3
WARMUP = 0.5
SEED = 1
#: Largest accepted relative difference of numba's per-run RMS Δh from tillvib's.
AGREEMENT = 1e-6


def timed(fn, repeat=3):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def interleaved(jobs, repeat):
    """Best wall time of each job over ``repeat`` rounds, each round running every job
    once in turn, so that a change of the machine's load hits all of them alike."""
    best = dict.fromkeys(jobs, np.inf)
    for _ in range(repeat):
        for key, fn in jobs.items():
            t0 = time.perf_counter()
            fn()
            best[key] = min(best[key], time.perf_counter() - t0)
    return best


def load() -> str:
    return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def point_inputs(imp, heights, dx, n_steps):
    off = np.asarray(imp.track_offsets())
    off = off - off.min()
    t = np.arange(n_steps + 1) * DT
    x = np.arange(heights.size) * dx
    return np.stack([np.interp(SPEED * t + o, x, heights) for o in off], axis=1)


def numba_linear_kernel():
    import numba

    @numba.njit(inline="always")
    def deriv(a, e, f, x, u, ud, out):
        ns = a.shape[0]
        for i in range(ns):
            v = 0.0
            for j in range(ns):
                v += a[i, j] * x[j]
            for j in range(3):
                v += e[i, j] * u[j] + f[i, j] * ud[j]
            out[i] = v

    @numba.njit(parallel=True, cache=True)
    def rk4_linear(a, e, f, u, dt, x0):
        """RK4 with explicit loops and per-run buffers (no allocation per step)."""
        runs, n1, _ = u.shape
        ns = a.shape[0]
        rms = np.zeros(runs)
        for r in numba.prange(runs):
            x = x0[r].copy()
            y = np.empty(ns)
            k1 = np.empty(ns)
            k2 = np.empty(ns)
            k3 = np.empty(ns)
            k4 = np.empty(ns)
            ud = np.empty(3)
            um = np.empty(3)
            acc = 0.0
            for n in range(n1 - 1):
                for j in range(3):
                    ud[j] = (u[r, n + 1, j] - u[r, n, j]) / dt
                    um[j] = 0.5 * (u[r, n, j] + u[r, n + 1, j])
                deriv(a, e, f, x, u[r, n], ud, k1)
                for i in range(ns):
                    y[i] = x[i] + 0.5 * dt * k1[i]
                deriv(a, e, f, y, um, ud, k2)
                for i in range(ns):
                    y[i] = x[i] + 0.5 * dt * k2[i]
                deriv(a, e, f, y, um, ud, k3)
                for i in range(ns):
                    y[i] = x[i] + dt * k3[i]
                deriv(a, e, f, y, u[r, n + 1], ud, k4)
                for i in range(ns):
                    x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                acc += x[0] * x[0]
            rms[r] = np.sqrt(acc / (n1 - 1))
        return rms

    return rk4_linear


def nonlinear_variants():
    """The presets and each with contact exponents 1.5 and 2 (the presets' are 1)."""
    out = []
    for name in ("row-unit", "cultivator"):
        out.append((name, tv.Implement.preset(name)))
        d = tv.Implement.preset(name).to_dict()
        for roller, p in zip(d["rollers"], (1.5, 2.0), strict=True):
            roller["p"] = p
        out.append((f"{name}, p = 1.5/2", tv.Implement.from_dict(d)))
    return out


def self_check(nm) -> bool:
    """The numba right-hand side against ``Implement.accelerations`` (200 states each)."""
    ok = True
    print("self-check: numba rhs vs Implement.accelerations, 200 random states each")
    for name, imp in nonlinear_variants():
        res = nm.check_against_tillvib(imp, n=200, seed=0, rel=1e-10)
        w = res["worst"]
        print(
            f"  {name:22s}: worst |diff|/max(|ref|, floor): q'' {w['qdd']:.1e}, "
            f"F {w['roller_force']:.1e}, h_W {w['depth']:.1e}; rollers in contact in "
            f"{res['in_contact'][0]}/{res['in_contact'][1]} of {res['states']} states  "
            f"{'ok' if res['ok'] else 'FAILED'}"
        )
        ok &= res["ok"]
    return ok


def profiles_parallel(field, s, runs, threads):
    rows = field.sample_runs((s.samples - 1) * s.dx, s.dx, SEED, list(range(runs)), threads)
    return np.asarray(rows).reshape(runs, -1)


def profiles_loop(field, s, runs):
    return np.stack(
        [field.sample((s.samples - 1) * s.dx, s.dx, seed=SEED, run=r) for r in range(runs)]
    )


def numba_end_to_end(nm, imp, field, s, runs, threads, parallel=True):
    prof = profiles_parallel(field, s, runs, threads) if parallel else profiles_loop(field, s, runs)
    return nm.integrate(s, prof, nm.start_states(imp, prof, s))


def agreement(nm, st, ref) -> dict[str, float]:
    """Largest differences of numba's per-run statistics from tillvib's batch."""
    count = st[:, 0]

    def rel(a, b):
        return float(np.max(np.abs(a - b) / np.abs(b)))

    return {
        "diverged": float(np.sum(st[:, nm.STAT_COLUMNS.index("diverged_at")] >= 0)),
        "samples": float(np.max(np.abs(count - ref.samples_per_run))),
        "rms": rel(nm.rms_depth_deviation(st), ref.stats["rms_depth_deviation"]),
        "max": rel(st[:, 3], ref.stats["max_abs_depth_deviation"]),
        "exceed": float(np.max(np.abs(st[:, 4] / count - ref.stats["exceedance_fraction"]))),
        "liftoffs": float(np.max(np.abs(st[:, 7:9] - ref.stats["liftoff_count"]))),
        "min_force": float(np.max(np.abs(st[:, 9:11] - ref.stats["min_roller_force"]))),
    }


def scipy_runs(imp, field, runs, duration):
    from scipy.integrate import solve_ivp

    n_steps = round(duration / DT)
    dx = SPEED * DT
    eq_flat = imp.equilibrium()
    dof = imp.dof
    for run in range(runs):
        heights = field.sample(SPEED * (n_steps + 2) * DT + 25.0, dx, seed=SEED, run=run)
        u = point_inputs(imp, heights, dx, n_steps)
        rates = np.diff(u, axis=0) / DT

        def rhs(t, y, u=u, rates=rates):
            n = min(int(t / DT), n_steps - 1)
            s = t / DT - n
            h = u[n] + s * (u[n + 1] - u[n])
            q = [y[0], y[1] if dof == 2 else 0.0]
            qd = [y[2], y[3] if dof == 2 else 0.0]
            ev = imp.accelerations(q, qd, h, rates[n])
            return [y[2], y[3], ev.qdd[0], ev.qdd[1] if dof == 2 else 0.0]

        q0 = imp.equilibrium(u[0]).q
        y0 = [q0[0], q0[1] if dof == 2 else 0.0, 0.0, 0.0]
        t_eval = np.arange(n_steps + 1) * DT
        solve_ivp(rhs, (0.0, n_steps * DT), y0, t_eval=t_eval, rtol=1e-6, atol=1e-9, max_step=DT)
    return eq_flat


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--runs", type=int, default=64)
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeat", type=int, default=5, help="timing rounds (best of)")
    p.add_argument("--scipy-runs", type=int, default=1)
    p.add_argument("--scipy-duration", type=float, default=2.0)
    args = p.parse_args()
    # numba reads its thread pool size at import
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import numba_model as nm

    if not self_check(nm):
        sys.exit("the numba right-hand side does not match Implement.accelerations")

    field = tv.Field.iso8608("C")
    rk4_lin = numba_linear_kernel()
    steps = round(args.duration / DT)
    work = args.runs * steps
    print(
        f"\n{args.runs} runs x {steps} steps (dt = {DT} s, {SPEED} m/s, ISO C, seed {SEED}, "
        f"warm-up {WARMUP} s), {args.threads} threads (numba: {numba.get_num_threads()}, "
        f"layer {numba.config.THREADING_LAYER}); {load()}"
    )
    simd = tv.simd()
    print(
        f"tillvib SIMD: {simd['isa']} ({simd['lanes']} runs per group; "
        f"CPU supports {simd['supported']})"
    )
    rows = []  # (preset, engine, run-steps/s, seconds, tillvib nonlinear/this, linear/this)
    failed = False
    for name in ("row-unit", "cultivator"):
        imp = tv.Implement.preset(name)
        kw = dict(
            speed=SPEED,
            duration=args.duration,
            runs=args.runs,
            seed=SEED,
            dt=DT,
            threads=args.threads,
            warmup=WARMUP,
            # the raw engine against numba's: the control variates' linear model is off
            # (numba runs none); its cost is in `cargo bench` (rk4+control)
            control=False,
        )
        ref = tv.batch(imp, field, model="nonlinear", **kw)

        # numba, nonlinear: same model, profiles, input, step, start and statistics
        s = nm.setup(imp, field, SPEED, args.duration, DT, WARMUP)
        prof = profiles_parallel(field, s, args.runs, args.threads)
        one = field.sample((s.samples - 1) * s.dx, s.dx, seed=SEED, run=args.runs - 1)
        if not np.array_equal(one, prof[-1]):
            sys.exit("Field.sample_runs rows differ from Field.sample")
        q0 = nm.start_states(imp, prof, s)
        fast = nm.rk4_fastmath()
        # the first calls compile (or load the cache), outside the timing
        for label, kernel in (("", None), (" (fastmath)", fast)):
            agree = agreement(nm, nm.integrate(s, prof, q0, kernel=kernel), ref)
            good = (
                agree["diverged"] == 0
                and agree["samples"] == 0
                and agree["rms"] <= AGREEMENT
                and agree["liftoffs"] == 0
            )
            failed |= not good
            print(
                f"{name}: numba nonlinear{label} vs tillvib batch, {args.runs} runs: "
                f"RMS dh rel diff {agree['rms']:.1e}, max |dh| {agree['max']:.1e}, "
                f"exceedance {agree['exceed']:.1e}, lift-off counts {agree['liftoffs']:.0f}, "
                f"min roller force {agree['min_force']:.1e} N  {'ok' if good else 'FAILED'}"
            )
        e2e = functools.partial(numba_end_to_end, nm, imp, field, s, args.runs, args.threads)

        # numba, linear ODE over the same profiles
        lin = imp.linearize()
        a = lin.state_matrix()
        n = lin.dof
        minv = np.linalg.inv(lin.m)
        e = np.vstack([np.zeros((n, 3)), minv @ lin.b])
        f = np.vstack([np.zeros((n, 3)), minv @ lin.bd])
        u = np.stack([point_inputs(imp, prof[r], s.dx, steps) for r in range(args.runs)])
        x0 = np.zeros((args.runs, 2 * n))
        rk4_lin(a, e, f, u[:2, :10].copy(), DT, x0[:2])  # compile outside the timing

        jobs = {
            "tillvib nonlinear RK4 (end to end)": functools.partial(
                tv.batch, imp, field, model="nonlinear", **kw
            ),
            "tillvib linear exact (end to end)": functools.partial(
                tv.batch, imp, field, model="linear", **kw
            ),
            "numba nonlinear RK4, integration only": functools.partial(nm.integrate, s, prof, q0),
            "  same, fastmath=True": functools.partial(nm.integrate, s, prof, q0, kernel=fast),
            "numba nonlinear RK4, end to end": e2e,
            "  same, profiles by a Field.sample loop": functools.partial(e2e, parallel=False),
            "numba linear-ODE RK4, integration only": functools.partial(
                rk4_lin, a, e, f, u, DT, x0
            ),
        }
        best = interleaved(jobs, args.repeat)
        r_nl = work / best["tillvib nonlinear RK4 (end to end)"]
        r_li = work / best["tillvib linear exact (end to end)"]

        def row(engine, seconds, n=work, name=name, r_nl=r_nl, r_li=r_li):
            rate = n / seconds
            rows.append((name, engine, rate, seconds, r_nl / rate, r_li / rate))

        for engine, seconds in best.items():
            row(engine, seconds)
        sr, sd = args.scipy_runs, args.scipy_duration
        t_sp, _ = timed(functools.partial(scipy_runs, imp, field, sr, sd), repeat=1)
        row(f"scipy solve_ivp loop ({sr} x {sd:g} s)", t_sp, n=sr * round(sd / DT))

    print(f"\n{load()}")
    print("ratios: tillvib's run-steps/s over the row's (> 1: tillvib is faster)")
    head = f"{'':11s}{'':40s}{'run-steps/s':>12s}{'time, s':>9s}"
    print(head + f"{'tillvib NL is':>15s}{'tillvib lin is':>16s}")
    for preset, engine, rate, seconds, vs_nl, vs_li in rows:
        print(f"{preset:11s}{engine:40s}{rate:12.3e}{seconds:9.3f}{vs_nl:14.2f}x{vs_li:15.2f}x")
    if failed:
        sys.exit("numba's per-run statistics do not agree with tillvib's")


if __name__ == "__main__":
    main()
