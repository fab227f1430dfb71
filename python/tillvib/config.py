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

import os
from collections.abc import Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

from tillvib.campaign import MODELS
from tillvib.campaign import Campaign as _Campaign
from tillvib.document import (
    Document,
    check_sections,
    integer,
    number,
    parse_document,
    read_document,
    string,
    too_deep,
)
from tillvib.errors import TillvibError
from tillvib.field import Field, as_field
from tillvib.implement import (
    DEFAULT_PRESET,
    Implement,
    carrier_from_table,
    implement_from_table,
)
from tillvib.montecarlo import monte_carlo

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

DEFAULT_CLASS = "C"
DEFAULT_SPEED_KMH = 12.0
DEFAULT_RUNS = _Campaign.runs
DEFAULT_DURATION = _Campaign.duration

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
        if key not in ("speed", "speed_kmh"):
            out[key] = setting(doc, f"campaign.{key}", key, value)
    return out


def setting(doc: Document, full: str, key: str, value: Any) -> Any:
    """One campaign setting ``key`` as a file writes it at ``full`` (``campaign.runs``,
    ``sweep.seed``), checked there: the one reading of a setting in every file."""
    if key in ("runs", "shard_size"):
        return integer(doc, full, value, 1)
    if key == "seed":
        return integer(doc, full, value, 0)
    if key == "model":
        return string(doc, full, value, MODELS)
    if key in ("control", "step_error"):
        if not isinstance(value, bool):
            raise doc.invalid(full, value, "must be true or false")
        return value
    if key == "checkpoint":
        text = string(doc, full, value)
        if not text.strip():
            raise doc.invalid(
                full, value, "give a directory path (created if missing), or leave it out"
            )
        p = Path(text)
        return p if p.is_absolute() else doc.base_dir / p
    return number(doc, full, value, positive=True)  # duration, dt, tolerance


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
