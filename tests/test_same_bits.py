"""The same bits as before issue 16 (carrier vehicle, soil variability, speed- and
depth-dependent soil forces): every new option is off by default, and with it off the
presets give exactly the figures recorded from main before those options existed.

What is pinned, for both presets: the equilibrium, the modes, the depth and roller-force
FRFs and the analytic variances (as float hex), and the SHA-256 of every per-run column,
histogram and spectrum of small campaigns (nonlinear RK4 with control variates, nonlinear
Dormand-Prince, linear) and of one recorded trace per model. The record is
``tests/data/same_bits.json``; it was written by ``python tests/test_same_bits.py
--record`` on main before issue 16 (commit af1c5bd's successor, 2026-12-18) and must never be
re-recorded to make a change pass: a difference here means a default changed a result.

Re-recorded since, each time for a change of the method that the CHANGELOG gives (issue
21; the analysis, the linear records and every control statistic kept their bits each
time): the nonlinear records for the stage-exact input and the located time fractions;
the nonlinear RK4 records for the landings' sub-steps and the crossings located on the
quadratic; the campaign records (the analysis kept its bits) for the surface's
interpolation weights formed once per position, A + a·D, instead of the sums Σ A c +
a Σ D c (the same surface to 1e-17 m; issue 21, item 2).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tillvib

RECORD = Path(__file__).parent / "data" / "same_bits.json"
PRESETS = ("row-unit", "cultivator")
SPEED = 12 / 3.6
FREQS = [0.3, 1.0, 2.5, 4.0, 7.5, 12.0, 25.0]


def _hex(values: Any) -> list[str]:
    return [float(v).hex() for v in np.ravel(np.asarray(values, dtype=float))]


def _digest(array: Any) -> str:
    a = np.ascontiguousarray(np.asarray(array))
    return hashlib.sha256(a.dtype.str.encode() + str(a.shape).encode() + a.tobytes()).hexdigest()


def _analysis(name: str) -> dict[str, Any]:
    imp = tillvib.Implement.preset(name)
    eq = imp.equilibrium()
    modes = imp.modes()
    frf = imp.depth_frf(FREQS, SPEED)
    forces = imp.roller_force_frf(FREQS, SPEED)
    var = imp.variance(SPEED, "C")
    return {
        "equilibrium": _hex(list(eq.q) + list(eq.roller_load) + [eq.working_depth]),
        "modes": _hex([m.natural_frequency for m in modes] + [m.damping_ratio for m in modes]),
        "depth_frf": _hex(np.concatenate([frf.real, frf.imag])),
        "roller_force_frf": _hex(np.concatenate([forces.real.ravel(), forces.imag.ravel()])),
        "variance": _hex([var.depth, var.roller_force[0], var.roller_force[1]]),
    }


def _campaign(name: str, model: str, method: str | None) -> dict[str, str]:
    imp = tillvib.Implement.preset(name)
    kwargs: dict[str, Any] = {}
    if method is not None:
        kwargs["method"] = method
    if method == "dopri5":
        res = tillvib.simulate(imp, "C", SPEED, 3.0, model=model, seed=5, run=2, **kwargs)
        return {
            "trace." + k: _digest(getattr(res, k))
            for k in ("t", "q", "depth_deviation", "roller_force")
        }
    mc = tillvib.monte_carlo(imp, "C", SPEED, 4.0, runs=6, seed=3, model=model, progress=False)
    out = {"table." + k: _digest(v) for k, v in sorted(mc.table.items())}
    # the record's layout is 200 bins of tolerance/10; every one of its edges is an edge of
    # the engine's 2000 bins of tolerance/100 (issue 21), so ten of those merged are one
    out["histogram"] = _digest(mc.histogram_counts.reshape(200, -1).sum(axis=1))
    out["spectra"] = _digest(mc.spectra)
    trace = tillvib.simulate(imp, "C", SPEED, 3.0, model=model, seed=5, run=2)
    out.update(
        {
            "trace." + k: _digest(getattr(trace, k))
            for k in ("t", "q", "depth_deviation", "roller_force")
        }
    )
    return out


CASES = [
    (n, m, meth)
    for n in PRESETS
    for (m, meth) in (("nonlinear", None), ("nonlinear", "dopri5"), ("linear", None))
]


def _current() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in PRESETS:
        out[f"{name}/analysis"] = _analysis(name)
    for name, model, method in CASES:
        out[f"{name}/{model}/{method or 'default'}"] = _campaign(name, model, method)
    return out


@pytest.fixture(scope="module")
def record() -> dict[str, Any]:
    return json.loads(RECORD.read_text())


@pytest.mark.parametrize("name", PRESETS)
def test_analysis_bits(record: dict[str, Any], name: str) -> None:
    assert _analysis(name) == record[f"{name}/analysis"]


@pytest.mark.parametrize(("name", "model", "method"), CASES)
def test_campaign_bits(record: dict[str, Any], name: str, model: str, method: str | None) -> None:
    got = _campaign(name, model, method)
    want = record[f"{name}/{model}/{method or 'default'}"]
    changed = sorted(k for k in want if got.get(k) != want[k])
    assert set(got) == set(want) and not changed, f"changed: {changed}"


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    RECORD.write_text(json.dumps(_current(), indent=1, sort_keys=True) + "\n")
    print("recorded", RECORD)
