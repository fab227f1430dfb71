"""Configuration files: the one TOML schema of an implement and a field, and campaign files.

Every TOML file tillvib reads — a campaign file (``tillvib run``/``tillvib montecarlo
CONFIG.toml``) and a design-study file (``tillvib sweep``/``tillvib optimize``,
:mod:`tillvib.design.config`) — describes the implement and the field the same way, and
is read by the same functions here: one TOML reader, one key-to-line map, one
:func:`implement_from_table` and one :func:`field_from_table`.

```toml
[implement]            # a preset, and/or any docs/model.md §2.6 parameter (overrides the preset)
preset = "row-unit"
m = 60.0               # the Implement.to_dict() names: numbers, e/w = [x, z], hitch
phi0_deg = 8.0         # phi0 in degrees instead of rad
"rollers.0.k" = 7e4    # a dotted path (tillvib.design paths) changes one entry
"e.0" = -0.3
[[implement.rollers]]  # front roller: these keys change the preset's (x, z, r, k, c, p, f)
c = 900.0
[[implement.rollers]]  # rear roller
[carrier]              # optional: the carrying vehicle (docs/model.md §2.11), a preset
preset = "row-crop-tractor"  # and/or its parameters m, i_p, wheelbase, l_cg, k_f, c_f,
k_r = 8e5              # k_r, c_r, l_ra (or [implement.carrier], as Implement.to_toml writes)
[field]                # ISO 8608 class (or gd0 = G_d(n0) in m^3, or measured = "file.csv")
class = "C"
w = 2.0
band = [0.05, 10.0]    # cycles/m, optional: the default is tillvib.field.DEFAULT_BAND
[campaign]
speed_kmh = 12.0       # or speed = 3.33 (m/s)
duration = 30.0        # s per run
runs = 1000
seed = 0
model = "nonlinear"    # or "linear"
tolerance = 0.02       # m
control = true         # control variates from the linear model (nonlinear model only)
step_error = true      # the step's error: the first runs again at dt/2 (tillvib.step_check)
# dt = 0.001, shard_size = 64, checkpoint = "ckpt" (relative to this file)
```

A missing ``[implement]`` is the ``row-unit`` preset, a missing ``[field]`` ISO 8608
class C over :data:`tillvib.field.DEFAULT_BAND` (the default campaign's, see
:func:`default_campaign`). Without a ``preset`` the parameters must be complete.

Every error from reading a file is a :class:`tillvib.ParameterError` (or another
:class:`tillvib.TillvibError` the model raised while building it) whose ``path`` is the
file, ``line`` the line of the offending key (of its table when the key is not written,
e.g. a missing one; ``None`` when neither is) and ``parameter`` the full key:
``implement.rollers[1].k``, ``implement.e.x`` (the core's name of e's x component),
``field.band``, ``campaign.runs``. A dotted path that names nothing is reported as
written (``implement.rollers.3.k``). An error of the file as a whole (unreadable, not
UTF-8, not TOML, nested too deeply) has ``parameter`` ``None``.
"""

from __future__ import annotations

import math
import os
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any, TypeVar

from tillvib import _core
from tillvib.campaign import MODELS
from tillvib.campaign import Campaign as _Campaign
from tillvib.design.paths import canonical_path, flatten, indexed_path, set_params
from tillvib.errors import (
    ParameterError,
    TillvibError,
    invalid,
    located,
    missing,
    unknown,
)
from tillvib.field import Field, as_field
from tillvib.files import read_regular
from tillvib.implement import Implement
from tillvib.montecarlo import monte_carlo
from tillvib.validate import path as file_path

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: tomli is the same parser (a dependency of tillvib there)
    import tomli as tomllib

__all__ = [
    "Campaign",
    "Document",
    "carrier_from_table",
    "default_campaign",
    "field_from_table",
    "implement_from_table",
    "load_campaign",
    "parse_campaign",
    "parse_document",
    "read_document",
]

E = TypeVar("E", bound=TillvibError)

DEFAULT_PRESET = "row-unit"
DEFAULT_CLASS = "C"
DEFAULT_SPEED_KMH = 12.0
DEFAULT_RUNS = _Campaign.runs
DEFAULT_DURATION = _Campaign.duration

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
#: How the core names the components of the pairs ``e`` and ``w``: ``e.x``, ``e.z``.
PAIR_COMPONENTS: tuple[str, ...] = tuple(_core.PAIR_COMPONENTS)

