"""Hostile inputs to the public Python API (issue 13): every public function and
constructor of ``tillvib.__all__`` and the methods taking user values get, for each
parameter in turn, values of every wrong type and out of every range (None, bools, numpy
scalars, NaN/±inf, negative/zero/huge numbers, strings, bytes, lists, dicts, objects).

Each case must end in (a) a :class:`tillvib.TillvibError` whose ``parameter`` names the
input (or a nested key of it; a file as a whole may instead name its ``path``), (b) a
documented warning, or (c) a result — never a generic exception (TypeError, ValueError,
OverflowError, KeyError, IndexError, ZeroDivisionError …), a ``PanicException``, an
abort or a hang (each case runs under a ``signal.alarm`` timeout, and
``faulthandler`` ends the process if native code does not return).

Where a value cannot be meant (a string for a speed, a float for a seed, a bool for a
mass), the case must be an error, not a result: nothing is silently coerced.

Left out on purpose (another engineer owns them in the Rust engine): memory-size cases
(huge durations, huge run counts) and runs that leave the model's domain.
"""

from __future__ import annotations

import faulthandler
import math
import signal
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tillvib
from interrupting import interrupt
from tillvib import Field, Implement, MonteCarloResult, TillvibError, paper

TIMEOUT_S = 20


class Timeout(BaseException):
    """A case ran longer than TIMEOUT_S (a BaseException so no `except Exception` eats it)."""


class Opaque:
    """An object of no type tillvib knows."""

    def __repr__(self) -> str:
        return "<Opaque>"


#: The hostile values, by label (the label is the test id).
HOSTILE: dict[str, Any] = {
    "None": None,
    "True": True,
    "False": False,
    "np.int64(3)": np.int64(3),
    "np.float64(2.5)": np.float64(2.5),
    "np.bool_(True)": np.bool_(True),
    "nan": math.nan,
    "inf": math.inf,
    "-inf": -math.inf,
    "-1": -1,
    "0": 0,
    "-0.5": -0.5,
    "1e300": 1e300,
    "2**70": 2**70,
    "str": "abc",
    "numeric-str": "3",
    "bytes": b"x",
    "empty-list": [],
    "list": [1, 2],
    "empty-dict": {},
    "dict": {"a": 1},
    "object": Opaque(),
}

HUGE = {"1e300", "2**70"}
NON_NUMBERS = {
    "None",
    "True",
    "False",
    "np.bool_(True)",
    "str",
    "numeric-str",
    "bytes",
    "empty-list",
    "list",
    "empty-dict",
    "dict",
    "object",
}
NON_FINITE = {"nan", "inf", "-inf"}
NOT_POSITIVE = {"-1", "0", "-0.5"}
FLOATS = {"np.float64(2.5)", "-0.5", "1e300"}

# What each kind of parameter must refuse (as a TillvibError): labels of HOSTILE.
REJECT: dict[str, set[str]] = {
    "real": NON_NUMBERS | NON_FINITE,
    "positive": NON_NUMBERS | NON_FINITE | NOT_POSITIVE,
    "optional-positive": (NON_NUMBERS - {"None"}) | NON_FINITE | NOT_POSITIVE,
    "int": NON_NUMBERS | NON_FINITE | FLOATS | {"-1", "-0.5"},
    "optional-int": (NON_NUMBERS - {"None"}) | NON_FINITE | FLOATS | {"-1", "-0.5"},
    "count": NON_NUMBERS | NON_FINITE | FLOATS | {"-1", "0", "-0.5"},
    "flag": set(HOSTILE) - {"True", "False", "np.bool_(True)"},
    "choice": set(HOSTILE),
    "field": set(HOSTILE),
    "implement": set(HOSTILE),
    "path": set(HOSTILE),
    "mapping": set(HOSTILE) - {"empty-dict"},
    "array": NON_NUMBERS - {"list", "empty-list"},
    "any": set(),
}


