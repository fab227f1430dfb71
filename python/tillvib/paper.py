"""The paper layer (docs/model.md §1): the single-coordinate model of Padalka et al.,
a φ̈ + b φ̇ + c φ = d (their equation (6)), with the coefficients (7)–(10) exactly as
printed, its exact transient, the characteristic points A and B, the frequency
response, the normalised spectrum of the transient, the parametric study of Tables 2–4
and the identification of the inputs that the paper does not state (c1 above all).

Inputs are keyword arguments with the names of :data:`INPUTS` (angles in degrees, names
ending in ``_deg``). Everything but ``c1`` has a default; the paper gives no value for
``c1``, so it must be passed, or estimated with :func:`identify`.

The numerics are in the Rust core (``tillvib._core.paper_*``); this module converts
arguments and results. :func:`identify` runs :func:`scipy.optimize.least_squares` around
the Rust model.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
import numpy.typing as npt

from tillvib import _core, fitting
from tillvib import validate as check
from tillvib._core import PaperCharacteristicPoint as CharacteristicPoint
from tillvib._core import PaperCharacteristicPoints as CharacteristicPoints
from tillvib._core import PaperCoefficients as Coefficients
from tillvib._core import PaperInputs as Inputs
from tillvib._core import PaperInputSpec as InputSpec
from tillvib._core import PaperPublishedCell as PublishedCell
from tillvib._core import PaperStudyCell as StudyCell
from tillvib._core import PaperStudyRow as StudyRow
from tillvib._core import TillvibError
from tillvib.errors import invalid, unknown

__all__ = [
    "INPUTS",
    "PUBLISHED",
    "QUANTITIES",
    "TABLE1",
    "TABLES",
    "CharacteristicPoint",
    "CharacteristicPoints",
    "Coefficients",
    "Identification",
    "IdentifiedCell",
    "InputSpec",
    "Inputs",
    "Observation",
    "Point",
    "PublishedCell",
    "PublishedTable",
    "Study",
    "StudyCell",
    "StudyRow",
    "c1_threshold",
    "characteristic_points",
    "coefficients",
    "displacement",
    "frequency_response",
    "identify",
    "published_observations",
    "resolve",
    "spectrum_peak_frequency",
    "study",
    "transient",
    "transient_spectrum",
]

_F64 = npt.NDArray[np.float64]

#: The four published quantities at the characteristic points: H (m) and T (s) at A and B.
QUANTITIES: tuple[str, ...] = _core.PAPER_QUANTITIES

#: A characteristic point A or B (the core's :class:`CharacteristicPoint`): ``time`` T (s),
#: ``phi`` (rad), ``delta_z`` (m) and ``height`` H = |Δz| (m).
Point = CharacteristicPoint


# ---------------------------------------------------------------------------- inputs

#: Every input (:class:`InputSpec`: name, symbol, default or ``same_as`` or ``required``,
#: unit, rule, note), in the order of the core (Table 1's first, then the unstated symbols).
INPUTS: tuple[InputSpec, ...] = tuple(_core.paper_input_specs())
_SPECS: dict[str, InputSpec] = {s.name: s for s in INPUTS}

#: Table 1 of the paper under the docs/model.md §1.1 names (angles in degrees).
TABLE1: dict[str, float] = {
    s.name: s.default for s in INPUTS if s.in_table1 and s.default is not None
}


def resolve(**inputs: float) -> Inputs:
    """Every input resolved against its default and validated (``c1`` required), as an
    :class:`Inputs` (attributes ``r.k1``, or ``r["k1"]``; ``r.to_dict()`` for a dict).

    Derived defaults follow their source: ``k1`` = ``k_k``, ``q`` = ``m3``,
    ``r_x`` = ``p_x``, ``r_z`` = ``p_z``, ``r_k1`` = ``r_k``, ``L_ON`` = ``l_on``,
    ``L_OD`` = ``l_od``, ``L_O1D1`` = ``l_o1d1``, ``theta_deg`` = ``theta0_deg``.
    """
    return _core.paper_resolve(dict(inputs))


def c1_threshold(**inputs: float) -> float:
    """The c1 above which c > 0 (static stability) for these inputs; c1 itself is ignored."""
    return _core.paper_c1_threshold({**inputs, "c1": 0.0})


# ---------------------------------------------------------------------------- coefficients


def coefficients(**inputs: float) -> Coefficients:
    """a, b, c, d by the paper's (7)–(10) exactly as printed (units mixed as printed)."""
    return _core.paper_coefficients(dict(inputs))


