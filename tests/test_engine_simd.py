"""The engine's SIMD levels (docs/engine.md, "SIMD and instruction sets"): every level
the CPU supports gives the same bits, and `TILLVIB_SIMD` caps the level."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import tillvib as tv

LEVELS = ["baseline", "avx2", "avx512"]

# Each level runs in its own process: the level is chosen once per process.
SCRIPT = """
import json, sys
import tillvib as tv
out = {"simd": tv.simd()}
for preset in ["row-unit", "cultivator"]:
    imp = tv.Implement.preset(preset)
    for model in ["nonlinear", "linear"]:
        res = tv.batch(imp, tv.Field.iso8608("D"), speed=3.0, duration=3.0, runs=11, seed=7,
                       model=model, record=[4], spectrum_runs=[9], progress=None)
        key = preset + "/" + model
        out[key] = {k: v.tolist() for k, v in res.stats.items()}
        out[key]["hist"] = res.histogram_counts.tolist()
        out[key]["trace"] = res.traces[4].depth_deviation.tolist()
        out[key]["spectrum"] = res.spectra[0].tolist()
json.dump(out, sys.stdout)
"""


def run_at(level: str) -> dict:
    env = dict(os.environ, TILLVIB_SIMD=level)
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(done.stdout)


def test_the_level_reported_is_supported_and_capped():
    s = tv.simd()
    assert s["isa"] in LEVELS and s["supported"] in LEVELS
    assert LEVELS.index(s["isa"]) <= LEVELS.index(s["supported"])
    assert s["lanes"] == (8 if s["isa"] == "avx512" else 4)


@pytest.fixture(scope="module")
def baseline() -> dict:
    return run_at("baseline")


@pytest.mark.parametrize("level", LEVELS)
def test_a_cap_above_the_cpu_falls_back_to_its_widest_level(level: str, baseline: dict):
    supported = baseline["simd"]["supported"]
    res = baseline if level == "baseline" else run_at(level)
    assert res["simd"]["isa"] == LEVELS[min(LEVELS.index(level), LEVELS.index(supported))]


@pytest.mark.parametrize("level", LEVELS[1:])
def test_every_level_gives_the_baseline_bits(level: str, baseline: dict):
    supported = baseline["simd"]["supported"]
    if LEVELS.index(level) > LEVELS.index(supported):
        pytest.skip(f"this CPU has no {level} (its widest level is {supported})")
    res = run_at(level)
    assert res["simd"]["isa"] == level
    for key, value in res.items():
        if key != "simd":
            # JSON keeps every bit of a float (shortest round-trip repr)
            assert value == baseline[key], f"{level} {key}"
