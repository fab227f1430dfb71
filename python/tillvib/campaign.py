"""One campaign description: what runs, over what, how each run is computed.

A :class:`Campaign` is the problem of a Monte-Carlo study (in SciML's words: the
ensemble problem; :mod:`tillvib.runner` is its algorithm, the result types its
solution): the implement, the field, the speed and duration of each run, how many runs
of which seed, and every setting of the engine (model, integrator, step, warm-up, depth
band, control variates, threshold crossings, importance sampling). It is frozen,
validated once when it is made (:mod:`tillvib.validate`'s strict checks, the
implement bound to the speed), hashable by the canonical JSON of every parameter that
decides its numbers, and varied by :meth:`Campaign.replace`::

    base = tillvib.Campaign(imp, "C", speed=3.0, duration=10.0, runs=200)
    faster = base.replace(speed=4.0)

Every default of a campaign setting is written here once, as the dataclass's field
default; :func:`tillvib.simulate`, :func:`tillvib.batch`, :func:`tillvib.monte_carlo`,
:func:`tillvib.compare`, the tails and the TOML files read them from here.
``Campaign.engine()`` gives the engine set-up (``_core.Simulation``) of the campaign,
built once per process and reused (a small cache keyed by the campaign's hash and the
thread count), so that the shards of a campaign on one worker share one linearisation,
matrix exponential and synthesiser.
"""

from __future__ import annotations

import dataclasses
import os
import threading
from collections import Counter, OrderedDict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from tillvib import _core
from tillvib import validate as check
from tillvib.checkpoint import canonical, parameter_hash
from tillvib.errors import invalid, unknown
from tillvib.field import as_field
from tillvib.implement import at_speed

#: The units of a campaign's settings, as displays and exports label them.
CAMPAIGN_UNITS: dict[str, str] = {
    "speed": "m/s",
    "duration": "s",
    "dt": "s",
    "warmup": "s",
    "tolerance": "m",
}

__all__ = ["CAMPAIGN_UNITS", "FIELDS", "METHODS", "MODELS", "SETTINGS", "Campaign"]

#: The models and nonlinear integrators the engine offers.
MODELS = ("nonlinear", "linear")
METHODS = ("rk4", "dopri5")

#: How many engine set-ups a process keeps (each holds a linearisation, a matrix
#: exponential and a synthesiser: a few hundred kilobytes).
ENGINE_CACHE = 4


DEFAULT_TOLERANCE = 0.02
"""The depth-deviation band every campaign and design metric counts by default, m (the
one spelling of it: the design tools take it from here)."""