def _model(coeffs: object, inputs: Mapping[str, float]) -> tuple[Coefficients, float, float]:
    """Coefficients and the geometry (l_ab, phi0_deg) of Δz, from inputs or given a, b, c, d.

    ``coeffs`` is None (use the inputs), a :class:`Coefficients` or four numbers. It is
    typed ``object`` so that a ``**dict[str, float]`` of inputs type-checks beside it."""
    if coeffs is None:
        p = resolve(**inputs)
        # validates stability with the inputs at hand, so the error can say what c1 needs
        _core.paper_points_of_inputs(dict(inputs))
        return coefficients(**inputs), p.l_ab, p.phi0_deg
    extra = sorted(set(inputs) - {"l_ab", "phi0_deg"})
    if extra:
        raise invalid(
            extra[0],
            inputs[extra[0]],
            f"inputs {', '.join(extra)} given together with coeffs: give either the paper's "
            "inputs or the coefficients (with l_ab and phi0_deg for Δz), not both",
        )
    if not isinstance(coeffs, Coefficients):
        try:
            if not isinstance(coeffs, Iterable):
                raise TypeError(coeffs)
            a, b, c, d = (float(v) for v in coeffs)
        except (TypeError, ValueError) as err:
            raise invalid(
                "coeffs", coeffs, "give a Coefficients or four numbers (a, b, c, d)"
            ) from err
        coeffs = Coefficients(a, b, c, d)
    l_ab = float(inputs.get("l_ab", TABLE1["l_ab"]))
    phi0 = float(inputs.get("phi0_deg", TABLE1["phi0_deg"]))
    return coeffs, l_ab, phi0


def _array(x: object, name: str) -> tuple[_F64, tuple[int, ...]]:
    arr = check.numbers(name, x, finite=False)
    return np.ascontiguousarray(arr.ravel()), arr.shape


# ---------------------------------------------------------------------------- transient


def transient(t: object, *, coeffs: object = None, **inputs: float) -> _F64:
    """φ(t), rad, of (6) from rest at φ = 0, by its exact solution in every regime.

    ``t`` (s, ≥ 0) is a number or an array; the result has its shape. Give the paper's
    inputs, or ``coeffs`` = (a, b, c, d). A statically unstable system (c/a ≤ 0) raises
    :class:`tillvib.UnstableError` saying how large c1 must be.
    """
    k, _, _ = _model(coeffs, inputs)
    tt, shape = _array(t, "t")
    return _core.paper_transient(tt, *k.as_tuple()).reshape(shape)


def displacement(t: object, *, coeffs: object = None, **inputs: float) -> _F64:
    """Δz(t) = l_AB [sin(φ₀ + φ(t)) − sin(φ₀ + φ∞)], m: the vertical displacement of the
    centre of mass relative to its new static position (docs/model.md §1.3)."""
    k, l_ab, phi0 = _model(coeffs, inputs)
    tt, shape = _array(t, "t")
    return _core.paper_displacement(tt, *k.as_tuple(), l_ab, phi0).reshape(shape)


def characteristic_points(*, coeffs: object = None, **inputs: float) -> CharacteristicPoints:
    """Regime, and T and H at the points A and B (docs/model.md §1.3), or the statement that
    the response is aperiodic."""
    if coeffs is None:
        return _core.paper_points_of_inputs(dict(inputs))
    k, l_ab, phi0 = _model(coeffs, inputs)
    return _core.paper_characteristic_points(*k.as_tuple(), l_ab, phi0)


def frequency_response(
    omega: object, *, coeffs: object = None, **inputs: float
) -> tuple[_F64, _F64]:
    """The amplitude- and phase-frequency characteristic of (6) under a harmonic
    right-hand side: |X/F| = 1/√((c − aω²)² + (bω)²) and the phase (rad), at ω (rad/s).

    A steady state exists only for a stable system: c/a ≤ 0 raises
    :class:`tillvib.UnstableError`."""
    k, _, _ = _model(coeffs, inputs)
    w, shape = _array(omega, "omega")
    amp, phase = _core.paper_frequency_response(w, *k.as_tuple())
    return amp.reshape(shape), phase.reshape(shape)


def transient_spectrum(omega: object, *, coeffs: object = None, **inputs: float) -> _F64:
    """The amplitude spectrum |X(ω)| of the transient φ(t) − φ∞, normalised to a peak of 1,
    at ω (rad/s). Analytic: X(ω) = −φ∞ (iω + 2n)/(k² − ω² + 2inω)."""
    k, _, _ = _model(coeffs, inputs)
    w, shape = _array(omega, "omega")
    return _core.paper_transient_spectrum(w, *k.as_tuple()).reshape(shape)