@dataclass
class Case:
    """One parameter of one entry point: ``call(value)`` calls it with the parameter
    set to ``value`` and every other argument valid."""

    name: str
    parameter: str
    kind: str
    call: Callable[[Any], Any]
    skip: set[str] = field(default_factory=set)
    # names the error may give besides `parameter` (aliases, nested keys)
    names: tuple[str, ...] = ()


@pytest.fixture(scope="module", autouse=True)
def _in_scratch_directory(tmp_path_factory):
    """Relative paths the cases give (a checkpoint "abc") land in a scratch directory."""
    import os

    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("hostile"))
    yield
    os.chdir(here)


@pytest.fixture(scope="module", autouse=True)
def _watchdog():
    """If native code never returns to Python (where the alarm fires), dump the
    tracebacks and end the process rather than hang the suite."""
    faulthandler.dump_traceback_later(TIMEOUT_S * 60, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


def _alarm(signum, frame):
    raise Timeout(f"no answer within {TIMEOUT_S} s")


def run_case(call: Callable[[], Any]) -> tuple[str, Any]:
    """("result", value) | ("error", exc) | ("warning", warnings), under the alarm."""
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT_S)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                out = call()
            except TillvibError as err:
                return "error", err
        tillvib_warnings = [w for w in caught if w.filename and "tillvib" in w.filename]
        if caught:
            return "warning", caught
        del tillvib_warnings
        return "result", out
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def check(case: Case, label: str, value: Any) -> str:
    kind, out = run_case(lambda: case.call(value))
    if kind == "error" and not isinstance(out, tillvib.ParameterError):
        # a number of the right type for which the model has no answer (statically
        # unstable, no convergence): a documented error, not an input error
        assert label not in REJECT[case.kind], (
            f"{case.name}({case.parameter}={label}): {type(out).__name__} instead of a "
            f"ParameterError naming {case.parameter}: {out}"
        )
        return "domain"
    if kind == "error":
        names = (case.parameter, *case.names)
        err = out
        param = err.parameter
        ok = param is not None and (
            case.kind == "mapping"  # a mapping's error names the key inside it
            or any(param == n or param.startswith((f"{n}.", f"{n}[")) for n in names)
        )
        if not ok and case.kind == "path" and err.path is not None:
            ok = True
        assert ok, (
            f"{case.name}({case.parameter}={label}): {type(err).__name__} names "
            f"parameter={param!r}, expected {names}: {err}"
        )
        if isinstance(err, tillvib.ParameterError):
            assert err.fix or param is None, f"{case.name}: error without a fix: {err}"
        return "error"
    assert label not in REJECT[case.kind], (
        f"{case.name}({case.parameter}={label}) was accepted ({kind}: {out!r:.200}); "
        f"a {case.kind} parameter must refuse it"
    )
    return kind


# --------------------------------------------------------------------------- the cases

IMP = Implement.preset("row-unit")
BASE = IMP.to_dict()
FIELD = Field.iso8608("C")
SHORT = dict(speed=3.0, duration=1.0)