@dataclass(frozen=True, eq=False)
class Campaign:
    """A campaign: ``runs`` runs (profiles ``(seed, 0) … (seed, runs − 1)``) of
    ``implement`` over ``field`` at ``speed`` m/s for ``duration`` s each, computed with
    the settings below. Made with keywords (or the first four positionally); a bad value
    raises :class:`tillvib.ParameterError` naming it. Equal campaigns (every parameter
    that decides the numbers equal) hash equal."""

    implement: Any
    """The :class:`tillvib.Implement` (bound to ``speed`` when its soil force follows it)."""
    field: Any
    """The :class:`tillvib.Field`, or anything :func:`tillvib.field.as_field` takes."""
    speed: float
    """Travel speed, m/s."""
    duration: float = 30.0
    """Simulated time of each run, warm-up included, s."""
    runs: int = 1000
    """Number of runs."""
    seed: int = 0
    """The campaign's seed: run i rolls over the profile of (seed, i)."""
    model: str = "nonlinear"
    """``"nonlinear"`` (docs/model.md §2.3) or ``"linear"`` (§2.4, discretised exactly)."""
    method: str = "rk4"
    """The nonlinear integrator: ``"rk4"`` or ``"dopri5"`` (relative tolerance ``rtol``)."""
    dt: float | None = None
    """Time step, s (None: 40 steps per period of the fastest mode, see docs/model.md §2.5)."""
    warmup: float | None = None
    """Time not counted in the statistics, s (None: 5 time constants of the slowest mode)."""
    tolerance: float = DEFAULT_TOLERANCE
    """The depth-deviation band of the exceedance statistics and the histogram, m."""
    control: bool = True
    """A nonlinear run also steps the exact linear model and keeps its control statistics."""
    roller_envelope: bool = False
    """The rollers read their rigid envelope of the profile (docs/model.md §3)."""
    rtol: float = 1e-8
    """Relative tolerance of Dormand–Prince."""
    thresholds: tuple[float, ...] = ()
    """Depth deviations a (m) whose crossings every run counts (``threshold_*``
    statistics); empty: none."""
    importance_levels: tuple[float, ...] | None = None
    """Importance sampling of the surface around the linear model's design points at
    these levels β (σ units, docs/model.md §4.10); None: the plain surface."""
    importance_defensive: float = 0.1
    """The defensive share of the importance-sampling mixture (the plain surface)."""
    step_error: bool = True
    """After a Monte-Carlo campaign, rerun its first runs at half the step and report the
    discretisation error of each headline figure (:mod:`tillvib.step_check`). It decides
    none of the campaign's own runs: the engine's set-up and a checkpoint ignore it."""

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "field", as_field(self.field))
        if not all(callable(getattr(self.implement, m, None)) for m in ("equilibrium", "to_dict")):
            check.implement("implement", self.implement)
        speed = check.number("speed", self.speed, positive=True)
        put(self, "speed", speed)
        put(self, "implement", at_speed(self.implement, speed))
        put(self, "duration", check.number("duration", self.duration, positive=True))
        put(self, "runs", check.integer("runs", self.runs, 1, check.MAX_INDEX))
        put(self, "seed", check.seed("seed", self.seed))
        put(self, "model", check.choice("model", self.model, MODELS))
        put(self, "method", check.choice("method", self.method, METHODS))
        if self.dt is not None:
            put(self, "dt", check.number("dt", self.dt, positive=True))
        if self.warmup is not None:
            put(self, "warmup", check.number("warmup", self.warmup, minimum=0.0))
        put(self, "tolerance", check.number("tolerance", self.tolerance, positive=True))
        put(self, "control", check.flag("control", self.control))
        put(self, "roller_envelope", check.flag("roller_envelope", self.roller_envelope))
        put(self, "rtol", check.number("rtol", self.rtol, positive=True))
        put(self, "thresholds", _levels("thresholds", self.thresholds))
        if self.importance_levels is not None:
            levels = _levels("importance_levels", self.importance_levels, ordered=False)
            put(self, "importance_levels", levels)
        put(
            self,
            "importance_defensive",
            check.number("importance_defensive", self.importance_defensive, minimum=0.0),
        )
        put(self, "step_error", check.flag("step_error", self.step_error))
        put(self, "_key", None)
        put(self, "_engine_key", None)

    # --- making and varying
    @classmethod
    def of(cls, *args: Any, **settings: Any) -> Campaign:
        """A campaign from the arguments of a public function: an unknown keyword is a
        :class:`tillvib.ParameterError` naming it and listing the settings."""
        for key in settings:
            if key not in FIELDS:
                raise unknown(key, list(FIELDS))
        return cls(*args, **settings)

    def replace(self, **changes: Any) -> Campaign:
        """This campaign with ``changes`` (any of its fields), validated again."""
        names = [f.name for f in dataclasses.fields(self)]
        for key in changes:
            if key not in names:
                raise unknown(key, names)
        return dataclasses.replace(self, **changes)

    # --- identity
    def parameters(self) -> dict[str, Any]:
        """Every parameter that decides the campaign's numbers, as JSON-able values:
        ``implement`` and ``field`` (their ``to_dict`` forms) and ``campaign`` (the
        rest). What a checkpoint checks, a saved result records and the hash is of."""
        settings = {name: getattr(self, name) for name in FIELDS[2:]}
        return canonical(
            {
                "implement": self.implement.to_dict(),
                "field": self.field.to_dict(),
                "campaign": settings,
            }
        )

    @property
    def key(self) -> str:
        """SHA-256 of :meth:`parameters` (keys sorted, floats exact)."""
        key: str | None = getattr(self, "_key", None)
        if key is None:
            key = parameter_hash(self.parameters())
            object.__setattr__(self, "_key", key)
        return key

    @property
    def engine_key(self) -> str:
        """SHA-256 of the parameters that decide the engine's set-up (all but the
        number of runs and the seed)."""
        key: str | None = getattr(self, "_engine_key", None)
        if key is None:
            params = self.parameters()
            del params["campaign"]["runs"], params["campaign"]["seed"]
            del params["campaign"]["step_error"]
            key = parameter_hash(params)
            object.__setattr__(self, "_engine_key", key)
        return key

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Campaign):
            return NotImplemented
        return self.key == other.key

    def __getstate__(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_key", None)
        object.__setattr__(self, "_engine_key", None)

    def settings(self) -> dict[str, Any]:
        """The settings of each run (every field but the implement, the field, the
        speed, the duration, the runs and the seed), by name."""
        return {name: getattr(self, name) for name in SETTINGS}

    # --- the engine
    def engine_settings(self) -> dict[str, Any]:
        """The keyword arguments of ``_core.Simulation`` this campaign sets."""
        out = self.settings()
        del out["step_error"]  # a report's, not the engine's
        if self.thresholds:
            out["thresholds"] = list(self.thresholds)
        else:
            del out["thresholds"]
        if self.importance_levels is not None:
            out["importance_levels"] = list(self.importance_levels)
        else:
            del out["importance_levels"]
        return out

    def engine(self, threads: int | None = None) -> _core.Simulation:
        """The engine's set-up of this campaign (``_core.Simulation``: step, warm-up,
        linearisation, discretisation and synthesiser resolved), built once per
        process for each campaign and thread count and then reused."""
        threads = check.threads("threads", threads)
        key = (self.engine_key, threads, os.getpid())
        with _LOCK:
            sim = _ENGINES.get(key)
            if sim is not None:
                _ENGINES.move_to_end(key)
                return sim
        sim = _core.Simulation(
            self.implement,
            self.field,
            self.speed,
            self.duration,
            threads=threads,
            **self.engine_settings(),
        )
        with _LOCK:
            BUILT[self.engine_key] += 1
            _ENGINES[key] = sim
            while len(_ENGINES) > ENGINE_CACHE:
                _ENGINES.popitem(last=False)
        return sim


#: Every field of a campaign.
FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Campaign))
#: The settings of each run (the fields after the seed).
SETTINGS: tuple[str, ...] = FIELDS[FIELDS.index("seed") + 1 :]

#: How many engine set-ups this process built, by engine key (what the cache saves).
BUILT: Counter[str] = Counter()
_ENGINES: OrderedDict[tuple[str, int | None, int], _core.Simulation] = OrderedDict()
_LOCK = threading.Lock()


def _levels(name: str, value: Any, ordered: bool = True) -> tuple[float, ...]:
    """Positive finite depth deviations or levels as a tuple (``ordered``: sorted,
    without repeats)."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        raise invalid(name, value, "must be a list of positive numbers (or empty)")
    out = []
    for i, x in enumerate(value):
        out.append(check.number(f"{name}[{i}]", x, positive=True))
    return tuple(sorted(set(out))) if ordered else tuple(out)