def spectrum_peak_frequency(*, coeffs: object = None, **inputs: float) -> float:
    """The ω (rad/s) at which the transient's amplitude spectrum peaks."""
    k, _, _ = _model(coeffs, inputs)
    return _core.paper_spectrum_peak_frequency(*k.as_tuple())


# ---------------------------------------------------------------------------- tables

#: The 48 published cells of Tables 2–4 (:class:`PublishedCell`), column by column.
PUBLISHED: tuple[PublishedCell, ...] = tuple(_core.paper_published())

_CAPTIONS = {
    2: "Table 2: H and T at A1, B1 for link length l_ab (m)",
    3: "Table 3: H and T at A2, B2 for distance l_be (m)",
    4: "Table 4: H and T at A3, B3 for tool weight m3 (N)",
}


class PublishedTable(TypedDict):
    """One of Tables 2–4 arranged from :data:`PUBLISHED`: the varied input, its values
    column by column, and each quantity's published numbers in the same order."""

    caption: str
    """The table's caption, e.g. "Table 2: H and T at A1, B1 for link length l_ab (m)"."""
    variable: str
    """The input the table varies (``"l_ab"``, ``"l_be"`` or ``"m3"``)."""
    values: tuple[float, ...]
    """Its values, column by column."""
    cells: dict[str, tuple[float, ...]]
    """Each quantity's published numbers (``"T_A"`` → one per column)."""


def _tables() -> dict[int, PublishedTable]:
    out: dict[int, PublishedTable] = {}
    for table in sorted({c.table for c in PUBLISHED}):
        cells = [c for c in PUBLISHED if c.table == table]
        values = tuple(dict.fromkeys(c.value_of_variable for c in cells))
        out[table] = PublishedTable(
            caption=_CAPTIONS[table],
            variable=cells[0].variable,
            values=values,
            cells={
                key: tuple(c.value for c in cells if c.key == key)
                for key in dict.fromkeys(c.key for c in cells)
            },
        )
    return out


#: Tables 2–4: ``TABLES[2]["values"]`` the l_ab values, ``TABLES[2]["cells"]["T_A"]``
#: the published T at A1, column by column.
TABLES: dict[int, PublishedTable] = _tables()


# ---------------------------------------------------------------------------- study


@dataclass(frozen=True)
class Study:
    """The parametric study of Tables 2–4 beside the published values: the core's
    :class:`StudyRow` of each variant, with the summary and the text tables."""

    rows: tuple[StudyRow, ...]
    """One :class:`StudyRow` per variant of Tables 2–4."""

    @property
    def cells(self) -> list[StudyCell]:
        """Every cell of every row."""
        return [c for r in self.rows for c in r.cells]

    def rms_relative_difference(self, quantities: Iterable[str] = QUANTITIES) -> float:
        """RMS of the relative differences over the cells of these quantities (cells
        without a model value count as −100 %)."""
        q = set(quantities)
        d = [
            -1.0 if c.relative_difference is None else c.relative_difference
            for c in self.cells
            if c.quantity in q
        ]
        return float(np.sqrt(np.mean(np.square(d)))) if d else 0.0

    def format(self) -> str:
        """The three tables as text: paper, model and relative difference of each cell."""
        lines = []
        for table in (2, 3, 4):
            rows = [r for r in self.rows if r.table == table]
            lines.append(_CAPTIONS[table] + "   [paper | model | relative difference]")
            head = f"  {rows[0].variable:>6} " + "".join(
                f"{q + (' (m)' if q[0] == 'H' else ' (s)'):^25}" for q in QUANTITIES
            )
            lines.append(head.rstrip())
            for r in rows:
                parts = []
                for c in r.cells:
                    if c.model is None:
                        parts.append(f"{c.printed:>6} {'—':>7} {'—':>7}   ")
                    else:
                        rd = c.relative_difference or 0.0
                        parts.append(f"{c.printed:>6} {c.model:7.3g} {100 * rd:+6.0f}%   ")
                line = f"  {r.value:>6g} " + "".join(parts)
                if r.points is None:
                    line += "  " + _short_note(r)
                elif not r.points.periodic:
                    line += f"  aperiodic ({r.points.regime}): no A, B"
                lines.append(line.rstrip())
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"