def _with(d: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    out = dict(d)
    out[key] = value
    return out


def _roller(value: Any, key: str) -> dict[str, Any]:
    d = {k: v for k, v in BASE.items()}
    rollers = [dict(r) for r in BASE["rollers"]]
    rollers[0][key] = value
    d["rollers"] = rollers
    return d


def _mc_result() -> MonteCarloResult:
    return tillvib.monte_carlo(IMP, FIELD, 3.0, 1.0, runs=2, progress=False)


def _measurement() -> dict[str, Any]:
    t = np.arange(64) * 0.01
    return {
        "t": t,
        "depth_deviation": np.sin(t),
        "speed": 2.0,
        "x": np.linspace(-5.0, 5.0, 101),
        "z": 0.01 * np.sin(3.0 * np.linspace(-5.0, 5.0, 101)),
    }


MEASUREMENT = _measurement()


#: A geometry that makes a coefficient of (6) vanish or overflow is refused naming the
#: coefficient (a, b, c, d), its fix naming the inputs of (7)-(10).
DERIVED = ("a", "b", "c", "d")


def cases() -> list[Case]:
    out: list[Case] = []
    add = out.append
    # Implement(...) and from_dict: every top-level parameter, one roller key
    numeric = ("h_a", "l_ab", "phi0", "m", "i_e", "c3", "k3", "p_z", "p_x", "k_h", "c_h", "tau_h")
    for key in numeric:
        add(Case("Implement", key, "real", lambda v, key=key: Implement(**_with(BASE, key, v))))
    add(Case("Implement", "hitch", "choice", lambda v: Implement(**_with(BASE, "hitch", v))))
    for key in ("e", "w"):
        # a list of two numbers is a point [x, z]
        add(Case("Implement", key, "array", lambda v, key=key: Implement(**_with(BASE, key, v))))
    add(Case("Implement", "rollers", "implement", lambda v: Implement(**_with(BASE, "rollers", v))))
    for key in ("k", "r", "c"):
        add(
            Case(
                "Implement",
                f"rollers[0].{key}",
                "real",
                lambda v, key=key: Implement(**_roller(v, key)),
            )
        )
    add(
        Case(
            "Implement.from_dict",
            "params",
            "mapping",
            lambda v: Implement.from_dict(v),
            names=("hitch",),
        )
    )
    add(
        Case("Implement.preset", "name", "choice", lambda v: Implement.preset(v), names=("preset",))
    )
    add(Case("Implement.from_toml", "path", "path", lambda v: Implement.from_toml(v)))
    # the linear model's methods
    add(Case("depth_rms", "speed", "positive", lambda v: IMP.depth_rms(v, FIELD)))
    add(Case("depth_rms", "field", "field", lambda v: IMP.depth_rms(3.0, v)))
    add(Case("depth_variance", "speed", "positive", lambda v: IMP.depth_variance(v, FIELD)))
    add(Case("depth_variance", "field", "field", lambda v: IMP.depth_variance(3.0, v)))
    add(Case("variance", "speed", "positive", lambda v: IMP.variance(v, FIELD)))
    add(Case("variance", "field", "field", lambda v: IMP.variance(3.0, v)))
    add(Case("variance", "rtol", "positive", lambda v: IMP.variance(3.0, FIELD, v)))
    for name in ("depth_frf", "roller_force_frf"):
        meth = getattr(IMP, name)
        add(Case(name, "freq_hz", "array", lambda v, meth=meth: meth(v, 3.0)))
        add(Case(name, "speed", "positive", lambda v, meth=meth: meth([1.0, 2.0], v)))
    add(Case("depth_spectrum", "freq_hz", "array", lambda v: IMP.depth_spectrum(v, 3.0, FIELD)))
    add(Case("depth_spectrum", "speed", "positive", lambda v: IMP.depth_spectrum([1.0], v, FIELD)))
    add(Case("depth_spectrum", "field", "field", lambda v: IMP.depth_spectrum([1.0], 3.0, v)))
    add(Case("equilibrium", "heights", "array", lambda v: IMP.equilibrium(v)))
    add(Case("pose", "q", "array", lambda v: IMP.pose(v)))
    add(Case("pose", "heights", "array", lambda v: IMP.pose([0.0], v)))
    add(Case("accelerations", "q", "array", lambda v: IMP.accelerations(v, [0.0])))
    add(Case("accelerations", "qd", "array", lambda v: IMP.accelerations([0.0], v)))
    add(Case("accelerations", "heights", "array", lambda v: IMP.accelerations([0.0], [0.0], v)))
    add(Case("accelerations", "rates", "array", lambda v: IMP.accelerations([0.0], [0.0], rates=v)))
    add(
        Case(
            "accelerations",
            "bilateral",
            "flag",
            lambda v: IMP.accelerations([0.0], [0.0], bilateral=v),
        )
    )
    # Field
    add(Case("Field.iso8608", "iso_class", "choice", lambda v: Field.iso8608(v), names=("class",)))
    add(Case("Field.iso8608", "w", "real", lambda v: Field.iso8608("C", v)))
    add(Case("Field.iso8608", "band", "array", lambda v: Field.iso8608("C", 2.0, v), skip={"None"}))
    add(Case("Field.psd", "gd0", "positive", lambda v: Field.psd(v)))
    add(Case("Field.psd", "w", "real", lambda v: Field.psd(1e-4, v)))
    add(Case("Field.psd", "band", "array", lambda v: Field.psd(1e-4, 2.0, v), skip={"None"}))
    add(
        Case(
            "Field.measured",
            "x",
            "array",
            lambda v: Field.measured(v, [0.0, 0.1, 0.0]),
            names=("z",),
        )
    )
    add(Case("Field.measured", "z", "array", lambda v: Field.measured([0.0, 1.0, 2.0], v)))
    add(Case("Field.from_csv", "path", "path", lambda v: Field.from_csv(v)))
    add(Case("Field.from_dict", "d", "mapping", lambda v: Field.from_dict(v), names=("kind",)))
    add(Case("Field.sample", "length", "positive", lambda v: FIELD.sample(v, 0.02, 1), skip=HUGE))
    # a tiny dx asks for too many samples of the length: that error names the length
    # ("shorten it, increase dx"); the two are one request
    add(
        Case(
            "Field.sample", "dx", "positive", lambda v: FIELD.sample(25.0, v, 1), names=("length",)
        )
    )
    add(Case("Field.sample", "seed", "int", lambda v: FIELD.sample(25.0, 0.02, v)))
    add(Case("Field.sample", "run", "int", lambda v: FIELD.sample(25.0, 0.02, 1, v)))
    add(
        Case(
            "Field.sample_runs",
            "length",
            "positive",
            lambda v: FIELD.sample_runs(v, 0.02, 1, [0]),
            skip=HUGE,
        )
    )
    add(
        Case(
            "Field.sample_runs",
            "dx",
            "positive",
            lambda v: FIELD.sample_runs(25.0, v, 1, [0]),
            names=("length",),
        )
    )
    add(Case("Field.sample_runs", "seed", "int", lambda v: FIELD.sample_runs(25.0, 0.02, v, [0])))
    add(Case("Field.sample_runs", "runs", "array", lambda v: FIELD.sample_runs(25.0, 0.02, 1, v)))
    add(
        Case(
            "Field.sample_runs",
            "threads",
            "optional-int",
            lambda v: FIELD.sample_runs(25.0, 0.02, 1, [0], v),
        )
    )
    add(Case("Field.envelope", "radius", "positive", lambda v: FIELD.envelope(v, 25.0, 0.02)))
    add(
        Case(
            "Field.envelope",
            "length",
            "optional-positive",
            lambda v: FIELD.envelope(0.2, v, 0.02),
            skip=HUGE,
        )
    )
    add(Case("Field.envelope", "dx", "optional-positive", lambda v: FIELD.envelope(0.2, 25.0, v)))
    add(Case("Field.envelope", "seed", "int", lambda v: FIELD.envelope(0.2, 25.0, 0.02, v)))
    # engine entry points
    sim = lambda **kw: tillvib.simulate(IMP, FIELD, **{**SHORT, **kw})  # noqa: E731
    add(Case("simulate", "implement", "implement", lambda v: tillvib.simulate(v, FIELD, **SHORT)))
    add(Case("simulate", "field", "field", lambda v: tillvib.simulate(IMP, v, **SHORT)))
    add(Case("simulate", "speed", "positive", lambda v: sim(speed=v), skip=HUGE))
    add(Case("simulate", "duration", "positive", lambda v: sim(duration=v), skip=HUGE))
    add(Case("simulate", "dt", "optional-positive", lambda v: sim(dt=v), skip=HUGE))
    add(Case("simulate", "model", "choice", lambda v: sim(model=v)))
    add(Case("simulate", "method", "choice", lambda v: sim(method=v)))
    add(Case("simulate", "seed", "int", lambda v: sim(seed=v)))
    add(Case("simulate", "run", "int", lambda v: sim(run=v)))
    add(
        Case(
            "simulate",
            "warmup",
            "optional-positive",
            lambda v: sim(warmup=v),
            skip=HUGE | {"0"},
            names=("duration",),
        )
    )
    add(Case("simulate", "decimate", "count", lambda v: sim(decimate=v)))
    add(Case("simulate", "roller_envelope", "flag", lambda v: sim(roller_envelope=v)))
    add(Case("simulate", "tolerance", "positive", lambda v: sim(tolerance=v)))
    add(Case("simulate", "rtol", "positive", lambda v: sim(rtol=v, method="dopri5")))
    bat = lambda **kw: tillvib.batch(IMP, FIELD, **{**SHORT, "runs": 2, **kw})  # noqa: E731
    add(Case("batch", "runs", "array", lambda v: bat(runs=v), skip=HUGE))
    add(Case("batch", "speed", "positive", lambda v: bat(speed=v), skip=HUGE))
    add(Case("batch", "seed", "int", lambda v: bat(seed=v)))
    add(Case("batch", "model", "choice", lambda v: bat(model=v)))
    add(Case("batch", "tolerance", "positive", lambda v: bat(tolerance=v)))
    add(Case("batch", "record", "array", lambda v: bat(record=v), skip={"None"}))
    add(Case("batch", "spectrum_runs", "array", lambda v: bat(spectrum_runs=v), skip={"None"}))
    add(Case("batch", "progress", "any", lambda v: bat(progress=v)))
    add(Case("batch", "threads", "optional-int", lambda v: bat(threads=v)))
    add(Case("batch", "roller_envelope", "flag", lambda v: bat(roller_envelope=v)))

    def mc(**kw):
        return tillvib.monte_carlo(IMP, FIELD, **{**SHORT, "runs": 2, "progress": False, **kw})

    add(
        Case(
            "monte_carlo",
            "implement",
            "implement",
            lambda v: tillvib.monte_carlo(v, FIELD, 3.0, 1.0, 2, progress=False),
        )
    )
    add(
        Case(
            "monte_carlo",
            "field",
            "field",
            lambda v: tillvib.monte_carlo(IMP, v, 3.0, 1.0, 2, progress=False),
        )
    )
    add(Case("monte_carlo", "speed", "positive", lambda v: mc(speed=v), skip=HUGE))
    add(Case("monte_carlo", "duration", "positive", lambda v: mc(duration=v), skip=HUGE))
    add(Case("monte_carlo", "runs", "count", lambda v: mc(runs=v), skip=HUGE))
    add(Case("monte_carlo", "seed", "int", lambda v: mc(seed=v)))
    add(Case("monte_carlo", "model", "choice", lambda v: mc(model=v)))
    add(Case("monte_carlo", "dt", "optional-positive", lambda v: mc(dt=v), skip=HUGE))
    add(Case("monte_carlo", "tolerance", "positive", lambda v: mc(tolerance=v)))
    add(Case("monte_carlo", "executor", "any", lambda v: mc(executor=v)))
    add(Case("monte_carlo", "shard_size", "optional-int", lambda v: mc(shard_size=v), skip=set()))
    add(Case("monte_carlo", "checkpoint", "any", lambda v: mc(checkpoint=v), skip={"None"}))
    add(Case("monte_carlo", "progress", "flag", lambda v: mc(progress=v)))
    result = _mc_result()
    add(Case("MonteCarloResult.replay", "i", "int", lambda v: result.replay(v)))
    trace = tillvib.simulate(IMP, FIELD, **SHORT)

    def film(**kw):
        args = {"path": "run.gif", "duration": 0.1, "dpi": 20, "figsize": (2, 2), **kw}
        return trace.animate(args.pop("path"), **args)

    add(Case("Trace.animate", "path", "path", lambda v: film(path=v)))
    add(Case("Trace.animate", "fps", "positive", lambda v: film(fps=v), skip=HUGE))
    add(Case("Trace.animate", "duration", "optional-positive", lambda v: film(duration=v)))
    add(Case("Trace.animate", "stride", "optional-int", lambda v: film(stride=v)))
    add(Case("Trace.animate", "dpi", "positive", lambda v: film(dpi=v)))
    add(Case("Trace.animate", "figsize", "array", lambda v: film(figsize=v)))
    add(Case("Trace.pose", "i", "int", lambda v: trace.pose(v), skip={"-1"}))
    add(Case("MonteCarloResult.load", "path", "path", lambda v: MonteCarloResult.load(v)))

    # design studies
    def sw(**kw):
        return tillvib.sweep(
            IMP, **{"params": {"m": [1.0 * BASE["m"]]}, "field": FIELD, "speed": 3.0, **kw}
        )

    add(
        Case(
            "sweep", "implement", "implement", lambda v: tillvib.sweep(v, {"m": [10.0]}, FIELD, 3.0)
        )
    )
    add(Case("sweep", "params", "mapping", lambda v: sw(params=v)))
    add(Case("sweep", "params.m", "array", lambda v: sw(params={"m": v}), names=("params",)))
    add(Case("sweep", "field", "field", lambda v: sw(field=v)))
    add(Case("sweep", "speed", "positive", lambda v: sw(speed=v), skip=HUGE))
    add(Case("sweep", "metric", "any", lambda v: sw(metric=v)))
    add(Case("sweep", "method", "choice", lambda v: sw(method=v)))
    add(Case("sweep", "tolerance", "positive", lambda v: sw(tolerance=v)))
    add(Case("sweep", "workers", "optional-int", lambda v: sw(workers=v), skip={"np.int64(3)"}))

    def op(**kw):
        return tillvib.optimize(
            IMP,
            **{
                "bounds": {"m": (0.8 * BASE["m"], 1.2 * BASE["m"])},
                "field": FIELD,
                "speed": 3.0,
                "starts": 0,
                "maxiter": 2,
                **kw,
            },
        )

    add(
        Case(
            "optimize",
            "implement",
            "implement",
            lambda v: tillvib.optimize(v, {"m": (1, 2)}, FIELD, 3.0),
        )
    )
    add(Case("optimize", "bounds", "mapping", lambda v: op(bounds=v)))
    add(Case("optimize", "bounds.m", "array", lambda v: op(bounds={"m": v}), names=("bounds",)))
    add(Case("optimize", "field", "field", lambda v: op(field=v)))
    add(Case("optimize", "speed", "positive", lambda v: op(speed=v), skip=HUGE))
    add(Case("optimize", "objective", "choice", lambda v: op(objective=v)))
    add(
        Case(
            "optimize",
            "constraints",
            "any",
            lambda v: op(constraints=v),
            skip={"None", "empty-dict"},
        )
    )
    add(Case("optimize", "tolerance", "positive", lambda v: op(tolerance=v)))
    add(Case("optimize", "starts", "int", lambda v: op(starts=v), skip=HUGE | {"np.int64(3)"}))
    add(Case("optimize", "seed", "int", lambda v: op(seed=v)))
    add(Case("optimize", "maxiter", "count", lambda v: op(maxiter=v), skip=HUGE | {"np.int64(3)"}))

    def se(**kw):
        return tillvib.sensitivity(IMP, **{"field": FIELD, "speed": 3.0, "params": ["m"], **kw})

    add(
        Case(
            "sensitivity",
            "implement",
            "implement",
            lambda v: tillvib.sensitivity(v, FIELD, 3.0, params=["m"]),
        )
    )
    add(Case("sensitivity", "field", "field", lambda v: se(field=v)))
    add(Case("sensitivity", "speed", "positive", lambda v: se(speed=v), skip=HUGE))
    add(Case("sensitivity", "metric", "choice", lambda v: se(metric=v)))
    add(Case("sensitivity", "params", "array", lambda v: se(params=v), skip={"None"}))
    add(Case("sensitivity", "step", "positive", lambda v: se(step=v)))
    add(Case("sensitivity", "tolerance", "positive", lambda v: se(tolerance=v)))

    def idf(**kw):
        return tillvib.identify(
            IMP,
            **{
                "measurement": MEASUREMENT,
                "params": ["m"],
                "forward": "filter",
                "max_nfev": 2,
                **kw,
            },
        )

    add(
        Case(
            "identify",
            "implement",
            "implement",
            lambda v: tillvib.identify(v, MEASUREMENT, ["m"], forward="filter", max_nfev=2),
        )
    )
    add(Case("identify", "measurement", "mapping", lambda v: idf(measurement=v)))
    for key in ("t", "depth_deviation", "speed", "x"):
        add(
            Case(
                "identify",
                f"measurement.{key}",
                "array",
                lambda v, key=key: idf(measurement=_with(MEASUREMENT, key, v)),
                names=("measurement", "params"),
            )
        )
    add(Case("identify", "params", "array", lambda v: idf(params=v)))
    add(Case("identify", "forward", "choice", lambda v: idf(forward=v)))
    add(Case("identify", "model", "choice", lambda v: idf(model=v)))
    add(
        Case(
            "identify", "max_nfev", "count", lambda v: idf(max_nfev=v), skip=HUGE | {"np.int64(3)"}
        )
    )
    # the paper layer
    for key in ("l_ab", "m3"):
        add(
            Case(
                "paper.c1_threshold",
                key,
                "real",
                lambda v, key=key: paper.c1_threshold(**{key: v}),
                names=DERIVED,
            )
        )
    for fn in (
        paper.resolve,
        paper.coefficients,
        paper.characteristic_points,
        paper.spectrum_peak_frequency,
        paper.study,
    ):
        for key in ("c1", "l_ab", "m3"):
            add(
                Case(
                    f"paper.{fn.__name__}",
                    key,
                    "real",
                    lambda v, fn=fn, key=key: fn(**{"c1": 5000.0, key: v}),
                    skip=HUGE,
                    names=DERIVED,
                )
            )
    for fn in (
        paper.transient,
        paper.displacement,
        paper.frequency_response,
        paper.transient_spectrum,
    ):
        add(
            Case(
                f"paper.{fn.__name__}",
                "t" if fn in (paper.transient, paper.displacement) else "omega",
                "array",
                lambda v, fn=fn: fn(v, c1=5000.0),
            )
        )
        add(
            Case(
                f"paper.{fn.__name__}",
                "coeffs",
                "any",
                lambda v, fn=fn: fn([0.1, 0.2], coeffs=v),
                skip={"None"},
            )
        )
        add(Case(f"paper.{fn.__name__}", "c1", "real", lambda v, fn=fn: fn([0.1, 0.2], c1=v)))
    add(
        Case(
            "paper.published_observations",
            "quantities",
            "array",
            lambda v: paper.published_observations(v),
            names=("quantity",),
        )
    )
    add(
        Case(
            "paper.published_observations",
            "tables",
            "array",
            lambda v: paper.published_observations(tables=v),
        )
    )
    add(
        Case("paper.identify", "unknowns", "array", lambda v: paper.identify(v), names=("abc", "3"))
    )
    add(
        Case(
            "paper.identify",
            "observations",
            "array",
            lambda v: paper.identify(observations=v),
            skip={"None"},
        )
    )
    add(
        Case(
            "paper.identify",
            "quantities",
            "array",
            lambda v: paper.identify(quantities=v),
            names=("quantity", "observations"),
        )
    )
    add(
        Case(
            "paper.identify",
            "initial",
            "mapping",
            lambda v: paper.identify(initial=v),
            skip={"None", "empty-dict"},
        )
    )
    add(
        Case("paper.identify", "absolute_sigma", "flag", lambda v: paper.identify(absolute_sigma=v))
    )
    add(Case("paper.identify", "k1", "real", lambda v: paper.identify(k1=v), skip=HUGE))
    return out


CASES = cases()
PARAMS = [
    pytest.param(case, label, id=f"{case.name}-{case.parameter}-{label}")
    for case in CASES
    for label in HOSTILE
    if label not in case.skip
]


@pytest.mark.parametrize(("case", "label"), PARAMS)
def test_hostile_parameter(case: Case, label: str) -> None:
    check(case, label, HOSTILE[label])


NUMERIC = [c for c in CASES if c.kind in ("real", "positive", "int", "count")]


@settings(deadline=None)  # examples: the profile's (fast: 40, thorough: 1000)
@given(
    index=st.integers(0, len(NUMERIC) - 1),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True, min_value=None, max_value=None),
        st.integers(-(2**80), 2**80),
        st.text(max_size=4),
        st.booleans(),
        st.none(),
    ),
)
def test_numeric_parameters_take_random_values(index: int, value: Any) -> None:
    """Random numbers, strings and flags into every numeric parameter: an error naming
    it or a result, never a generic exception; no bool or string is taken for a number."""
    case = NUMERIC[index]
    if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > 1e6:
        if case.skip & HUGE:
            return  # memory-size and out-of-domain cases belong to the engine's budget
    check(case, _label_of(case, value), value)