_IMPLEMENT_KEYS = ("preset", *IMPLEMENT_PARAMETERS, *IMPLEMENT_ALIASES)
_CAMPAIGN_KEYS = (
    "speed",
    "speed_kmh",
    "duration",
    "runs",
    "seed",
    "model",
    "dt",
    "tolerance",
    "control",
    "step_error",
    "shard_size",
    "checkpoint",
)
_CAMPAIGN_SECTIONS = ("implement", "carrier", "field", "campaign")


# ---------------------------------------------------------------- reading a file


class Document:
    """A TOML file as read: its data, where it is, and the line of each key.

    ``error(err, key)`` is ``err`` located at ``key`` (a full key such as
    ``"implement.rollers[1].k"``) in this file."""

    def __init__(self, data: dict[str, Any], text: str, path: str, base_dir: Path):
        self.data = data
        self.path = path
        self.base_dir = base_dir
        self._lines = _key_lines(text)

    def line(self, key: str | None) -> int | None:
        """The line where ``key`` (or, failing that, its nearest enclosing key or table)
        is written; ``None`` when none of them is."""
        while key:
            for candidate in _spellings(key):
                if candidate in self._lines:
                    return self._lines[candidate]
            key = _parent(key)
        return None

    def error(self, err: E, key: str) -> E:
        """``err`` with this file, the line of ``key`` and ``key`` as its parameter."""
        return located(err, self.path, self.line(key), key=key)

    def invalid(self, key: str, value: Any, fix: str) -> ParameterError:
        return located(invalid(key, value, fix), self.path, self.line(key), key=key)

    def unknown(self, key: str, known: Any) -> ParameterError:
        return located(unknown(key, known), self.path, self.line(key), key=key)

    def missing(self, key: str, hint: str) -> ParameterError:
        return located(missing(key, hint), self.path, self.line(key), key=key)