def _short_note(row: StudyRow) -> str:
    if row.statically_unstable:
        return f"statically unstable: needs c1 > {row.c1_threshold:.4g}"
    return row.note


def study(**inputs: float) -> Study:
    """The variants of Tables 2–4 (l_ab, l_be, m3; the rest as given, Table 1 by default)
    evaluated by (7)–(12), beside the published values. ``c1`` is required."""
    return Study(tuple(_core.paper_study(dict(inputs))))


# ---------------------------------------------------------------------------- identification


@dataclass(frozen=True)
class Observation:
    """A measured or published H or T of one variant.

    ``inputs`` are the variant's own inputs (e.g. ``{"l_ab": 1.0}``), on top of the
    fixed inputs given to :func:`identify`. ``sigma`` weighs the residual
    (model − value)/sigma; None means |value|, i.e. relative differences.
    """

    quantity: str
    """``"H_A"``, ``"T_A"``, ``"H_B"`` or ``"T_B"`` (:data:`QUANTITIES`)."""
    value: float
    """The observed value (m for H, s for T)."""
    inputs: Mapping[str, float] = field(default_factory=dict)
    """The variant's own inputs, on top of the fixed ones."""
    sigma: float | None = None
    """The residual's scale; None: ``abs(value)`` (relative differences)."""
    label: str = ""
    """A name for the reports (the published cell's, for instance)."""


def published_observations(
    quantities: Iterable[str] = ("T_A", "T_B"), tables: Iterable[int] = (2, 3, 4)
) -> list[Observation]:
    """The published cells of Tables 2–4 as observations for :func:`identify`."""

    q = set(check.names("quantities", quantities))
    if isinstance(tables, (str, bytes, Mapping)) or not isinstance(tables, Iterable):
        raise invalid("tables", tables, "give table numbers among 2, 3, 4")
    t = {check.integer(f"tables[{i}]", n, 2, 4) for i, n in enumerate(tables)}
    _check_quantities(q)
    return [
        Observation(c.key, c.value, {c.variable: c.value_of_variable}, None, c.label)
        for c in PUBLISHED
        if c.key in q and c.table in t
    ]


def _check_quantities(q: Iterable[str]) -> None:
    for name in q:
        if name not in QUANTITIES:
            raise invalid("quantity", name, f"use one of {', '.join(QUANTITIES)}")


@dataclass(frozen=True)
class IdentifiedCell:
    """One observation beside the identified model."""

    label: str
    """The observation's label (its quantity if it had none)."""
    quantity: str
    """The quantity observed."""
    inputs: Mapping[str, float]
    """The variant's own inputs."""
    observed: float
    """The observed value."""
    sigma: float
    """The residual's scale used in the fit."""
    model: float | None
    """The identified model's value; None when it has no such characteristic point."""

    @property
    def residual(self) -> float | None:
        """Model minus observation (None without a model value)."""
        return None if self.model is None else self.model - self.observed

    @property
    def relative_difference(self) -> float | None:
        """(model − observation)/observation (None without a model value)."""
        return None if self.model is None else (self.model - self.observed) / self.observed


@dataclass(frozen=True)
class Identification:
    """Least-squares estimates of unstated inputs from H/T observations.

    ``standard_errors`` come from the Jacobian J of the weighted residuals at the
    solution: cov = s² (JᵀJ)⁻¹ with s² = Σr²/(m − p) (or 1 with ``absolute_sigma``).
    ``inputs`` are the fixed inputs plus the estimates, ready for :func:`study` etc.
    """

    unknowns: tuple[str, ...]
    """The estimated inputs."""
    estimates: dict[str, float]
    """Name → estimate."""
    standard_errors: dict[str, float]
    """Name → standard error (1 s.e.)."""
    covariance: _F64
    """Covariance of the estimates, in the order of ``unknowns``."""
    cells: tuple[IdentifiedCell, ...]
    """Each observation beside the identified model."""
    dof: int
    """Degrees of freedom: observations minus unknowns."""
    cost: float
    """Half the sum of the squared weighted residuals at the solution."""
    success: bool
    """Whether the least-squares solver reported convergence."""
    message: str
    """Notes on the fit (an estimate at its bound, cells without a model value), or ""."""
    at_bound: tuple[str, ...]
    """Estimates at their lower bound, whose standard error is not meaningful."""
    inputs: dict[str, float]
    """The fixed inputs plus the estimates, ready for :func:`study` etc."""

    @property
    def rms_relative_difference(self) -> float:
        """RMS of the cells' relative differences (a cell without a model value counts as
        −100 %)."""
        d = [-1.0 if c.relative_difference is None else c.relative_difference for c in self.cells]
        return float(np.sqrt(np.mean(np.square(d))))

    @property
    def correlation(self) -> _F64:
        """Correlation matrix of the estimates, in the order of ``unknowns``."""
        s = np.sqrt(np.diag(self.covariance))
        corr: _F64 = self.covariance / np.outer(s, s)
        return corr

    def format(self) -> str:
        """The estimates and the fit as text."""
        lines = [f"identified from {len(self.cells)} observations ({self.dof} degrees of freedom):"]
        for name in self.unknowns:
            lines.append(
                f"  {name} = {self.estimates[name]:.6g} ± {self.standard_errors[name]:.3g} (1 s.e.)"
            )
        lines.append(
            "  RMS relative difference over the observations: "
            f"{100 * self.rms_relative_difference:.1f} %"
        )
        if self.message:
            lines.append(f"  {self.message}")
        return "\n".join(lines) + "\n"


