"""The mechanism model as users call it (docs/model.md §2): :class:`Implement`, its
presets, dict and TOML I/O, and — from the Rust core — its static equilibrium, exact
linear model, modes, consistent single-coordinate coefficients, and the frequency
responses, response spectra and spectral variances of the depth deviation and the
roller forces over a field (docs/model.md §2.4, §2.8).

Every number here is computed by the core: the result types (:class:`Equilibrium`,
:class:`LinearModel`, :class:`Mode`, :class:`Coefficients`, :class:`SpectralVariance`,
:class:`Pose`)
are the core's own frozen classes, and the linear model is linearised once per
implement. A field is given in any form :func:`tillvib.field.as_field` takes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

from tillvib import _core
from tillvib import validate as check
from tillvib._core import (
    VARIANCE_RTOL,
    Coefficients,
    Equilibrium,
    LinearModel,
    Mode,
    Pose,
    SpectralVariance,
)
from tillvib.display import implement_html, modes_html
from tillvib.document import Document, file_error, number, read_document, string
from tillvib.errors import TillvibError, invalid
from tillvib.field import FieldLike, as_field
from tillvib.files import atomic_write
from tillvib.paths import flatten, set_params

__all__ = [
    "Coefficients",
    "Equilibrium",
    "Implement",
    "LinearModel",
    "Mode",
    "Modes",
    "Pose",
    "SpectralVariance",
    "VarianceSplit",
    "carrier_from_table",
    "implement_from_table",
]

#: docs/model.md §2.6: the implement's parameter names, as the core defines them
#: (``tillvib::mechanism::PARAMETER_NAMES``), and the aliases it accepts (``phi0_deg``).
IMPLEMENT_PARAMETERS: tuple[str, ...] = tuple(_core.IMPLEMENT_PARAMETERS)
IMPLEMENT_ALIASES: tuple[str, ...] = tuple(_core.IMPLEMENT_PARAMETER_ALIASES)
#: A roller's parameter names (``tillvib::mechanism::ROLLER_PARAMETER_NAMES``).
ROLLER_PARAMETERS: tuple[str, ...] = tuple(_core.ROLLER_PARAMETERS)
#: The carrying vehicle's parameter names and presets (docs/model.md §2.11,
#: ``tillvib::mechanism::CARRIER_PARAMETER_NAMES``).
CARRIER_PARAMETERS: tuple[str, ...] = tuple(_core.CARRIER_PARAMETERS)
CARRIER_PRESETS: tuple[str, ...] = tuple(_core.CARRIER_PRESETS)
_CARRIER_KEYS = ("preset", *CARRIER_PARAMETERS)

_IMPLEMENT_KEYS = ("preset", *IMPLEMENT_PARAMETERS, *IMPLEMENT_ALIASES)
#: The preset of a file that names none (docs/model.md §2.6).
DEFAULT_PRESET = "row-unit"

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


class Modes(list[Mode]):
    """The modes of an implement, slowest first: a plain list of :class:`Mode` that a
    notebook shows as one table (:func:`tillvib.display.modes_html`)."""

    def _repr_html_(self) -> str:
        return modes_html(self)


@dataclass(frozen=True)
class VarianceSplit:
    """The linear model's depth variance split by source, m² (docs/model.md §2.11,
    §3.8): ``surface + vehicle + soil == total``.

    - ``soil``: the part of the field's soil variability (0 for uniform soil), an input
      independent of the surface, so its part adds.
    - ``surface``: the surface under the implement with A held fixed.
    - ``vehicle``: the rest, what the carrier's motion of A adds (0 without a carrier).
      The vehicle's tyres read the same track as the implement, so this part carries
      the cross term of the two and may be negative.
    """

    total: float
    surface: float
    vehicle: float
    soil: float = 0.0

    @property
    def surface_share(self) -> float:
        """``surface`` / ``total`` (0 when the total is 0)."""
        return self.surface / self.total if self.total > 0 else 0.0

    @property
    def vehicle_share(self) -> float:
        """``vehicle`` / ``total`` (0 when the total is 0)."""
        return self.vehicle / self.total if self.total > 0 else 0.0

    @property
    def soil_share(self) -> float:
        """``soil`` / ``total`` (0 when the total is 0)."""
        return self.soil / self.total if self.total > 0 else 0.0


class Implement(_core.Implement):
    """A towed tillage or seeding implement on two support rollers (docs/model.md §2).

    Build it from the docs/model.md §2.6 parameters (``Implement(**params)``,
    :meth:`from_dict`, :meth:`from_toml`) or take a documented :meth:`preset`
    (``"row-unit"``, ``"cultivator"``). ``carrier=`` puts it on a carrying vehicle
    (docs/model.md §2.11): a preset name (``"row-crop-tractor"``) or a table of the
    vehicle's parameters (with an optional ``preset`` they change). Invalid input raises
    :class:`tillvib.ParameterError` naming the parameter.
    """

    PRESETS: tuple[str, ...] = tuple(_core.IMPLEMENT_PRESETS)
    """The names of the documented example implements."""

    CARRIER_PRESETS: tuple[str, ...] = tuple(_core.CARRIER_PRESETS)
    """The names of the documented carrying vehicles (docs/model.md §2.11)."""

    @classmethod
    def preset(cls, name: str, carrier: str | Mapping[str, Any] | None = None) -> Implement:
        """A documented example implement: ``"row-unit"`` or ``"cultivator"``, on the
        carrying vehicle ``carrier`` if given (``"row-crop-tractor"`` or a table)."""
        if not isinstance(name, str):
            check.choice("preset", name, cls.PRESETS)
        if carrier is not None and not isinstance(carrier, str):
            check.mapping("carrier", carrier)
            carrier = dict(carrier)
        return super().preset(name, carrier)

    def carrier_modes(self) -> Modes:
        """The carrying vehicle's own modes, heave and pitch on its tyres (docs/model.md
        §2.11), slowest first; empty without a carrier. With the one-way coupling the
        whole system's modes are :meth:`modes` and these."""
        return Modes(super().carrier_modes())

    @classmethod
    def from_dict(cls, params: Mapping[str, Any]) -> Implement:
        """Builds an implement from a parameter mapping (docs/model.md §2.6 names)."""
        check.mapping("params", params)
        for key in params:
            if not isinstance(key, str):
                raise invalid("params", key, "parameter names must be strings")
        return super().from_dict(dict(params))

    def _repr_html_(self) -> str:
        return implement_html(self)

    def at_speed(self, speed: float) -> Implement:
        """This implement at travel speed ``speed`` (m/s, at most the model's
        ``MAX_SPEED``), an implement of the same class: its working body's soil force
        (``soil_force``, docs/model.md §2.12) is evaluated there, so its equilibrium,
        modes and linear model follow it. Without a ``soil_force`` the speed changes no
        result. The bound speed survives pickling and copying."""
        bound: Implement = super().at_speed(_speed(speed))
        return bound

    def __reduce__(self) -> tuple[Any, ...]:
        # the bound speed is no parameter: carried beside the parameter dict
        if self.speed is None:
            return (type(self).from_dict, (self.to_dict(),))
        return (_bound_at_speed, (type(self), self.to_dict(), self.speed))

    def modes(self) -> Modes:
        """Natural frequencies, damping ratios and shapes of the linear model about the
        flat-soil equilibrium (docs/model.md §2.4), slowest first."""
        return Modes(super().modes())

    def equilibrium(self, heights: Sequence[float] = (0.0, 0.0, 0.0)) -> Equilibrium:
        """Static equilibrium for constant soil heights [O, O1, W] (flat soil by default)."""
        return super().equilibrium(check.numbers("heights", heights, length=3).tolist())

    def accelerations(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        heights: Sequence[float] = (0.0, 0.0, 0.0),
        rates: Sequence[float] = (0.0, 0.0, 0.0),
        bilateral: bool = False,
        base: Sequence[float] | None = None,
    ) -> Any:
        """The nonlinear model at one state (docs/model.md §2.3): q, qd one entry per
        coordinate, heights and rates of the soil under O, O1, W. ``base`` = (z_A, ż_A,
        z̈_A, θ_c, θ̇_c, θ̈_c) prescribes the motion of the hitch point A and of the hitch
        frame's pitch (docs/model.md §2.11)."""
        return super().accelerations(
            check.numbers("q", q).ravel().tolist(),
            check.numbers("qd", qd).ravel().tolist(),
            check.numbers("heights", heights, length=3).tolist(),
            check.numbers("rates", rates, length=3).tolist(),
            check.flag("bilateral", bilateral),
            None if base is None else check.numbers("base", base, length=6).tolist(),
        )

    def carrier_accelerations(
        self,
        y: Sequence[float],
        yd: Sequence[float],
        heights: Sequence[float] = (0.0, 0.0),
        rates: Sequence[float] = (0.0, 0.0),
    ) -> tuple[float, float]:
        """The carrying vehicle's (z̈_c, θ̈_c) at y = (z_c, θ_c), ẏ over the soil heights
        and rates under its front and rear tyres (docs/model.md §2.11)."""
        return super().carrier_accelerations(
            check.numbers("y", y, length=2).tolist(),
            check.numbers("yd", yd, length=2).tolist(),
            check.numbers("heights", heights, length=2).tolist(),
            check.numbers("rates", rates, length=2).tolist(),
        )

    def pose(self, q: Sequence[float], heights: Sequence[float] = (0.0, 0.0, 0.0)) -> Pose:
        """Where the implement's points are at coordinates ``q`` (one entry per
        coordinate) over soil heights ``heights`` under O, O1, W (docs/model.md §2.1):
        A, B, E, W, the roller axles and contact points, X relative to A and Z absolute,
        m. What :meth:`tillvib.Trace.animate` draws."""
        return super().pose(
            check.numbers("q", q).ravel().tolist(),
            check.numbers("heights", heights, length=3).tolist(),
        )

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> Implement:
        """Reads an implement from a TOML file: the parameters at the top level (what
        :meth:`to_toml` writes) or an ``[implement]`` table, in the one schema of
        campaign and study files (a ``preset``, parameters, roller tables, dotted
        paths; :mod:`tillvib.config`). Errors name the file, line and key."""
        doc = read_document(path)
        if not doc.data:
            raise file_error(
                doc.path,
                None,
                "the file describes no implement (it is empty)",
                'give a preset (preset = "row-unit") or the parameters, as to_toml writes',
            )
        if "implement" in doc.data:
            # an [implement] table, alone or in a campaign/study file: the rest is the
            # campaign's; a document-level [carrier] is the implement's vehicle
            implement = implement_from_table(
                doc, doc.data["implement"], key="implement", carrier=doc.data.get("carrier")
            )
        else:
            implement = implement_from_table(doc, doc.data, key="")
        return cls.from_dict(implement.to_dict())

    def to_toml(self, path: str | PathLike[str]) -> None:
        """Writes the parameters to a TOML file that :meth:`from_toml` reads back."""
        import tomli_w

        data = tomli_w.dumps(self.to_dict()).encode()
        atomic_write(check.path("path", path), lambda fh: fh.write(data), what="the TOML file")

    def _linear_at(self, speed: float) -> LinearModel:
        """The linear model at travel speed ``speed``: this implement's own (linearised
        once) unless its soil force follows the speed (``soil_force``), then that of
        :meth:`at_speed` (:func:`at_speed`)."""
        bound: Implement = at_speed(self, speed)
        return bound.linearize()

    def coefficients(self) -> Coefficients:
        """a, b, c, d of a φ̈ + b φ̇ + c φ = d + inputs (parallelogram hitch only)."""
        return self.linearize().coefficients()

    def depth_frf(self, freq_hz: npt.ArrayLike, speed: float) -> ComplexArray:
        """Complex transfer H from the soil track to the depth deviation (docs/model.md
        §2.4), with the delays of O, O₁ and W at travel speed ``speed`` (m/s); same
        shape as ``freq_hz`` (Hz)."""
        speed = _speed(speed)
        return self._linear_at(speed).depth_frf(_frequencies(freq_hz), speed)

    def roller_force_frf(self, freq_hz: npt.ArrayLike, speed: float) -> ComplexArray:
        """Complex transfers from the soil track to each roller's linear force, N/m
        (docs/model.md §2.8): shape ``freq_hz.shape + (2,)``, front then rear."""
        speed = _speed(speed)
        return self._linear_at(speed).roller_force_frf(_frequencies(freq_hz), speed)

    def depth_spectrum(self, freq_hz: npt.ArrayLike, speed: float, field: FieldLike) -> FloatArray:
        """One-sided PSD of the depth deviation, m²/Hz: S(f) = |H(2πf)|² G_d(f/V₀)/V₀,
        over ``field`` (a :class:`tillvib.Field`, a class letter or a table)."""
        speed = _speed(speed)
        return self._linear_at(speed).depth_spectrum(_frequencies(freq_hz), speed, as_field(field))

    def variance(
        self, speed: float, field: FieldLike, rtol: float = VARIANCE_RTOL
    ) -> SpectralVariance:
        """Variances of the depth deviation and of both roller forces over ``field`` at
        ``speed`` (m/s), from one quadrature (docs/model.md §2.4), with the Gaussian
        exceedance and lift-off probabilities that follow from them. With soil
        variability in the field (docs/model.md §3.8) they include its part
        (:meth:`soil_variance`): the two inputs are independent, so the parts add."""
        speed = _speed(speed)
        return self._linear_at(speed).variance(
            speed, as_field(field), check.number("rtol", rtol, positive=True)
        )

    def variance_split(self, speed: float, field: FieldLike) -> VarianceSplit:
        """The depth variance over ``field`` at ``speed`` split by source
        (:class:`VarianceSplit`): the field's soil variability (docs/model.md §3.8), the
        surface with A held fixed, and what the carrier adds (the rest, with the cross
        term: §2.11). The vehicle does not feel the soil factor (one-way coupling), so
        the soil's part is the same with A held fixed."""
        field = as_field(field)
        total = self.variance(speed, field).depth
        soil_part = self.soil_variance(speed, field) if field.soil is not None else None
        soil = 0.0 if soil_part is None else float(soil_part.depth)
        if self.carrier is None:
            return VarianceSplit(total=total, surface=total - soil, vehicle=0.0, soil=soil)
        params = {k: v for k, v in self.to_dict().items() if k != "carrier"}
        fixed = Implement.from_dict(params).variance(speed, field).depth
        return VarianceSplit(total=total, surface=fixed - soil, vehicle=total - fixed, soil=soil)

    def soil_variance(
        self, speed: float, field: FieldLike, rtol: float = VARIANCE_RTOL
    ) -> SpectralVariance | None:
        """The part of :meth:`variance` that the field's soil variability adds
        (docs/model.md §3.8), ``None`` for uniform soil; the surface's part is the
        difference."""
        speed = _speed(speed)
        return self._linear_at(speed).soil_variance(
            speed, as_field(field), check.number("rtol", rtol, positive=True)
        )

    def depth_variance(self, speed: float, field: FieldLike) -> float:
        """Variance of the depth deviation, m²: σ² = ∫ S(f) df over the field's band."""
        return self.variance(speed, field).depth

    def depth_rms(self, speed: float, field: FieldLike) -> float:
        """RMS depth deviation of the linear model, m: √(:meth:`depth_variance`)."""
        return self.variance(speed, field).depth_rms


