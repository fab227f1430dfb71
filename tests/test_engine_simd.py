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


def test_every_level_gives_the_same_bits():
    results = {level: run_at(level) for level in LEVELS}
    supported = results["avx512"]["simd"]["supported"]
    for level, res in results.items():
        # a cap above what the CPU has falls back to the widest it does have
        expected = LEVELS[min(LEVELS.index(level), LEVELS.index(supported))]
        assert res["simd"]["isa"] == expected
    if supported == "baseline":
        pytest.skip("this CPU has only the baseline level: nothing to compare")
    reference = results["baseline"]
    for level in LEVELS[1:]:
        for key, value in results[level].items():
            if key != "simd":
                # JSON keeps every bit of a float (shortest round-trip repr)
                assert value == reference[key], f"{level} {key}"