def _label_of(case: Case, value: Any) -> str:
    """The HOSTILE label whose rule applies to ``value`` ("any" for none)."""
    if value is None:
        return "None"
    if isinstance(value, bool):
        return "True"
    if isinstance(value, str):
        return "str"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan"
        if case.kind in ("int", "count"):
            return "np.float64(2.5)"
        return "-1" if value <= 0 and case.kind == "positive" else "any"
    return "-1" if value < 0 else ("0" if value == 0 else "any")


# --------------------------------------------------------------------------- Ctrl-C

SIGINT_PRELUDE = """
import sys
import numpy as np
import tillvib as tv
R = tv.Implement.preset("row-unit")
"""

# each takes well over 5 s uninterrupted (about 50 000 grid points, 3000 starts), so an
# early finish cannot pass for a cancel
LONG_STUDIES = {
    "sweep": (
        "tv.sweep(R, {'l_ab': np.linspace(0.3, 0.6, 100), 'rollers.0.k': "
        "np.linspace(3e4, 9e4, 500)}, 'C', 2.0, workers=2)"
    ),
    "optimize": (
        "tv.optimize(R, {'l_ab': (0.3, 0.6), 'rollers.0.k': (3e4, 9e4), 'm': (50.0, 100.0)}, "
        "'C', 2.0, starts=3000, maxiter=500)"
    ),
}