#: Largest frequency magnitude the frequency responses take, Hz: far above any mode of
#: the rigid-body model, and below where |iω|⁴ of the response's algebra overflows.
MAX_FREQUENCY_HZ = 1e9


def _frequencies(freq_hz: npt.ArrayLike) -> FloatArray:
    f = check.numbers("freq_hz", freq_hz)
    if f.size and float(np.abs(f).max()) > MAX_FREQUENCY_HZ:
        raise invalid(
            "freq_hz",
            float(np.abs(f).max()),
            f"frequencies must be at most {MAX_FREQUENCY_HZ:g} Hz in magnitude (the model's modes "
            "are a few Hz; its response beyond is the rigid bodies' fall-off)",
        )
    return f


def _bound_at_speed(cls: type[Implement], params: Mapping[str, Any], speed: float) -> Implement:
    return cls.from_dict(params).at_speed(speed)


def _speed(speed: float) -> float:
    return check.number("speed", speed, positive=True)


def at_speed(implement: Any, speed: float) -> Any:
    """``implement`` at travel speed ``speed`` (m/s) if its working body's soil force
    follows the speed (``soil_force``, docs/model.md §2.12), else ``implement`` itself:
    what every analysis and campaign at one speed uses."""
    if getattr(implement, "soil_force", None) is None or implement.speed == speed:
        return implement
    return implement.at_speed(speed)


