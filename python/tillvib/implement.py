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
from os import PathLike
from pathlib import Path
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
from tillvib.errors import invalid
from tillvib.field import FieldLike, as_field

__all__ = [
    "Coefficients",
    "Equilibrium",
    "Implement",
    "LinearModel",
    "Mode",
    "Modes",
    "Pose",
    "SpectralVariance",
]

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


class Modes(list[Mode]):
    """The modes of an implement, slowest first: a plain list of :class:`Mode` that a
    notebook shows as one table (:func:`tillvib.display.modes_html`)."""

    def _repr_html_(self) -> str:
        from tillvib.display import modes_html

        return modes_html(self)


class Implement(_core.Implement):
    """A towed tillage or seeding implement on two support rollers (docs/model.md §2).

    Build it from the docs/model.md §2.6 parameters (``Implement(**params)``,
    :meth:`from_dict`, :meth:`from_toml`) or take a documented :meth:`preset`
    (``"row-unit"``, ``"cultivator"``). Invalid input raises
    :class:`tillvib.ParameterError` naming the parameter.
    """

    PRESETS: tuple[str, ...] = tuple(_core.IMPLEMENT_PRESETS)
    """The names of the documented example implements."""

    @classmethod
    def preset(cls, name: str) -> Implement:
        """A documented example implement: ``"row-unit"`` or ``"cultivator"``."""
        if not isinstance(name, str):
            check.choice("preset", name, cls.PRESETS)
        return super().preset(name)

    @classmethod
    def from_dict(cls, params: Mapping[str, Any]) -> Implement:
        """Builds an implement from a parameter mapping (docs/model.md §2.6 names)."""
        check.mapping("params", params)
        for key in params:
            if not isinstance(key, str):
                raise invalid("params", key, "parameter names must be strings")
        return super().from_dict(dict(params))

    def _repr_html_(self) -> str:
        from tillvib.display import implement_html

        return implement_html(self)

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
    ) -> Any:
        """The nonlinear model at one state (docs/model.md §2.3): q, qd one entry per
        coordinate, heights and rates of the soil under O, O1, W."""
        return super().accelerations(
            check.numbers("q", q).ravel().tolist(),
            check.numbers("qd", qd).ravel().tolist(),
            check.numbers("heights", heights, length=3).tolist(),
            check.numbers("rates", rates, length=3).tolist(),
            check.flag("bilateral", bilateral),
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
        from tillvib.config import implement_from_table, read_document

        doc = read_document(path)
        table = doc.data.get("implement") if set(doc.data) == {"implement"} else doc.data
        implement = implement_from_table(
            doc, table, key="implement" if table is not doc.data else ""
        )
        return cls.from_dict(implement.to_dict())

    def to_toml(self, path: str | PathLike[str]) -> None:
        """Writes the parameters to a TOML file that :meth:`from_toml` reads back."""
        import tomli_w

        Path(path).write_bytes(tomli_w.dumps(self.to_dict()).encode())

    def _linear_at(self, speed: float) -> LinearModel:
        """The linear model at travel speed ``speed``: this implement's own (linearised
        once) unless its soil force follows the speed (``soil_force``), then that of
        :meth:`at_speed`."""
        if self.soil_force is None or self.speed == speed:
            return self.linearize()
        return self.at_speed(speed).linearize()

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


def _frequencies(freq_hz: npt.ArrayLike) -> FloatArray:
    return check.numbers("freq_hz", freq_hz)


def _speed(speed: float) -> float:
    return check.number("speed", speed, positive=True)


def at_speed(implement: Any, speed: float) -> Any:
    """``implement`` at travel speed ``speed`` (m/s) if its working body's soil force
    follows the speed (``soil_force``, docs/model.md §2.12), else ``implement`` itself:
    what every analysis and campaign at one speed uses."""
    if getattr(implement, "soil_force", None) is None or implement.speed == speed:
        return implement
    return implement.at_speed(speed)
