"""Field surfaces (docs/model.md §3): ISO 8608 and custom random profiles, measured
profiles, and rigid-roller envelopes.

:class:`Field` is the public face of the Rust ``tillvib._core.Field``: constructors,
dictionary/CSV I/O and vectorised helpers live here, the numerics in the core.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Iterable, Mapping, Sequence
from os import PathLike
from pathlib import Path
from typing import Any, Union

import numpy as np
import numpy.typing as npt

from tillvib import _core
from tillvib import validate as check
from tillvib._core import Field as _CoreField
from tillvib._core import ParameterError, SoilVariability, roller_envelope
from tillvib.errors import ModelWarning, _facts, invalid, missing, unknown
from tillvib.files import read_regular

#: The one default band of every field, cycles/m: wavelengths 20 m down to 0.1 m
#: (docs/model.md §3 says why). Defined by the core (``tillvib::profile::DEFAULT_BAND``).
DEFAULT_BAND: tuple[float, float] = (float(_core.DEFAULT_BAND[0]), float(_core.DEFAULT_BAND[1]))

#: Reference spatial frequency of ISO 8608, cycles/m (``tillvib::profile::N0``).
N0: float = float(_core.N0)

#: ISO 8608 class letters, k = 0 (A) ... 7 (H), as the core lists them.
ISO_CLASSES: tuple[str, ...] = tuple(_core.ISO_CLASSES)

#: The forms a field may be given in, wherever tillvib takes one (see :func:`as_field`).
FieldLike = Union["Field", str, Mapping[str, Any]]


def as_soil(spec: Any, *, parameter: str = "soil") -> SoilVariability | None:
    """The :class:`SoilVariability` a user means (docs/model.md §3.8): one (returned as
    it is), ``None`` (uniform soil), or a mapping ``{"cv": 0.3, "correlation_length":
    5.0, "rollers": false}`` as in a TOML ``soil = {...}`` key of a field (``rollers``
    optional, default false; ``lateral_correlation_length`` optional, the length across
    the row, default the correlation length, ``0`` independent tracks, ``inf`` the same
    soil on every track). Anything else is a :class:`tillvib.ParameterError` naming
    ``parameter``."""
    if spec is None or isinstance(spec, SoilVariability):
        return spec
    if not isinstance(spec, Mapping):
        raise invalid(
            parameter,
            spec,
            "give a tillvib.SoilVariability or a table {cv = 0.3, correlation_length = 5.0, "
            "rollers = false}",
        )
    allowed = ("correlation_length", "cv", "lateral_correlation_length", "rollers")
    extra = sorted(str(k) for k in spec if k not in allowed)
    if extra:
        raise unknown(f"{parameter}.{extra[0]}", allowed)
    for key, hint in (
        ("cv", "the factor's coefficient of variation, e.g. 0.3"),
        ("correlation_length", "the exponential correlation length, m, e.g. 5.0"),
    ):
        if key not in spec:
            raise missing(f"{parameter}.{key}", hint)
    rollers = spec.get("rollers", False)
    if not isinstance(rollers, bool):
        raise invalid(f"{parameter}.rollers", rollers, "must be true or false")
    lateral = spec.get("lateral_correlation_length")
    if lateral is not None and (
        isinstance(lateral, (bool, np.bool_)) or not isinstance(lateral, numbers.Real)
    ):
        raise invalid(
            f"{parameter}.lateral_correlation_length",
            lateral,
            "must be a length >= 0, m (0: independent tracks, inf: the same soil on every track)",
        )
    try:
        return SoilVariability(
            check.number(f"{parameter}.cv", spec["cv"]),
            check.number(f"{parameter}.correlation_length", spec["correlation_length"]),
            rollers,
            None if lateral is None else float(lateral),
        )
    except ParameterError as err:
        named = err.parameter or "soil"
        full = parameter + named[len("soil") :] if named.startswith("soil") else named
        raise invalid(full, err.value, err.fix or str(err)) from None


def soil_to_dict(soil: SoilVariability) -> dict[str, Any]:
    """The TOML/JSON-ready table of ``soil`` that :func:`as_soil` reads back."""
    out: dict[str, Any] = {
        "cv": float(soil.cv),
        "correlation_length": float(soil.correlation_length),
        "rollers": bool(soil.rollers),
    }
    if soil.lateral_correlation_length != soil.correlation_length:
        out["lateral_correlation_length"] = float(soil.lateral_correlation_length)
    return out


def iso_gd0(cls: str) -> float:
    """The class's geometric-mean ``G_d(n0) = 16·4^k × 1e-6`` m³ (docs/model.md §3),
    as the core defines it."""
    return float(Field.iso8608(str(cls)).gd0)  # type: ignore[arg-type]


def as_field(
    spec: Any, *, parameter: str = "field", base_dir: str | PathLike[str] | None = None
) -> Field:
    """The :class:`Field` a user means, from any accepted form. Every entry point that
    takes a field calls this once, at its edge, so that the same input is the same
    surface everywhere.

    - a :class:`Field` (returned as it is);
    - an ISO 8608 class letter, ``"C"``: :meth:`Field.iso8608` with w = 2 over
      :data:`DEFAULT_BAND`;
    - a mapping, as in a TOML ``[field]`` table: ``{"class": "C", "w": 2.0,
      "band": [n_min, n_max]}``, ``{"gd0": 256e-6, "w": 2.0, "band": ...}``,
      ``{"measured": "survey.csv"}`` (relative to ``base_dir``), or the
      :meth:`Field.to_dict` form with ``"kind"``; any of them with a ``"soil"`` table,
      the soil varying along the row (:func:`as_soil`), and a ``"track"`` table
      ``{y = 0.76, coherence = "isotropic", directions = 16}``, the field read along
      its track at y across the row (:meth:`Field.track`; coherence and directions
      optional).

    Anything else is a :class:`tillvib.ParameterError` naming ``parameter``.
    """
    if isinstance(spec, Field):
        return spec
    if isinstance(spec, _CoreField):
        return Field.from_dict(_as_dict(spec))
    if isinstance(spec, str):
        if spec.strip().upper() not in ISO_CLASSES:
            raise invalid(parameter, spec, "an ISO 8608 class letter is one of A..H")
        return Field.iso8608(spec)
    if isinstance(spec, Mapping):
        if "kind" in spec:
            return Field.from_dict(spec)
        if "track" in spec:
            rest = {k: v for k, v in spec.items() if k != "track"}
            base = as_field(rest, parameter=parameter, base_dir=base_dir)
            return base._track_from(spec["track"], parameter=f"{parameter}.track")
        if "soil" in spec:
            soil = as_soil(spec["soil"], parameter=f"{parameter}.soil")
            rest = {k: v for k, v in spec.items() if k != "soil"}
            return as_field(rest, parameter=parameter, base_dir=base_dir).with_soil(soil)
        allowed = ("band", "class", "gd0", "measured", "soil", "w")
        extra = sorted(str(k) for k in spec if k not in allowed)
        if extra:
            raise unknown(f"{parameter}.{extra[0]}", allowed)
        given = [k for k in ("class", "gd0", "measured") if k in spec]
        if len(given) != 1:
            raise invalid(
                parameter,
                dict(spec),
                "give exactly one of class (ISO 8608 A-H), gd0 (G_d(n0), m^3) or "
                "measured (a CSV file of x, z)",
            )
        if given[0] == "measured":
            if len(spec) > 1:
                raise invalid(
                    parameter, dict(spec), "a measured field takes no w or band: the survey is it"
                )
            path = Path(spec["measured"])
            if base_dir is not None and not path.is_absolute():
                path = Path(base_dir) / path
            try:
                return Field.from_csv(path)
            except ParameterError as err:  # the survey file, named as the input names it
                if err.parameter != "path":
                    raise
                raise invalid(
                    f"{parameter}.measured", str(spec["measured"]), err.fix or str(err)
                ) from None
        w = spec.get("w", 2.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)):
            raise invalid(f"{parameter}.w", w, "must be a number (the waviness, 2 for ISO 8608)")
        band = spec.get("band")
        if given[0] == "class":
            letter = spec["class"]
            if not isinstance(letter, str) or letter.strip().upper() not in ISO_CLASSES:
                raise invalid(f"{parameter}.class", letter, "must be an ISO 8608 letter A..H")
            return Field.iso8608(letter, w, band)
        gd0 = spec["gd0"]
        if isinstance(gd0, bool) or not isinstance(gd0, (int, float)):
            raise invalid(f"{parameter}.gd0", gd0, "must be a number: G_d(n0) in m^3")
        return Field.psd(gd0, w, band)
    raise invalid(
        parameter,
        spec,
        "give a tillvib.Field, an ISO 8608 class letter such as 'C', or a table such as "
        "{'class': 'C', 'band': [0.05, 10.0]}",
    )


def phi_from_gd(gd0: float, w: float, omega: float = 1.0) -> float:
    """Angular-frequency PSD ``Φ(Ω) = G_d(Ω/2π)/(2π)``, m³, of an ISO-form spectrum."""
    n = omega / (2.0 * math.pi)
    return gd0 * float((n / N0) ** (-w)) / (2.0 * math.pi)


def _coherence_args(coherence: Any) -> tuple[str | None, dict[str, float]]:
    """The core's (name, parameters) of a coherence given as a name or as a mapping of
    the parametric form's omega_p, p and alpha (``None``: the field's own default)."""
    if coherence is None or isinstance(coherence, str):
        return coherence, {}
    if isinstance(coherence, Mapping):
        extra = sorted(set(coherence) - {"omega_p", "p", "alpha"})
        if extra:
            raise unknown(f"coherence.{extra[0]}", ["omega_p", "p", "alpha"])
        return "parametric", {k: check.number(f"coherence.{k}", v) for k, v in coherence.items()}
    raise invalid(
        "coherence",
        coherence,
        'must be "isotropic", "chrono", "identical", "independent", "surveyed" '
        "or a mapping of omega_p, p and alpha",
    )


class Field(_CoreField):
    """A field surface: an ISO-form displacement spectrum over a band, or a measured
    profile.

    Build one with :meth:`iso8608`, :meth:`psd`, :meth:`measured`, :meth:`from_csv` or
    :meth:`from_dict`. Every method is in SI units; spatial frequencies in cycles/m.
    Each takes an optional ``soil``: a :class:`tillvib.SoilVariability` (or its table),
    the soil's reaction varying along the row (docs/model.md §3.8); see
    :meth:`with_soil`.
    """

    @classmethod
    def iso8608(
        cls,
        iso_class: str,
        w: float = 2.0,
        band: Sequence[float] | None = None,
        soil: Any = None,
    ) -> Field:
        """ISO 8608 class ``iso_class`` ("A".."H") at its geometric mean, waviness
        ``w``, over ``band`` = (n_min, n_max) cycles/m (default :data:`DEFAULT_BAND`)."""
        if not isinstance(iso_class, str):
            raise invalid("class", iso_class, "must be an ISO 8608 class letter A..H")
        return cls(
            "iso8608",
            iso_class=iso_class,
            w=check.number("w", w),
            band=_band(band),
            soil=as_soil(soil),
        )

    @classmethod
    def psd(
        cls,
        gd0: float,
        w: float = 2.0,
        band: Sequence[float] | None = None,
        soil: Any = None,
    ) -> Field:
        """``G_d(n) = gd0 (n/n0)^(-w)`` on ``band``, n0 = 0.1 cycles/m, gd0 in m³."""
        return cls(
            "psd",
            gd0=check.number("gd0", gd0, positive=True),
            w=check.number("w", w),
            band=_band(band),
            soil=as_soil(soil),
        )

    @classmethod
    def measured(
        cls,
        x: npt.ArrayLike,
        z: npt.ArrayLike,
        soil: Any = None,
        y: npt.ArrayLike | None = None,
    ) -> Field:
        """A surveyed profile: heights ``z`` (m) at strictly increasing positions
        ``x`` (m), evenly spaced or not (sampling interpolates linearly).

        A survey of parallel lines across the row gives ``y``, the lines' strictly
        increasing lateral positions (m, spanning 0), and ``z`` of shape ``(len(y),
        len(x))``, one row per line on the common ``x``. :meth:`sample_tracks` then reads
        a track at any position between the outer lines, linear in y between the two
        lines beside it (a line's own position reads it, bit for bit), and everything
        that reads one track (:meth:`sample`, :meth:`psd_at`, a simulation) reads the
        track at y = 0 (docs/model.md §3.9)."""
        if np.ndim(x) != 1 and not isinstance(x, (str, bytes)):
            raise invalid("x", x, "must be a sequence of positions, m")
        xa = np.ascontiguousarray(check.numbers("x", x, finite=False).ravel())
        if y is None:
            za = np.ascontiguousarray(check.numbers("z", z, finite=False).ravel())
            out = cls("measured", x=xa, z=za, soil=as_soil(soil))
            _warn_steep(xa, za)
            return out
        if np.ndim(y) != 1 or isinstance(y, (str, bytes)):
            raise invalid("y", y, "must be a sequence of the lines' lateral positions, m")
        ya = np.ascontiguousarray(check.numbers("y", y, finite=False).ravel())
        zs = check.numbers("z", z, finite=False)
        if zs.shape != (ya.size, xa.size):
            raise invalid(
                "z",
                f"shape {zs.shape}",
                f"must be one row of {xa.size} heights (one per x) for each of the "
                f"{ya.size} lines in y: shape ({ya.size}, {xa.size})",
            )
        out = cls("measured", x=xa, z=np.ascontiguousarray(zs.ravel()), y=ya, soil=as_soil(soil))
        for line in zs:
            _warn_steep(xa, line)
        return out

    def track(
        self,
        y: float,
        coherence: str | Mapping[str, float] | None = None,
        directions: int | None = None,
    ) -> Field:
        """This field read along its track at lateral position ``y`` (m, within ±50 m)
        across the row (docs/model.md §3.9): every reader of one track —
        :meth:`sample`, :func:`tillvib.simulate`, a campaign and every estimator — then
        reads row y of :meth:`sample_tracks` with ``coherence`` (default
        ``"isotropic"``) and ``directions``, bit for bit, over the soil's own track at y
        (:meth:`tillvib.SoilVariability.sample_tracks`). A track has the field's law, so
        its spectrum, analytic σ and control expectations are the field's; two tracks'
        campaigns with one seed are the runs of one surface across the row. A synthetic
        field only; ``"identical"`` reads the field's own surface (the soil still its
        track at y, by its own lateral correlation length)."""
        return self._track_from(
            {"y": y, "coherence": coherence, "directions": directions}, parameter="track"
        )

    def _track_from(self, spec: Any, *, parameter: str) -> Field:
        """:meth:`track` from a table ``{y, coherence, directions}`` (the last two
        optional), names prefixed with ``parameter``."""
        check.mapping(parameter, spec)
        if self._track_spec is not None:  # the core's rule (Field::on_track), for this path
            raise invalid(
                "track",
                f"y = {self._track_spec[0]}",
                "this field is already read along one track: take the track of the field itself",
            )
        allowed = ("coherence", "directions", "y")
        extra = sorted(str(k) for k in spec if k not in allowed)
        if extra:
            raise unknown(f"{parameter}.{extra[0]}", allowed)
        if "y" not in spec:
            raise missing(f"{parameter}.y", "give the track's lateral position, m")
        name, params = _coherence_args(spec.get("coherence"))
        directions = spec.get("directions")
        track = (
            check.number(f"{parameter}.y", spec["y"]),
            name,
            None
            if directions is None
            else check.integer(f"{parameter}.directions", directions, 1, 1 << 16),
            params.get("omega_p"),
            params.get("p"),
            params.get("alpha"),
        )
        kwargs: dict[str, Any]
        if self.kind == "iso8608":
            kwargs = {"iso_class": self.iso_class, "w": self.w, "band": self.band}
        elif self.kind == "psd":
            kwargs = {"gd0": self.gd0, "w": self.w, "band": self.band}
        else:  # refused by the core, naming the field
            kwargs = {"x": self.survey_x, "z": self.survey_z}
        try:
            return type(self)(self.kind, **kwargs, soil=self.soil, track=track)
        except ParameterError as err:
            named = err.parameter or ""
            if named in ("track.y", "directions"):
                key = named.removeprefix("track.")
                raise invalid(f"{parameter}.{key}", err.value, err.fix or str(err)) from None
            raise

    @property
    def track_spec(self) -> dict[str, Any] | None:
        """The track across the row this field is read along (:meth:`track`), as the
        table :meth:`track` and a TOML ``track = {...}`` take, or ``None``."""
        spec = self._track_spec
        if spec is None:
            return None
        y, name, params, directions = spec
        coherence: Any = name
        if params is not None:
            coherence = dict(zip(("omega_p", "p", "alpha"), params, strict=True))
        return {"y": float(y), "coherence": coherence, "directions": int(directions)}

    def with_soil(self, soil: Any) -> Field:
        """This surface with soil variability ``soil`` along the row (a
        :class:`tillvib.SoilVariability`, its table, or ``None`` for uniform soil)."""
        d = self.to_dict()
        d.pop("soil", None)
        s = as_soil(soil)
        if s is not None:
            d["soil"] = soil_to_dict(s)
        return type(self).from_dict(d)

    @classmethod
    def from_csv(cls, path: str | PathLike[str]) -> Field:
        """A measured profile from a CSV file of two columns, x and z in metres.

        Comma, semicolon, tab or space separated; with semicolons a decimal comma is
        read as a decimal point (``1;0,01`` is x = 1, z = 0.01). Lines starting with
        ``#`` are skipped, and so is one header line before the data if none of its
        fields is a number (``x,z``). Every other line must be exactly two plain decimal
        numbers (``2_0``, a third column, a stray character or a NUL byte is an error
        naming the line). The file must be a regular UTF-8 text file of at most
        :data:`tillvib.files.MAX_TEXT_BYTES` bytes (not a pipe or a device).

        A survey of parallel lines across the row has a header naming x and then each
        line's lateral position in metres (``x,-0.76,0,0.76``), and one column of heights
        per line: :meth:`measured` with ``y``.
        """

        xs: list[float] = []
        zs: list[float] = []
        header_seen = False
        ys: list[float] | None = None
        path = check.path("path", path)
        what = "a CSV file of x, z in m"
        try:
            raw = read_regular("path", path, what)
        except ParameterError as err:
            raise _facts(err, path=path) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            fix = f"give {what} (not UTF-8 text)"
            raise _facts(invalid("path", str(path), fix), path=path) from None
        for lineno, raw_line in enumerate(text.splitlines(), start=1):
            line = raw_line.strip()
            if not line or line.startswith("#"):
                continue
            parts = _csv_fields(line)
            values = [_csv_number(p) for p in parts]
            if not xs and not header_seen and all(v is None for v in values) and _is_header(line):
                header_seen = True
                continue
            if (
                not xs
                and not header_seen
                and len(parts) > 2
                and values[0] is None
                and _is_header(parts[0])
                and all(v is not None for v in values[1:])
            ):
                header_seen = True
                ys = values[1:]  # type: ignore[assignment]
                continue
            columns = 2 if ys is None else 1 + len(ys)
            if len(parts) != columns or any(v is None for v in values):
                want = "two, x and z" if ys is None else f"{columns}, x and one per line"
                problem = (
                    f"has {len(parts)} columns; give {want}"
                    if len(parts) != columns and all(v is not None for v in values)
                    else ("is not two numbers x, z" if ys is None else f"is not {columns} numbers")
                )
                raise invalid(
                    "path",
                    str(path),
                    f"line {lineno} ({line!r}) {problem}",
                    path=path,
                    line=lineno,
                ) from None
            xs.append(values[0])  # type: ignore[arg-type]
            zs.extend(values[1:])  # type: ignore[arg-type]
        if ys is None:
            return cls.measured(xs, zs)
        lines = np.asarray(zs, dtype=float).reshape(len(xs), len(ys)).T
        return cls.measured(xs, lines, y=ys)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Field:
        """The inverse of :meth:`to_dict`."""
        check.mapping("field", d)
        if "kind" not in d:
            raise missing("kind", "one of 'iso8608', 'psd', 'measured'")
        kind = d["kind"]
        known = {
            "iso8608": {"kind", "class", "w", "band", "soil", "track"},
            "psd": {"kind", "gd0", "w", "band", "soil", "track"},
            "measured": {"kind", "x", "y", "z", "soil"},
        }
        if not isinstance(kind, str) or kind not in known:
            raise invalid("kind", kind, "must be 'iso8608', 'psd' or 'measured'")
        extra = set(d) - known[kind]
        if extra:
            raise unknown(sorted(str(k) for k in extra)[0], sorted(known[kind]))
        soil = as_soil(d.get("soil"))
        if kind == "measured":
            return cls.measured(d.get("x", []), d.get("z", []), soil, d.get("y"))
        if kind == "iso8608":
            if "class" not in d:
                raise missing("class", "an ISO 8608 letter A..H")
            out = cls.iso8608(d["class"], d.get("w", 2.0), d.get("band"), soil)
        else:
            if "gd0" not in d:
                raise missing("gd0", "G_d(n0) in m^3")
            out = cls.psd(d["gd0"], d.get("w", 2.0), d.get("band"), soil)
        return out if "track" not in d else out._track_from(d["track"], parameter="track")

    def to_dict(self) -> dict[str, Any]:
        """A plain, JSON/TOML-ready description that :meth:`from_dict` turns back into
        an equal field (a ``"soil"`` table only if the soil varies, a ``"track"`` table
        only if it is read along a track across the row)."""
        out: dict[str, Any]
        if self.kind == "measured":
            assert self.survey_x is not None and self.survey_z is not None
            out = {"kind": "measured", "x": self.survey_x.tolist()}
            if self.survey_y is None:
                out["z"] = self.survey_z.tolist()
            else:
                assert self.survey_lines is not None
                out["y"] = self.survey_y.tolist()
                out["z"] = self.survey_lines.tolist()
        else:
            band = [float(self.band[0]), float(self.band[1])]
            if self.kind == "iso8608":
                out = {"kind": "iso8608", "class": self.iso_class, "w": self.w, "band": band}
            else:
                out = {"kind": "psd", "gd0": self.gd0, "w": self.w, "band": band}
        if self.soil is not None:
            out["soil"] = soil_to_dict(self.soil)
        track = Field.track_spec.fget(self)  # type: ignore[attr-defined]
        if track is not None:
            out["track"] = track
        return out

    def __reduce__(self) -> tuple[Any, ...]:
        return (_from_dict, (type(self), self.to_dict()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, _CoreField):
            return NotImplemented
        return _as_dict(self) == _as_dict(other)

    def __hash__(self) -> int:
        return hash(repr(self))

    def psd_at(self, n: npt.ArrayLike) -> Any:
        """One-sided ``G_d(n)``, m³, at spatial frequency ``n`` (cycles/m): a float for
        a scalar, an array of the same shape for an array; 0 outside the band."""
        arr = np.asarray(n, dtype=float)
        out = super().psd_at(arr)
        return float(out) if arr.ndim == 0 else out

    def sample(self, length: float, dx: float, seed: int, run: int = 0) -> npt.NDArray[np.float64]:
        """Heights (m) at x = i·dx covering [0, length] for run ``run`` of campaign
        ``seed``: the same numbers whatever else is computed, by whom, in which order.
        A measured field returns its survey resampled (seed and run do not change it)."""
        return super().sample(
            check.number("length", length, positive=True),
            check.number("dx", dx, positive=True),
            check.seed("seed", seed),
            check.integer("run", run, 0, check.MAX_SEED),
        )

    def sample_runs(
        self, length: float, dx: float, seed: int, runs: Any, threads: int | None = None
    ) -> npt.NDArray[np.float64]:
        """The profiles of several runs, one row each (in the order of ``runs``), made
        in parallel; each row equals :meth:`sample` of its run, whatever ``threads``."""
        if isinstance(runs, (str, bytes, Mapping)) or not isinstance(runs, (Iterable, np.ndarray)):
            raise invalid("runs", runs, "must be a sequence of integer run indices")
        items = np.asarray(runs).ravel().tolist() if isinstance(runs, np.ndarray) else list(runs)
        run_list = [check.integer(f"runs[{i}]", r, 0, check.MAX_SEED) for i, r in enumerate(items)]
        return super().sample_runs(
            check.number("length", length, positive=True),
            check.number("dx", dx, positive=True),
            check.seed("seed", seed),
            run_list,
            check.threads("threads", threads),
        )

    def sample_tracks(
        self,
        length: float,
        dx: float,
        seed: int,
        positions: Any,
        run: int = 0,
        coherence: str | Mapping[str, float] | None = None,
        directions: int | None = None,
    ) -> npt.NDArray[np.float64]:
        """Heights (m) at x = i·dx covering [0, length] along tracks at the lateral
        ``positions`` (m, within ±50 m) of one surface across the row of run ``run`` of
        ``seed``: one row per position, each the same bits whatever the other positions.
        Every track has the field's spectrum; two tracks Δy apart have the coherence
        ``coherence`` — ``"isotropic"`` (an isotropic surface of the field's power law),
        ``"chrono"`` (the road-vehicle parametric form with the ISO class's parameters),
        ``{"omega_p": …, "p": …, "alpha": …}`` (that form with yours), ``"identical"``
        (every track :meth:`sample`) or ``"independent"`` — built from ``directions``
        random delays per run (default 16); ``"surveyed"`` reads a survey of parallel
        lines (:meth:`measured` with ``y``) between its lines. The default is
        ``"surveyed"`` for such a survey, else ``"isotropic"``. See docs/profiles.md,
        *Across the row*."""
        if isinstance(positions, (str, bytes, Mapping)) or not isinstance(
            positions, (Iterable, np.ndarray)
        ):
            raise invalid("positions", positions, "must be a sequence of lateral positions, m")
        items = (
            np.asarray(positions).ravel().tolist()
            if isinstance(positions, np.ndarray)
            else list(positions)
        )
        ys = [check.number(f"positions[{i}]", y) for i, y in enumerate(items)]
        name, params = _coherence_args(coherence)
        return super()._sample_tracks(
            check.number("length", length, positive=True),
            check.number("dx", dx, positive=True),
            check.seed("seed", seed),
            check.integer("run", run, 0, check.MAX_SEED),
            ys,
            name,
            None if directions is None else check.integer("directions", directions, 1, 1 << 16),
            **params,
        )

    def sampled_psd(self, dx: float, n: npt.ArrayLike) -> Any:
        """The exact one-sided PSD, m³, of the heights :meth:`sample` gives at spacing
        ``dx``, at spatial frequency ``n`` (cycles/m, 0 ≤ n ≤ 1/(2 dx); NaN outside): the
        synthesis kernel's spectrum with its leak at the lower band edge, the
        interpolation's response and its aliased images, averaged over the interpolation
        phase (docs/profiles.md). A float for a scalar. A measured field has none."""
        arr = np.asarray(n, dtype=float)
        out = super().sampled_psd(check.number("dx", dx, positive=True), np.array(arr, order="C"))
        return float(out) if arr.ndim == 0 else out

    def coherence_at(
        self,
        n: npt.ArrayLike,
        dy: npt.ArrayLike,
        coherence: str | Mapping[str, float] = "isotropic",
    ) -> Any:
        """The coherence ρ(n, Δy) of two tracks Δy apart (m) at spatial frequency ``n``
        (cycles/m) under ``coherence`` (as in :meth:`sample_tracks`): the real
        cross-spectral density of the two tracks over their common PSD. Broadcasts; a
        float for scalars."""
        name, params = _coherence_args(coherence)
        if name is None:
            raise invalid(
                "coherence", None, 'give a coherence model ("isotropic", "chrono", a mapping, ...)'
            )
        a, b = np.broadcast_arrays(np.asarray(n, dtype=float), np.asarray(dy, dtype=float))
        out = super()._coherence_at(name, np.array(a, order="C"), np.array(b, order="C"), **params)
        return float(out) if a.ndim == 0 else out

    def phi_at(self, omega: npt.ArrayLike) -> Any:
        """Angular-frequency PSD ``Φ(Ω) = G_d(Ω/2π)/(2π)``, m³, at Ω (rad/m)."""
        arr = np.asarray(omega, dtype=float)
        out = self.psd_at(arr / (2.0 * math.pi)) / (2.0 * math.pi)
        return float(out) if arr.ndim == 0 else out

    def rms(self) -> float:
        """Root-mean-square height, √(∫ G_d dn), m."""
        return math.sqrt(self.variance())

    def x(self, length: float, dx: float) -> npt.NDArray[np.float64]:
        """The positions matching :meth:`sample` (x = i·dx covering [0, length])."""
        n = math.floor(length / dx * (1.0 + 1e-9)) + 1
        return np.arange(n, dtype=np.float64) * dx

    def envelope(
        self,
        radius: float,
        length: float | None = None,
        dx: float | None = None,
        seed: int = 0,
        run: int = 0,
    ) -> npt.NDArray[np.float64]:
        """The profile a rigid roller of ``radius`` (m) rides on, for run ``run`` of
        ``seed`` sampled at ``dx`` over ``length`` (docs/model.md §3). A measured field
        defaults to its whole survey at its mean spacing."""
        radius = check.number("radius", radius, positive=True)
        if length is None or dx is None:
            if self.kind != "measured":
                raise missing(
                    "length" if length is None else "dx",
                    "give length and dx (m) for a random field",
                )
            xs = self.survey_x
            assert xs is not None
            span = float(xs[-1] - xs[0])
            length = span if length is None else length
            dx = span / (len(xs) - 1) if dx is None else dx
        heights = self.sample(length, dx, seed, run)
        return roller_envelope(heights, dx, radius)


def welch_psd(
    heights: npt.ArrayLike, dx: float, segment_length: float | None = None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Welch estimate of the one-sided displacement PSD of a profile sampled at ``dx``:
    (n in cycles/m, G_d in m³). Hann segments of ``segment_length`` metres (default: a
    quarter of the profile, as a power of two of samples), 50 % overlap, mean removed.
    Rows of a 2-D array are separate profiles; their estimates are averaged."""
    from scipy import signal

    h = np.atleast_2d(np.asarray(heights, dtype=float))
    n = h.shape[-1]
    if segment_length is None:
        seg = 1 << max(3, (max(n // 4, 8)).bit_length() - 1)
    else:
        seg = round(segment_length / dx)
    seg = int(min(max(seg, 8), n))
    freq, pxx = signal.welch(h, fs=1.0 / dx, nperseg=seg, axis=-1)
    return freq, pxx.mean(axis=0)


#: Steepest slope |dz/dx| of a survey taken as a field surface without a warning (45°).
MAX_SURVEY_SLOPE = 1.0


def _warn_steep(x: npt.NDArray[np.float64], z: npt.NDArray[np.float64]) -> None:
    """A :class:`tillvib.ModelWarning` for a survey steeper than
    :data:`MAX_SURVEY_SLOPE` between two points: no field is, but a survey whose
    heights are in millimetres (or centimetres) is."""
    import warnings

    slope = np.abs(np.diff(z) / np.diff(x))
    if slope.size and float(slope.max()) > MAX_SURVEY_SLOPE:
        i = int(slope.argmax())
        warnings.warn(
            f"the survey rises {float(slope[i]):.3g} m per m between x = {x[i]:g} and "
            f"{x[i + 1]:g} m, steeper than 45°: heights must be in metres (a survey in mm "
            "needs z / 1000)",
            ModelWarning,
            stacklevel=3,
        )


#: A plain decimal number as a survey writes it (no ``_`` separators, no hex).
_CSV_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf)", re.I)


def _csv_fields(line: str) -> list[str]:
    """The fields of a CSV line: semicolon-separated (a decimal comma is a decimal
    point), else comma-separated, else tab- or space-separated."""
    if ";" in line:
        return [p.strip().replace(",", ".") for p in line.split(";")]
    if "," in line:
        return [p.strip() for p in line.split(",")]
    return line.split()


def _csv_number(text: str) -> float | None:
    return float(text) if _CSV_NUMBER.fullmatch(text) else None


def _is_header(line: str) -> bool:
    """A header line is printable text naming the columns (``x,z``, ``"x [m]";"z"``)."""
    return line.replace("\t", " ").isprintable() and any(c.isalpha() for c in line)


def _band(band: Sequence[float] | None) -> tuple[float, float]:
    if band is None:
        return DEFAULT_BAND
    if isinstance(band, (str, bytes, Mapping)) or not isinstance(band, (Sequence, np.ndarray)):
        raise invalid("band", band, "give (n_min, n_max) in cycles/m")
    if len(band) != 2:
        raise invalid("band", band, "give (n_min, n_max) in cycles/m")
    lo, hi = band
    return check.number("band[0]", lo), check.number("band[1]", hi)


def _as_dict(f: _CoreField) -> dict[str, Any]:
    return Field.to_dict(f)  # type: ignore[arg-type]


def _from_dict(cls: type[Field], d: Mapping[str, Any]) -> Field:
    return cls.from_dict(d)