def _children(pid: int) -> set[int]:
    """The live processes whose parent is ``pid`` (from /proc)."""
    import os

    out = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.add(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("study", sorted(LONG_STUDIES))
def test_ctrl_c_stops_a_study_within_two_seconds_and_leaves_no_workers(study: str) -> None:
    """SIGINT a second and a half into a long sweep (a pool of 2 worker processes) or
    optimisation: ``KeyboardInterrupt`` reaches the caller's ``except`` within 2 s, and
    no worker process outlives the call."""
    import os
    import time

    def workers_of(child: Any) -> list[int]:
        workers = _children(child.pid)
        if study == "sweep":
            assert len(workers) == 2, f"expected a pool of 2 workers, found {workers}"
        return workers

    done = interrupt(SIGINT_PRELUDE, LONG_STUDIES[study], 1.5, workers_of)
    rest, took, workers = done.output, done.took, done.seen
    assert "caught KeyboardInterrupt" in rest, rest
    assert done.code == 3, rest
    assert took < 2.0, f"{study} took {took:.2f} s to stop after SIGINT"
    time.sleep(0.2)
    orphans = [pid for pid in workers if _alive(pid)]
    for pid in orphans:  # do not leave them running whatever the verdict
        os.kill(pid, signal.SIGKILL)
    assert not orphans, f"worker processes {orphans} outlived the interrupted {study}"
