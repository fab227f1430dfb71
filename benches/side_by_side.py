"""Raw batch throughput of this tree against an older one (by default 0.1, a1c6f14),
both running at the same time on one machine: one thread each, each on its own core,
the cores swapped every round, so that both see the same host in every round (a shared
VM's speed can swing by half within minutes, which makes rounds run one after the other
hard to compare). Prints each round's run-steps/s and the ratio this tree / the older
one, per preset and model, and the median ratio.

    python benches/side_by_side.py [--old a1c6f14] [--rounds 6] [--runs 256]

The older tree is checked out with ``git worktree add`` under ``--cache`` (default
``target/side-by-side``) and its extension built there with ``cargo build --release``,
as is this tree's; both are laid out as importable packages next to each other (a built
tree is reused: cargo rebuilds only what changed). Linux only (``taskset`` pins the
workers; without it, or with one CPU, the two still run together, unpinned).

Settings: ISO class C, 3 m/s, 30 s runs, dt = 1 ms, seed 1, no control variates (0.1
has none), each figure the best of ``--repeat`` batches; ``TILLVIB_SIMD`` caps both
sides' instruction set alike. The figures quoted in docs/engine.md come from this
script.
"""

from __future__ import annotations

import argparse
import inspect
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PRESETS = ("row-unit", "cultivator")
MODELS = ("nonlinear", "linear")
SPEED, DURATION, DT, SEED = 3.0, 30.0, 1e-3, 1


def worker(preset: str, runs: int, repeat: int) -> None:
    """In a process whose ``tillvib`` is one side: prints `model run-steps/s` lines."""
    import tillvib as tv

    imp = tv.Implement.preset(preset)
    field = tv.Field.iso8608("C")
    # 0.1 has no control variates: leave them out by name, not by catching a TypeError
    # (which would also swallow one raised inside a batch and run it again with them on)
    extra = {"control": False} if "control" in inspect.signature(tv.batch).parameters else {}
    best = dict.fromkeys(MODELS, float("inf"))
    for _ in range(repeat):
        for model in MODELS:
            t = time.perf_counter()
            tv.batch(
                imp,
                field,
                SPEED,
                DURATION,
                range(runs),
                seed=SEED,
                dt=DT,
                model=model,
                threads=1,
                **extra,
            )
            best[model] = min(best[model], time.perf_counter() - t)
    steps = runs * round(DURATION / DT)
    for model in MODELS:
        print(model, steps / best[model])


def build(tree: Path, package: Path) -> None:
    """The release extension of `tree`, with its Python sources, as `package`/tillvib."""
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "tillvib-py"], cwd=tree, check=True)
    target = Path(os.environ.get("CARGO_TARGET_DIR", tree / "target"))
    shutil.rmtree(package, ignore_errors=True)
    shutil.copytree(
        tree / "python" / "tillvib",
        package / "tillvib",
        ignore=shutil.ignore_patterns("_core*.so", "__pycache__"),
    )
    shutil.copy2(target / "release" / "lib_core.so", package / "tillvib" / "_core.abi3.so")


def checkout(rev: str, cache: Path) -> Path:
    tree = cache / f"tree-{rev}"
    if not (tree / "Cargo.toml").exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), rev], cwd=ROOT, check=True)
    return tree


def pinned(cpu: int) -> list[str]:
    if shutil.which("taskset") and (os.cpu_count() or 1) >= 2:
        return ["taskset", "-c", str(cpu)]
    return []


def round_of(packages: dict[str, Path], preset: str, runs: int, repeat: int, swap: bool) -> dict:
    procs = {}
    for k, (side, pkg) in enumerate(packages.items()):
        env = dict(os.environ, PYTHONPATH=str(pkg), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        cmd = [
            *pinned(k ^ int(swap)),
            sys.executable,
            __file__,
            "--worker",
            preset,
            "--runs",
            str(runs),
            "--repeat",
            str(repeat),
        ]
        procs[side] = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True, cwd="/")
    out = {}
    for side, p in procs.items():
        text, _ = p.communicate()
        if p.returncode:
            raise SystemExit(f"the {side} worker failed ({p.returncode})")
        out[side] = {m: float(v) for m, v in (line.split() for line in text.splitlines())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="a1c6f14", help="the older revision (default: 0.1)")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--runs", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cache", type=Path, default=ROOT / "target" / "side-by-side")
    ap.add_argument("--worker", metavar="PRESET", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a.worker, a.runs, a.repeat)
        return
    a.cache.mkdir(parents=True, exist_ok=True)
    packages = {"old": a.cache / f"pkg-{a.old}", "new": a.cache / "pkg-this-tree"}
    build(checkout(a.old, a.cache), packages["old"])
    build(ROOT, packages["new"])
    info = Path("/proc/cpuinfo")
    names = [
        ln
        for ln in (info.read_text().splitlines() if info.exists() else [])
        if ln.startswith("model name")
    ]
    cpu = names[0].split(":", 1)[1].strip() if names else "?"
    probe = subprocess.run(
        [sys.executable, "-c", "import tillvib; print(tillvib.simd())"],
        env=dict(os.environ, PYTHONPATH=str(packages["new"])),
        capture_output=True,
        text=True,
        cwd="/",
    ).stdout.strip()
    print(f"CPU: {cpu}; this tree's tillvib.simd(): {probe}; old = {a.old}")
    for preset in PRESETS:
        ratios: dict[str, list[float]] = {m: [] for m in MODELS}
        for r in range(a.rounds):
            got = round_of(packages, preset, a.runs, a.repeat, swap=bool(r % 2))
            for m in MODELS:
                ratios[m].append(got["new"][m] / got["old"][m])
                print(
                    f"{preset:10s} {m:9s} round {r + 1}: old {got['old'][m]:.3e}  "
                    f"new {got['new'][m]:.3e} run-steps/s  new/old {ratios[m][-1]:.3f}",
                    flush=True,
                )
        for m in MODELS:
            print(
                f"{preset:10s} {m:9s} median new/old {statistics.median(ratios[m]):.3f} "
                f"(rounds {min(ratios[m]):.3f}-{max(ratios[m]):.3f})"
            )


if __name__ == "__main__":
    main()
