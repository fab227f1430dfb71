"""The cost of reading a field across the row (issue 23, item 1): tracks of the surface,
of the soil and of a survey of parallel lines, each against one track read the same way,
measured in one run of this script.

Each case prints the best of ``--repeat`` calls (each call timed on its own; the
per-call figure of the shortest) of the one-track read and of the many-track read, and
their ratio, with ``tillvib.simd()`` and the CPU. The ratio is what to compare between
machines and sessions; on a busy machine take it, not the times.

Cases (twelve rows 0.76 m apart, dx = 5 cm):

- ``surface``: ``Field.sample_tracks`` of ISO class C (isotropic coherence, 16
  directions) against ``Field.sample``, over 30 m and 300 m;
- ``soil``: ``SoilVariability.sample_tracks`` (L_y = 2 m, 16 modes) against
  ``SoilVariability.sample``, over 30 m and 300 m;
- ``survey``: ``Field.sample_tracks`` of a survey of 13 lines of 30 001 points (300 m)
  against ``Field.sample`` of it, over 290 m;
- ``campaign``: ``tillvib.batch`` of the row unit on ``Field.track(0.76)`` (16 and 4
  directions) against the same batch on the field (ISO class C, 12 km/h, 64 runs of
  30 s, nonlinear, one thread). Its "12 tracks" column is the campaign on one track.

``python benches/tracks.py [--repeat 7]``
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np


def best(call: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    import tillvib as tv

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=7, help="calls per figure (best of)")
    args = parser.parse_args()
    rows = list(np.arange(12) * 0.76 - 4.18)
    dx = 0.05
    field = tv.Field.iso8608("C")
    soil = tv.SoilVariability(0.3, 5.0, lateral_correlation_length=2.0)
    x = np.linspace(0.0, 300.0, 30001)
    lines = np.stack([0.01 * np.sin((k + 1) * x) for k in range(13)])
    survey = tv.Field.measured(x, lines, y=np.arange(-6, 7) * 0.76)
    cases: list[tuple[str, Callable[[], object], Callable[[], object]]] = []
    for length in (30.0, 300.0):
        n = round(length / dx) + 1
        cases.append(
            (
                f"surface {length:g} m",
                lambda length=length: field.sample(length, dx, 1),
                lambda length=length: field.sample_tracks(length, dx, 1, rows),
            )
        )
        cases.append(
            (
                f"soil {length:g} m",
                lambda n=n: soil.sample(1, 0, dx, n),
                lambda n=n: soil.sample_tracks(1, 0, dx, n, rows),
            )
        )
    cases.append(
        (
            "survey 290 m",
            lambda: survey.sample(290.0, dx, 0),
            lambda: survey.sample_tracks(290.0, dx, 0, rows),
        )
    )
    imp = tv.Implement.preset("row-unit")
    for directions in (16, 4):
        track = field.track(0.76, directions=directions)
        cases.append(
            (
                f"campaign d={directions}",
                lambda: tv.batch(imp, field, 12 / 3.6, 30.0, runs=64, seed=1, threads=1),
                lambda track=track: tv.batch(
                    imp, track, 12 / 3.6, 30.0, runs=64, seed=1, threads=1
                ),
            )
        )
    print(f"tillvib {tv.__version__}, simd {tv.simd()}, {cpu()}; twelve tracks, dx = {dx} m")
    print(f"{'case':<16} {'one track':>12} {'12 tracks':>12} {'ratio':>7}")
    for name, one, many in cases:
        a, b = best(one, args.repeat), best(many, args.repeat)
        print(f"{name:<16} {a * 1e3:>9.3f} ms {b * 1e3:>9.3f} ms {b / a:>7.1f}")


if __name__ == "__main__":
    main()
