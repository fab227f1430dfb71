"""Time to an answer (issue 14): the wall time to a 95 % interval of ±0.5 % on the
nonlinear RMS depth deviation and of ±10 % on P(|Δh| > a), by each estimator, on each
instruction set, measured in one run of this script.

Estimators:

- plain Monte-Carlo in tillvib (``control=False``), and in the numba RK4 of the same
  model (``benches/numba_model.py``, end to end: profiles by ``Field.sample_runs``, start
  equilibria, integration);
- control variates (tillvib's default for nonlinear campaigns: the linear model in the
  same lanes, the regression estimator of ``tillvib.control_variates``);
- importance sampling (``tillvib.tails.tail_campaign``) for the tail probabilities.

Method. For each estimator a pilot campaign of ``--pilot`` runs of 30 s measures the
wall time per run t and the spread s of the estimator's per-run terms (plain: the run's
figure; control variates: its residual Y − β(X − μ); importance sampling: w·f). The runs
needed for a half-width h are n = (1.96 s/h)², and the time n·t plus the estimator's
fixed cost (the exact expectations, the design points). For plain Monte-Carlo of a tail
probability the spread comes from the importance-sampling campaign's unbiased estimate
of E[f²] (no plain pilot sees an exceedance at 1e-6). The interval of a mean square of
±1 % is the interval of ±0.5 % on its root.

Each instruction set runs in its own process (``TILLVIB_SIMD``): baseline, avx2, and
avx512 where the CPU has it. ``python benches/time_to_answer.py [--pilot 400]``; numba
is optional (``pip install numba``): without it the numba column is left out.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CASES = [
    ("row-unit", "C", 12.0),
    ("cultivator", "C", 12.0),
    ("row-unit", "E", 7.2),
    ("cultivator", "E", 7.2),
]
#: Linear Gaussian probabilities at which the tail thresholds are set.
TAIL_PROBABILITIES = (1e-2, 1e-4, 1e-6)
Z = 1.959964
#: The fewest runs a control-variate estimate is given (docs/montecarlo.md).
CV_MIN_RUNS = 100


def runs_for(s: float, half: float) -> float:
    return (Z * s / half) ** 2 if half > 0 else float("inf")


def measure(pilot: int, threads: int) -> dict:
    import tillvib as tv
    from tillvib import control_variates as cv
    from tillvib.tails import tail_campaign

    numba_model = None
    try:
        sys.path.insert(0, str(HERE))
        os.environ.setdefault("NUMBA_NUM_THREADS", str(threads))
        import numba  # noqa: F401

        import compare
        import numba_model
    except ImportError:
        compare = None
    out = {"isa": tv.simd(), "cases": []}
    for preset, cls, kmh in CASES:
        imp = tv.Implement.preset(preset)
        field = tv.Field.iso8608(cls)
        speed = kmh / 3.6
        probe = tv._core.Simulation(imp, field, speed, 30.0)
        kw = dict(duration=30.0, runs=pilot, seed=1, progress=False)
        t0 = time.perf_counter()
        tv.monte_carlo(imp, field, speed, control=False, **kw)
        t_plain = (time.perf_counter() - t0) / pilot
        t0 = time.perf_counter()
        res = tv.monte_carlo(imp, field, speed, control=True, **kw)
        t_cv = (time.perf_counter() - t0) / pilot
        t0 = time.perf_counter()
        e = res.control_expectations()
        fixed_cv = time.perf_counter() - t0
        y = np.square(np.asarray(res["rms_depth_deviation"]))
        x = np.asarray(res["control_mean_square"])
        est = cv.estimate(y, x, e.mean_square, e.mean_square_bound)
        s_plain = float(np.std(y, ddof=1))
        s_cv = est.stderr * np.sqrt(pilot)
        case = {
            "preset": preset,
            "field": cls,
            "speed_kmh": kmh,
            "dt": probe.dt,
            "rms_mm": float(np.sqrt(np.mean(y))) * 1e3,
            "variance_reduction": est.variance_reduction,
            "per_run_s": {"plain": t_plain, "cv": t_cv, "expectation": fixed_cv},
        }
        # ±0.5 % and ±0.1 % on the RMS are ±1 % and ±0.2 % on the mean square; a
        # control-variate interval needs about 100 runs to be honest (its small-sample
        # bias, docs/montecarlo.md), so it never takes fewer
        for key, rel in (("rms", 0.01), ("rms_0.1", 0.002)):
            half = rel * float(np.mean(y))
            n_cv = max(CV_MIN_RUNS, runs_for(s_cv, half))
            case[key] = {
                "plain_runs": runs_for(s_plain, half),
                "plain_s": runs_for(s_plain, half) * t_plain,
                "cv_runs": n_cv,
                "cv_s": n_cv * t_cv + fixed_cv,
            }
        if numba_model is not None and compare is not None:
            s = numba_model.setup(imp, field, speed, 30.0, probe.dt, probe.warmup)
            compare.SEED = 1
            n = min(pilot, 128)
            compare.numba_end_to_end(numba_model, imp, field, s, 8, threads)  # compile
            t0 = time.perf_counter()
            compare.numba_end_to_end(numba_model, imp, field, s, n, threads)
            t_nb = (time.perf_counter() - t0) / n
            for key in ("rms", "rms_0.1"):
                case[key]["numba_s"] = case[key]["plain_runs"] * t_nb
            case["per_run_s"]["numba"] = t_nb
        # tails: one importance-sampled campaign, thresholds at the linear 1e-2, 1e-4, 1e-6
        t0 = time.perf_counter()
        tails = tail_campaign(
            imp, field, speed, runs=pilot, seed=1, probabilities=TAIL_PROBABILITIES
        )
        t_tail = (time.perf_counter() - t0) / pilot
        w = np.exp(tails.log_weights)
        case["tails"] = []
        for p in tails.points:
            # E_p[f²] from the weighted second moment; the per-run fractions are recomputed
            # from the estimate's standard error: s(w·f) = stderr·√n
            s_is = p.exceedance.stderr * np.sqrt(pilot)
            half_p = 0.1 * p.exceedance.estimate
            second = float(
                np.mean(w * np.square(tails.extra["fractions"][:, tails.points.index(p)]))
            )
            var_plain = max(0.0, second - p.exceedance.estimate**2)
            case["tails"].append(
                {
                    "threshold_mm": p.threshold * 1e3,
                    "linear_exact": p.linear_exact,
                    "estimate": p.exceedance.estimate,
                    "is_runs": runs_for(s_is, half_p),
                    "is_s": runs_for(s_is, half_p) * t_tail,
                    "plain_runs": runs_for(np.sqrt(var_plain), half_p),
                    "plain_s": runs_for(np.sqrt(var_plain), half_p) * t_plain,
                }
            )
        out["cases"].append(case)
    return out


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--pilot", type=int, default=400)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.pilot, args.threads)))
        return
    import tillvib as tv

    supported = tv.simd()["supported"]
    isas = ["baseline", "avx2"] + (["avx512"] if supported == "avx512" else [])
    print(f"{cpu_name()}; {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.2f}")
    results = []
    for isa in isas:
        env = dict(os.environ, TILLVIB_SIMD=isa)
        cmd = [
            sys.executable,
            __file__,
            "--child",
            "--pilot",
            str(args.pilot),
            "--threads",
            str(args.threads),
        ]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
    for r in results:
        print(f"\n== {r['isa']['isa']} ({r['isa']['lanes']} lanes)")
        for key, label in (("rms", "±0.5 %"), ("rms_0.1", "±0.1 %")):
            print(f"\nRMS depth deviation to {label} (95 %)")
            print(
                f"{'case':28s} {'RMS mm':>7} {'plain runs':>10} {'plain s':>8} {'CV runs':>8} "
                f"{'CV s':>7} {'VR':>6} {'plain/CV':>8} {'numba s':>8} {'numba/CV':>8}"
            )
            for c in r["cases"]:
                m = c[key]
                nb = m.get("numba_s", float("nan"))
                print(
                    f"{c['preset'] + ' ' + c['field'] + ' ' + str(c['speed_kmh']) + ' km/h':28s} "
                    f"{c['rms_mm']:7.3f} {m['plain_runs']:10.0f} {m['plain_s']:8.3f} "
                    f"{m['cv_runs']:8.0f} {m['cv_s']:7.3f} {c['variance_reduction']:6.1f} "
                    f"{m['plain_s'] / m['cv_s']:8.1f} {nb:8.3f} {nb / m['cv_s']:8.1f}"
                )
        print(
            f"\nP(|Δh| > a) to ±10 % (95 %)\n{'case':28s} {'a mm':>6} {'linear':>8} "
            f"{'P est':>9} {'plain s':>10} {'IS s':>8} {'plain/IS':>9}"
        )
        for c in r["cases"]:
            for t in c["tails"]:
                print(
                    f"{c['preset'] + ' ' + c['field'] + ' ' + str(c['speed_kmh']) + ' km/h':28s} "
                    f"{t['threshold_mm']:6.2f} {t['linear_exact']:8.1e} {t['estimate']:9.2e} "
                    f"{t['plain_s']:10.3g} {t['is_s']:8.2f} {t['plain_s'] / t['is_s']:9.3g}"
                )


if __name__ == "__main__":
    main()