# ---------------------------------------------------------------- the implement's TOML schema


def carrier_from_table(doc: Document, table: Any, *, key: str = "carrier") -> dict[str, Any] | None:
    """The carrying vehicle a ``[carrier]`` table describes (docs/model.md §2.11): a
    ``preset`` (``"row-crop-tractor"``) and/or its parameters, as the dict
    :class:`tillvib.Implement` takes for ``carrier``; ``None`` without one. A bare
    string is a preset name."""
    if table is None:
        return None
    if isinstance(table, str):
        table = {"preset": table}
    if not isinstance(table, Mapping):
        raise doc.invalid(
            key,
            table,
            "must be a table [carrier]: a preset and/or the docs/model.md §2.11 parameters",
        )
    out: dict[str, Any] = {}
    for name, value in table.items():
        if name not in _CARRIER_KEYS:
            raise doc.unknown(f"{key}.{name}", _CARRIER_KEYS)
        if name == "preset":
            out[name] = string(doc, f"{key}.preset", value, CARRIER_PRESETS)
        else:
            out[name] = number(doc, f"{key}.{name}", value)
    return out


def implement_from_table(
    doc: Document, table: Any, *, key: str = "implement", carrier: Any = None
) -> Any:
    """The :class:`tillvib.Implement` an ``[implement]`` table describes (``None``: the
    default preset). Parameters replace the preset's; ``[[implement.rollers]]`` tables
    change the preset's rollers entry by entry; dotted paths (``"rollers.0.k"``,
    ``"e.0"``) are applied last. The carrier is the table's own ``carrier`` sub-table or
    the document's ``[carrier]`` (``carrier``; not both, :func:`carrier_from_table`).
    The model validates the result; its error comes back located at the key it names."""

    def at(name: str) -> str:
        return f"{key}.{name}" if key else name

    if isinstance(table, Mapping) and "carrier" in table:
        if carrier is not None:
            raise doc.invalid(
                at("carrier"),
                table["carrier"],
                "give the carrier once: [carrier] or [implement.carrier]",
            )
        vehicle = carrier_from_table(doc, table["carrier"], key=at("carrier"))
        carrier_key = at("carrier")
        table = {k: v for k, v in table.items() if k != "carrier"}
    else:
        vehicle = carrier_from_table(doc, carrier)
        carrier_key = "carrier"
    if vehicle is not None:
        bare = implement_from_table(doc, table, key=key)
        try:
            return Implement.from_dict({**bare.to_dict(), "carrier": vehicle})
        except TillvibError as err:
            said = str(getattr(err, "parameter", None) or "carrier")
            where = carrier_key + said[len("carrier") :] if said.startswith("carrier") else key
            raise doc.error(err, where) from None

    if table is None:
        return Implement.preset(DEFAULT_PRESET)
    if not isinstance(table, Mapping):
        raise doc.invalid(key, table, "must be a table [implement]: a preset and/or parameters")
    plain: dict[str, Any] = {}
    dotted: dict[str, Any] = {}
    table = dict(table)
    if "soil_force" in table:  # one parameter that is a table (docs/model.md §2.12)
        soil_force = table.pop("soil_force")
        if not isinstance(soil_force, Mapping):
            raise doc.invalid(
                at("soil_force"),
                soil_force,
                'must be a table [implement.soil_force]: implement = "chisel-plow", '
                'texture = "medium", width, vertical_ratio (or a, b, c, texture_factor, '
                "width, per_depth, vertical_ratio)",
            )
        plain["soil_force"] = dict(soil_force)
    # sub-tables as dotted paths: TOML reads an unquoted ``rollers.0.k = 7e4`` as nested
    # tables, and means the same as ``"rollers.0.k"`` (no implement parameter but
    # ``soil_force`` is a table, and it is taken whole; an array of tables is one entry)
    for name, value in flatten(table, lists=False).items():
        head = name.split(".", 1)[0]
        if head not in _IMPLEMENT_KEYS or (name != head and head == "preset"):
            raise doc.unknown(at(name), _IMPLEMENT_KEYS)
        if name == head:
            plain[name] = value
        else:
            dotted[name] = value
    rollers = plain.get("rollers")
    if isinstance(rollers, list):
        for i, roller in enumerate(rollers):
            if isinstance(roller, Mapping):
                for name in roller:
                    if name not in ROLLER_PARAMETERS:
                        raise doc.unknown(at(f"rollers[{i}].{name}"), ROLLER_PARAMETERS)

    preset = plain.pop("preset", None)
    params: dict[str, Any] = {}
    if preset is not None:
        preset = string(doc, at("preset"), preset)
        try:
            params = Implement.preset(preset).to_dict()
        except TillvibError as err:
            raise doc.error(err, at("preset")) from None
    elif not plain and not dotted:
        return Implement.preset(DEFAULT_PRESET)
    if preset is not None and "rollers" in plain:
        given = plain.pop("rollers")
        if not (isinstance(given, list) and len(given) == 2):
            raise doc.invalid(
                at("rollers"),
                given,
                "give two [[implement.rollers]] tables (front, then rear); an empty one "
                "keeps the preset's roller",
            )
        params["rollers"] = [
            {**base, **change} if isinstance(change, Mapping) else change
            for base, change in zip(params["rollers"], given, strict=True)
        ]
    if any(alias in plain for alias in IMPLEMENT_ALIASES):
        params.pop("phi0", None)  # phi0_deg replaces the preset's phi0
    params.update(plain)
    if dotted:
        for name, value in dotted.items():
            try:
                params = set_params(params, {name: value})
            except TillvibError as err:
                raise doc.error(err, at(name)) from None
    try:
        return Implement.from_dict(params)
    except TillvibError as err:
        named = getattr(err, "parameter", None)
        raise doc.error(err, at(str(named)) if named else key) from None