#: Relative step of the identification's central-difference Jacobian: the coefficients
#: are exact to round-off (~1e-15), so its truncation error (~1e-12) is far below the fit's.
JACOBIAN_STEP = 1e-6
#: Largest accepted condition number of the column-normalised Jacobian: a combination of
#: inputs 1e8 times weaker than their separate effects is at the Jacobian's own accuracy.
MAX_CONDITION = 1e8
#: Weighted residual of a cell whose point does not exist at a trial estimate (aperiodic
#: or unstable): large against the relative misfits a fit reaches, so the search turns back.
_MISSING_RESIDUAL = 10.0


def _bounds(name: str) -> tuple[float, float]:
    rule = _SPECS[name].rule
    return (0.0, math.inf) if rule in ("positive", "non-negative") else (-math.inf, math.inf)


def identify(
    unknowns: Sequence[str] | str = ("c1",),
    observations: Sequence[Observation] | None = None,
    *,
    quantities: Iterable[str] = ("T_A", "T_B"),
    initial: Mapping[str, float] | None = None,
    absolute_sigma: bool = False,
    **inputs: float,
) -> Identification:
    """Estimates the ``unknowns`` (input names, at least one; default ``c1``) by least squares
    from ``observations`` (default: the published ``quantities`` of Tables 2–4, periods
    only, see docs/paper.md for why), the other inputs fixed at ``inputs`` (Table 1 by
    default).

    Starting values: ``initial``, else the value in ``inputs``, else the default; c1 without
    one starts from a scan above its stability threshold. A set of unknowns that the
    observations cannot separate (a rank-deficient Jacobian) is refused with a
    :class:`tillvib.ParameterError` naming them.
    """

    names = tuple(check.names("unknowns", unknowns, allow_one=True))
    absolute_sigma = check.flag("absolute_sigma", absolute_sigma)
    if initial is not None:
        check.mapping("initial", initial)
        for k, v in initial.items():
            if k not in _SPECS:
                raise unknown(f"initial.{k}", _SPECS)
            check.number(f"initial.{k}", v)
    for k, v in inputs.items():
        if k in _SPECS:
            check.number(k, v)
    if not names:
        raise invalid("unknowns", names, "name at least one input to identify, e.g. ('c1',)")
    for n in (*names, *inputs):
        if n not in _SPECS:
            raise unknown(n, _SPECS)
    if len(set(names)) != len(names):
        raise invalid("unknowns", names, "names an input twice; name each input once")
    if observations is None:
        obs = published_observations(quantities)
    else:
        if isinstance(observations, (str, bytes, Mapping)) or not isinstance(
            observations, Iterable
        ):
            raise invalid("observations", observations, "give a list of paper.Observation")
        obs = list(observations)
        for i, o in enumerate(obs):
            if not isinstance(o, Observation):
                raise invalid(f"observations[{i}]", o, "must be a paper.Observation")
    _check_quantities(o.quantity for o in obs)
    for o in obs:
        where = f"observations[{o.label or o.quantity}]"
        if not (math.isfinite(o.value) and o.value > 0):
            raise invalid(f"{where}.value", o.value, "must be finite and > 0")
        if o.sigma is not None and not (math.isfinite(o.sigma) and o.sigma > 0):
            raise invalid(f"{where}.sigma", o.sigma, "must be finite and > 0")
        clash = set(names) & set(o.inputs)
        if clash:
            raise invalid(
                f"{where}.inputs",
                dict(o.inputs),
                f"sets {', '.join(sorted(clash))}, which is to be identified",
            )
    m, p = len(obs), len(names)
    if m <= p:
        raise invalid(
            "observations",
            m,
            f"{m} observations for {p} unknowns ({', '.join(names)}): need more observations "
            "than unknowns to estimate them with standard errors",
        )
    fixed = {k: float(v) for k, v in inputs.items() if k not in names}
    sigma = np.array([abs(o.value) if o.sigma is None else o.sigma for o in obs])
    value = np.array([o.value for o in obs])
    variants: dict[tuple[tuple[str, float], ...], list[int]] = {}
    for i, o in enumerate(obs):
        variants.setdefault(tuple(sorted(o.inputs.items())), []).append(i)

    def model(x: _F64) -> list[float | None]:
        est = dict(zip(names, (float(v) for v in x), strict=True))
        out: list[float | None] = [None] * m
        for key, idx in variants.items():
            try:
                pts = _core.paper_points_of_inputs({**fixed, **est, **dict(key)})
            except TillvibError:
                continue
            for i in idx:
                out[i] = pts.value(obs[i].quantity)
        return out

    def residuals(x: _F64) -> _F64:
        vals = model(x)
        return np.array(
            [
                _MISSING_RESIDUAL if v is None else (v - value[i]) / sigma[i]
                for i, v in enumerate(vals)
            ]
        )

    x0 = []
    for n in names:
        if initial is not None and n in initial:
            x0.append(float(initial[n]))
        elif n in inputs:
            x0.append(float(inputs[n]))
        elif n == "c1":
            x0.append(math.nan)  # scanned below, once the others have their start
        else:
            x0.append(resolve(**{"c1": 0.0, **fixed})[n])
    x = np.array(x0)
    if "c1" in names and math.isnan(x[names.index("c1")]):
        j = names.index("c1")
        others = {n: float(v) for n, v in zip(names, x, strict=True) if n != "c1"}
        floor = max(c1_threshold(**{**fixed, **others, **dict(k)}) for k in variants)
        grid = max(floor, 0.0) + max(abs(floor), 1.0) * np.geomspace(1e-3, 1e3, 61)
        costs = []
        for g in grid:
            x[j] = g
            costs.append(float(np.sum(residuals(x) ** 2)))
        x[j] = grid[int(np.argmin(costs))]
    for key in variants:
        # a missing c1 or an invalid fixed input is the user's to fix, not a misfit
        resolve(**{**fixed, **dict(zip(names, (float(v) for v in x), strict=True)), **dict(key)})
    lo, hi = zip(*(_bounds(n) for n in names), strict=True)
    lo_a, hi_a = np.array(lo), np.array(hi)
    x = np.clip(x, np.where(lo_a == 0, 1e-12, lo_a), hi_a)

    fit = fitting.least_squares_fit(
        residuals,
        x,
        names,
        lower=lo_a,
        upper=hi_a,
        rel_step=JACOBIAN_STEP,
        parameter="unknowns",
        max_condition=MAX_CONDITION,
        absolute_sigma=absolute_sigma,
        options=dict(jac="3-point", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12),
    )
    dof, cov, se = fit.dof, fit.covariance, fit.standard_error
    est = {n: float(v) for n, v in zip(names, fit.x, strict=True)}
    vals = model(fit.x)
    cells = tuple(
        IdentifiedCell(
            o.label or o.quantity, o.quantity, dict(o.inputs), o.value, float(sigma[i]), vals[i]
        )
        for i, o in enumerate(obs)
    )
    at_bound = tuple(
        n
        for n, v, b in zip(names, fit.x, lo, strict=True)
        if math.isfinite(b) and v <= b + 1e-9 * (1 + abs(b))
    )
    notes = []
    if at_bound:
        notes.append(
            f"{', '.join(at_bound)} at the lower bound 0: "
            "the standard error there is not meaningful"
        )
    missing = [c.label for c in cells if c.model is None]
    if missing:
        notes.append(f"the identified model has no characteristic point for: {'; '.join(missing)}")
    if not fit.success:
        notes.append(f"least squares stopped: {fit.message}")
    return Identification(
        unknowns=names,
        estimates=est,
        standard_errors={n: float(s) for n, s in zip(names, se, strict=True)},
        covariance=cov,
        cells=cells,
        dof=dof,
        cost=float(fit.cost),
        success=bool(fit.success),
        message="; ".join(notes),
        at_bound=at_bound,
        inputs={**fixed, **est},
    )