def read_document(path: str | os.PathLike[str]) -> Document:
    """Reads a TOML file. An unreadable, binary, non-UTF-8, malformed or too deeply
    nested file is a :class:`tillvib.ParameterError` whose ``path`` is the file."""

    file = Path(file_path("path", path))
    if not os.path.lexists(file):
        raise file_error(file, None, "no such file", "check the path")
    try:
        raw = read_regular("path", file, "a TOML file")
    except ParameterError as err:
        raise file_error(
            file, None, f"cannot read the file ({err.fix})", "check the path"
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw.count(b"\n", 0, err.start) + 1
        raise file_error(
            file,
            line,
            f"not a UTF-8 text file (byte {err.start} is {raw[err.start]:#04x})",
            "a TOML file is UTF-8 text; is this the right file?",
        ) from None
    return parse_document(text, str(file), file.parent)


def file_error(
    path: str | os.PathLike[str], line: int | None, problem: str, fix: str
) -> ParameterError:
    """The error of a file as a whole (unreadable, not TOML): ``parameter`` is ``None``,
    since no key is at fault."""
    err = ParameterError(f"{problem}: {fix}")
    err.fix = fix
    return located(err, path, line)


def parse_document(
    text: str, source: str = "<string>", base_dir: str | os.PathLike[str] = "."
) -> Document:
    """Parses TOML text; ``source`` names it in errors (their ``path``)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        line = getattr(err, "lineno", None) or _decode_error_line(str(err))
        raise file_error(source, line, f"not valid TOML ({err})", "see toml.io") from None
    except RecursionError:
        raise too_deep(source) from None
    return Document(data, text, source, Path(base_dir))


def _decode_error_line(message: str) -> int | None:
    # tomllib (before Python 3.14) and tomli < 2.1 give the position only in the text
    m = re.search(r"line (\d+)", message)
    return int(m.group(1)) if m else None


def _key_lines(text: str) -> dict[str, int]:
    """Line numbers of tables and ``key = …`` lines, as full keys (``"implement.m"``;
    array tables get an index, ``"implement.rollers[1].k"``; a quoted dotted key stays
    one key, ``"implement.rollers.0.k"``). tomllib gives positions only for syntax
    errors, so this light scan finds the line of a key whose value is wrong."""
    lines: dict[str, int] = {}
    table = ""
    counts: dict[str, int] = {}
    header = re.compile(r"^\s*(\[\[?)\s*(.+?)\s*\]\]?\s*(#.*)?$")
    part = r"(?:[A-Za-z0-9_\-]+|\"[^\"]*\"|'[^']*')"  # a bare or quoted key
    assign = re.compile(rf"^\s*({part}(?:\s*\.\s*{part})*)\s*=")
    for number, line in enumerate(text.splitlines(), start=1):
        m = header.match(line)
        if m and not assign.match(line):
            name = _plain_key(m.group(2))
            if m.group(1) == "[[":
                index = counts.get(name, -1) + 1
                counts[name] = index
                table = f"{name}[{index}]"
            else:
                table = name
            lines.setdefault(table, number)
            continue
        m = assign.match(line)
        if m:
            key = _plain_key(m.group(1))
            lines.setdefault(f"{table}.{key}" if table else key, number)
    return lines


def _plain_key(written: str) -> str:
    """A TOML key as one string: quotes and the spaces around dots removed."""
    parts = re.findall(r"\"([^\"]*)\"|'([^']*)'|([^.\s\"']+)", written)
    return ".".join(next(p for p in groups if p) if any(groups) else "" for groups in parts)


def _spellings(key: str) -> list[str]:
    """The ways a full key may be written in a file: ``implement.rollers[1].k`` in a
    ``[[implement.rollers]]`` table or as the dotted path ``"rollers.1.k"``;
    ``implement.e.x`` (as the core names a component) as ``"e.0"``."""
    out = [key]
    dotted = canonical_path(key)
    for i, name in enumerate(PAIR_COMPONENTS):  # a component by name, as a file's index
        dotted = re.sub(rf"^(implement\.[ew])\.{name}$", rf"\g<1>.{i}", dotted)
    if dotted != key:
        out.append(dotted)
    indexed = indexed_path(key)
    if indexed != key:
        out.append(indexed)
    out.append(f"{key}[0]")  # an array of tables: where its first table starts
    return out


def _parent(key: str) -> str:
    if key.endswith("]"):
        return key[: key.rindex("[")]
    return key.rsplit(".", 1)[0] if "." in key else ""


# ---------------------------------------------------------------- the implement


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


# ---------------------------------------------------------------- the field


def field_from_table(doc: Document, table: Any, *, key: str = "field") -> Any:
    """The :class:`tillvib.Field` a ``[field]`` table describes (``None``: ISO 8608
    class C), through :func:`tillvib.field.as_field` — the one meaning of a field
    spec; ``measured`` files are relative to the document's directory."""

    if table is None:
        return as_field(DEFAULT_CLASS)
    if not isinstance(table, Mapping):
        raise doc.invalid(
            key, table, "must be a table with class (A-H), gd0 (m^3) or measured (a CSV file)"
        )
    try:
        return as_field(dict(table), parameter=key, base_dir=doc.base_dir)
    except TillvibError as err:
        named = getattr(err, "parameter", None)
        if named is None or named == key or named.startswith(f"{key}."):
            full = named or key
        else:  # the core names the field's own parameter: `band`, `class`, `gd0`
            full = f"{key}.{named}"
        raise doc.error(err, full) from None
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or "not a UTF-8 text file"
        raise doc.invalid(
            f"{key}.measured",
            table.get("measured"),
            f"cannot read the survey ({reason}); the path is relative to {doc.base_dir}",
        ) from None


def check_sections(doc: Document, allowed: tuple[str, ...], what: str) -> None:
    """Every top-level key of the document is one of ``allowed`` tables."""
    for name, value in doc.data.items():
        if name not in allowed:
            raise doc.unknown(name, [f"[{s}]" for s in allowed])
        if not isinstance(value, Mapping):
            raise doc.invalid(name, value, f"must be a table [{name}] in a {what}")


# ---------------------------------------------------------------- campaign files


@dataclass(frozen=True, eq=False)
class Campaign(_Campaign):
    """A campaign file's :class:`tillvib.Campaign`, with where it runs its shards
    (``shard_size``, ``checkpoint``) and the file it was read from (``source``): none of
    them decides a number, and none is part of its hash."""

    speed: float = DEFAULT_SPEED_KMH / 3.6
    shard_size: int | None = None
    checkpoint: Path | None = None
    source: str = dataclass_field(default="<built-in default campaign>")

    def run(self, executor: Any = None, progress: bool = True, **overrides: Any) -> Any:
        """Run the campaign (``overrides``: any :func:`tillvib.monte_carlo` argument)."""

        where = {k: overrides.pop(k, getattr(self, k)) for k in ("shard_size", "checkpoint")}
        campaign = self.replace(**overrides) if overrides else self
        return monte_carlo(campaign, executor=executor, progress=progress, **where)


def default_campaign() -> Campaign:
    """The built-in campaign of ``tillvib run``: the row-unit preset over ISO 8608
    class C at 12 km/h, 1000 runs of 30 s, nonlinear model."""
    return Campaign(
        implement=Implement.preset(DEFAULT_PRESET),
        field=Field.iso8608(DEFAULT_CLASS),
    )


def number(doc: Document, key: str, v: Any, *, positive: bool = False) -> float:
    """A finite number (``positive``: > 0) at ``key``, or a located error."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise doc.invalid(key, v, "must be a number")
    x = float(v)
    if not math.isfinite(x):
        raise doc.invalid(key, v, "must be finite")
    if positive and x <= 0:
        raise doc.invalid(key, v, "must be > 0")
    return x


def integer(doc: Document, key: str, v: Any, minimum: int) -> int:
    """An integer >= ``minimum`` at ``key``, or a located error."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise doc.invalid(key, v, f"must be an integer >= {minimum}")
    if v < minimum:
        raise doc.invalid(key, v, f"must be >= {minimum}")
    return v


def string(doc: Document, key: str, v: Any, choices: tuple[str, ...] | None = None) -> str:
    """A string (one of ``choices``) at ``key``, or a located error."""
    if not isinstance(v, str):
        raise doc.invalid(key, v, "must be a string")
    if choices is not None and v not in choices:
        raise doc.invalid(key, v, f"must be one of {', '.join(map(repr, choices))}")
    return v


def speed(doc: Document, table: Mapping[str, Any], section: str) -> float | None:
    """The travel speed, m/s, of ``speed`` (m/s) or ``speed_kmh`` in ``table``."""
    if "speed" in table and "speed_kmh" in table:
        raise doc.invalid(
            f"{section}.speed_kmh", table["speed_kmh"], "give speed (m/s) or speed_kmh, not both"
        )
    if "speed_kmh" in table:
        return number(doc, f"{section}.speed_kmh", table["speed_kmh"], positive=True) / 3.6
    if "speed" in table:
        return number(doc, f"{section}.speed", table["speed"], positive=True)
    return None


def _campaign(doc: Document, section: Mapping[str, Any]) -> dict[str, Any]:
    """The settings of a ``[campaign]`` table, each checked where it is written."""
    for key in section:
        if key not in _CAMPAIGN_KEYS:
            raise doc.unknown(f"campaign.{key}", _CAMPAIGN_KEYS)
    out: dict[str, Any] = {}
    v = speed(doc, section, "campaign")
    if v is not None:
        out["speed"] = v
    for key, value in section.items():
        full = f"campaign.{key}"
        if key == "duration":
            out[key] = number(doc, full, value, positive=True)
        elif key in ("runs", "shard_size"):
            out[key] = integer(doc, full, value, 1)
        elif key == "seed":
            out[key] = integer(doc, full, value, 0)
        elif key == "model":
            out[key] = string(doc, full, value, MODELS)
        elif key in ("dt", "tolerance"):
            out[key] = number(doc, full, value, positive=True)
        elif key in ("control", "step_error"):
            if not isinstance(value, bool):
                raise doc.invalid(full, value, "must be true or false")
            out[key] = value
        elif key == "checkpoint":
            text = string(doc, full, value)
            if not text.strip():
                raise doc.invalid(
                    full, value, "give a directory path (created if missing), or leave it out"
                )
            p = Path(text)
            out[key] = p if p.is_absolute() else doc.base_dir / p
    return out


def too_deep(source: str) -> ParameterError:
    """The error of a document whose values nest deeper than Python can walk."""
    return file_error(
        source, None, "its arrays or tables nest too deeply", "a tillvib file nests a few levels"
    )


def campaign_from_document(doc: Document) -> Campaign:
    """The :class:`Campaign` of a read campaign file."""
    try:
        check_sections(doc, _CAMPAIGN_SECTIONS, "campaign file")
        implement = implement_from_table(
            doc, doc.data.get("implement"), carrier=doc.data.get("carrier")
        )
        field = field_from_table(doc, doc.data.get("field"))
        settings = _campaign(doc, doc.data["campaign"]) if "campaign" in doc.data else {}
        try:
            out = Campaign(implement=implement, field=field, source=doc.path, **settings)
        except TillvibError as err:  # a value only the core can judge (the speed's range)
            raise doc.error(err, f"campaign.{getattr(err, 'parameter', None) or 'speed'}") from None
    except RecursionError:
        raise too_deep(doc.path) from None
    return out


def parse_campaign(
    text: str, source: str = "<string>", base_dir: str | os.PathLike[str] = "."
) -> Campaign:
    """A :class:`Campaign` from TOML text (``source`` names it in errors; relative paths
    in it are taken from ``base_dir``)."""
    return campaign_from_document(parse_document(text, source, base_dir))


def load_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Read a campaign file (see the module's documentation for its layout)."""
    return campaign_from_document(read_document(path))
