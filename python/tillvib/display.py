"""Rich display in notebooks: the HTML tables that Jupyter shows for tillvib's results.

Each ``*_html`` function renders one result type as a compact HTML table, its figures
to six significant digits beside their units. The units are read from where they are
defined, never restated here: the engine statistics' from ``_core.STATISTICS``, the
implement parameters' from ``_core.IMPLEMENT_PARAMETER_UNITS`` and
``_core.ROLLER_PARAMETER_UNITS`` (docs/model.md §2.6), the design metrics' from
:data:`tillvib.design.metrics.METRICS`, the campaign settings' from
:data:`tillvib.campaign.CAMPAIGN_UNITS` (a campaign result's ``setting_units``), and
each core result class's from its
``UNITS`` class attribute (:class:`tillvib.implement.Equilibrium`, :class:`tillvib.implement.Mode`,
:class:`tillvib.paper.CharacteristicPoints`).

The results' ``_repr_html_`` call these functions (the core's frozen classes from
Rust), so this module is presentation only: it computes nothing. Every text that goes
into the HTML, a number or a name, passes through :func:`html.escape`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from html import escape
from typing import Any

import numpy as np

from tillvib import _core
from tillvib import campaign_stats as cs
from tillvib._core import TillvibError
from tillvib.checkpoint import parameter_hash
from tillvib.step_check import LABELS
from tillvib.summary import FigureSummary

__all__ = [
    "MAX_ROWS",
    "Table",
    "characteristic_point_html",
    "characteristic_points_html",
    "equilibrium_html",
    "implement_html",
    "mode_html",
    "modes_html",
    "monte_carlo_html",
    "number",
    "sweep_html",
    "tables_html",
]

#: Rows of a long table shown: the first and last MAX_ROWS // 2, with a gap between.
MAX_ROWS = 20
_ROLLERS = ("front", "rear")
_STYLE = "border-collapse:collapse;font-variant-numeric:tabular-nums;text-align:right"


# ---------------------------------------------------------------- cells and tables


def number(value: Any) -> str:
    """A figure as the tables show it: six significant digits (``f"{x:.6g}"``), NaN and
    ±inf by name, booleans as yes/no, complex numbers as ``a + bj``."""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (complex, np.complexfloating)):
        z = complex(value)
        sign = "+" if z.imag >= 0 or math.isnan(z.imag) else "−"
        return f"{number(z.real)} {sign} {number(abs(z.imag))}j"
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "inf" if x > 0 else "−inf"
        return f"{x:.6g}"
    if value is None:
        return "—"
    return str(value)


def _cell(tag: str, text: Any, title: str | None = None, left: bool = False) -> str:
    style = ' style="text-align:left"' if left else ""
    attr = f' title="{escape(title)}"' if title else ""
    return f"<{tag}{style}{attr}>{escape(number(text))}</{tag}>"


def _heading(name: str, unit: str = "") -> str:
    """A column heading: the name, and the unit in brackets where there is one."""
    return f"{name} [{unit}]" if unit else name


def _table(
    caption: str,
    header: Sequence[str],
    rows: Iterable[Sequence[Any]],
    titles: Sequence[str | None] | None = None,
) -> str:
    """One table: the first column (names) and a ``unit`` column left-aligned, the
    figures right-aligned. ``titles``: a tooltip per row (a statistic's description)."""
    left = [j == 0 or h == "unit" for j, h in enumerate(header)]
    head = "".join(_cell("th", h, left=left[j]) for j, h in enumerate(header))
    body = []
    for i, row in enumerate(rows):
        title = titles[i] if titles is not None else None
        cells = "".join(
            _cell("td", v, title if j == 0 else None, left[j]) for j, v in enumerate(row)
        )
        body.append(f"<tr>{cells}</tr>")
    return (
        f'<table class="tillvib" style="{_STYLE}">'
        f'<caption style="text-align:left;font-weight:bold">{escape(caption)}</caption>'
        f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
    )


@dataclass(frozen=True)
class Table:
    """One table of a result's HTML (:meth:`tillvib.results.Result.html_tables`): a
    caption, the column headings, the rows (a long table shortened to :data:`MAX_ROWS`
    unless ``titles``, a tooltip per row, are given: those tables are shown whole)."""

    caption: str
    header: Sequence[str]
    rows: Sequence[Sequence[Any]]
    titles: Sequence[str | None] | None = None


def tables_html(tables: Iterable[Table]) -> str:
    """A result's tables as the one HTML block a notebook shows."""
    return _block(
        *(
            _table(t.caption, t.header, t.rows, t.titles)
            if t.titles is not None
            else _table(t.caption, t.header, _shorten([list(r) for r in t.rows]))
            for t in tables
        )
    )


def _note(text: str) -> str:
    return f'<p style="margin:0.2em 0">{escape(text)}</p>'


def _block(*parts: str) -> str:
    return f'<div class="tillvib">{"".join(parts)}</div>'


def _units(cls: Any) -> dict[str, str]:
    return dict(getattr(cls, "UNITS", ()))


def _shorten(rows: list[list[Any]], limit: int = MAX_ROWS) -> list[list[Any]]:
    """The first and last ``limit // 2`` rows of a long table, with a row of … between."""
    if len(rows) <= limit:
        return rows
    half = limit // 2
    gap = ["…"] * len(rows[0])
    return [*rows[:half], gap, *rows[-half:]]


# ---------------------------------------------------------------- the mechanism


def implement_html(implement: Any) -> str:
    """The implement's parameters (docs/model.md §2.6 names with units), its rollers side
    by side, and its flat-soil equilibrium and modes (or why there are none)."""

    params = implement.to_dict()
    units = _core.IMPLEMENT_PARAMETER_UNITS
    rows: list[list[Any]] = []
    for name, value in params.items():
        if name in ("rollers", "carrier"):
            continue
        if isinstance(value, Mapping):  # an optional table such as soil_force
            table_units = getattr(_core, f"{name.upper()}_PARAMETER_UNITS", {})
            for key, v in value.items():
                rows.append([f"{name}.{key}", v, table_units.get(key, "")])
        elif isinstance(value, (list, tuple)):
            for component, v in zip(_core.PAIR_COMPONENTS, value, strict=False):
                rows.append([f"{name}.{component}", v, units.get(name, "")])
        else:
            rows.append([name, value, units.get(name, "")])
    rollers = params.get("rollers", [])
    roller_rows = [
        [key, *(r.get(key) for r in rollers), _core.ROLLER_PARAMETER_UNITS.get(key, "")]
        for key in _core.ROLLER_PARAMETERS
    ]
    parts = [
        _table(f"Implement ({params.get('hitch')} hitch)", ["parameter", "value", "unit"], rows),
        _table("rollers", ["parameter", *_ROLLERS[: len(rollers)], "unit"], roller_rows),
    ]
    carrier = params.get("carrier")
    if carrier:  # docs/model.md §2.11
        carrier_units = _core.CARRIER_PARAMETER_UNITS
        carrier_rows = [[k, v, carrier_units.get(k, "")] for k, v in carrier.items()]
        parts.append(_table("carrier", ["parameter", "value", "unit"], carrier_rows))
    if getattr(implement, "soil_force", None) is not None and implement.speed is None:
        parts.append(
            _note(
                "equilibrium and modes follow the travel speed (soil_force): "
                "display implement.at_speed(v) to see them"
            )
        )
        return _block(*parts)
    try:
        parts.append(equilibrium_html(implement.equilibrium()))
        parts.append(modes_html(implement.modes()))
        if carrier:
            parts.append(modes_html(implement.carrier_modes(), "Carrier modes"))
    except TillvibError as err:  # a display never fails on an implement without equilibrium
        parts.append(_note(f"no equilibrium: {type(err).__name__}: {err}"))
    return _block(*parts)


def equilibrium_html(equilibrium: Any) -> str:
    """q*, the roller loads and penetrations, contact, h_W*, the residual and warnings."""
    units = _units(type(equilibrium))
    rows: list[list[Any]] = []
    for j, q in enumerate(np.asarray(equilibrium.q)):
        rows.append([f"q[{j}]", q, units.get("q", "")])
    for name in ("roller_load", "penetration"):
        for roller, v in zip(_ROLLERS, np.asarray(getattr(equilibrium, name)), strict=True):
            rows.append([f"{name} ({roller})", v, units.get(name, "")])
    for roller, touching in zip(_ROLLERS, equilibrium.in_contact, strict=True):
        rows.append([f"in_contact ({roller})", bool(touching), ""])
    for name in ("working_depth", "residual"):
        rows.append([name, getattr(equilibrium, name), units.get(name, "")])
    notes = [_note(f"warning: {w}") for w in equilibrium.warnings]
    return _block(_table("Equilibrium", ["figure", "value", "unit"], rows), *notes)


_MODE_FIGURES = ("natural_frequency", "damping_ratio", "damped_frequency", "eigenvalue")


def mode_html(mode: Any) -> str:
    """One mode: f_n, ζ, f_d, λ, whether it is overdamped, and its shape in q."""
    units = _units(type(mode))
    rows: list[list[Any]] = [[n, getattr(mode, n), units.get(n, "")] for n in _MODE_FIGURES]
    rows.append(["overdamped", bool(mode.overdamped), ""])
    for j, s in enumerate(np.asarray(mode.shape)):
        rows.append([f"shape[{j}]", complex(s), ""])
    return _table("Mode", ["figure", "value", "unit"], rows)


def modes_html(modes: Sequence[Any], caption: str = "Modes") -> str:
    """The modes of a linear model, slowest first: one row each."""
    units = _units(type(modes[0])) if len(modes) else {}
    header = ["mode", *(_heading(n, units.get(n, "")) for n in _MODE_FIGURES), "overdamped"]
    rows = [
        [i + 1, *(getattr(m, n) for n in _MODE_FIGURES), bool(m.overdamped)]
        for i, m in enumerate(modes)
    ]
    return _table(caption, header, rows)


# ---------------------------------------------------------------- the paper


_POINT_FIGURES = ("time", "phi", "delta_z", "height")


def characteristic_point_html(point: Any) -> str:
    """One characteristic point: T, φ, Δz and H with their units."""
    units = _units(type(point))
    rows = [[n, getattr(point, n), units.get(n, "")] for n in _POINT_FIGURES]
    return _table("Characteristic point", ["figure", "value", "unit"], rows)


def characteristic_points_html(points: Any) -> str:
    """The regime of the paper's (6), φ∞, n, k, ω_d, and the points A and B."""
    units = _units(type(points))
    rows: list[list[Any]] = [["regime", points.regime, ""]]
    for n in ("phi_inf", "n", "k", "damped_frequency"):
        rows.append([n, getattr(points, n), units.get(n, "")])
    parts = [_table("Characteristic points", ["figure", "value", "unit"], rows)]
    found = [(name, p) for name, p in (("A", points.A), ("B", points.B)) if p is not None]
    if found:
        point_units = _units(type(found[0][1]))
        header = ["point", *(_heading(n, point_units.get(n, "")) for n in _POINT_FIGURES)]
        parts.append(
            _table(
                "points A and B",
                header,
                [[name, *(getattr(p, n) for n in _POINT_FIGURES)] for name, p in found],
            )
        )
    parts.append(_note(points.statement))
    return _block(*parts)


# ---------------------------------------------------------------- campaigns


def monte_carlo_html(result: Any) -> str:
    """A campaign: its settings and provenance, the pooled figures with 95 % intervals,
    and every per-run statistic (mean with its interval, std, min, max over runs)."""
    return tables_html(monte_carlo_tables(result))


def monte_carlo_tables(result: Any) -> list[Table]:
    """The tables of :func:`monte_carlo_html`."""

    stats = {s.name: s for s in _core.STATISTICS}
    c = result.campaign
    units = result.setting_units
    settings: list[list[Any]] = [
        ["runs", result.runs, ""],
        ["seed", result.seed, ""],
        ["model", result.model, ""],
        ["method", c.get("method"), ""],
        ["speed", result.speed, units["speed"]],
        ["duration", result.duration, units["duration"]],
        ["dt", result.dt, units["dt"]],
        ["warmup", result.warmup, units["warmup"]],
        ["tolerance", result.tolerance, units["tolerance"]],
        ["field", repr(result.field), ""],
        ["implement", repr(result.implement), ""],
        ["implement sha256", parameter_hash(result.implement.to_dict())[:16] + "…", ""],
        ["tillvib", result.version, ""],
    ]
    t = result.table
    rms = cs.rms_interval(t["rms_depth_deviation"])
    runs_exceeding = cs.share_interval(
        int(np.count_nonzero(t["max_abs_depth_deviation"] > result.tolerance)), result.runs
    )
    exceed = cs.fraction_with_bound(t["exceedance_fraction"], runs_exceeding)
    pooled = [
        [
            "pooled rms_depth_deviation",
            rms.estimate,
            rms.low,
            rms.high,
            stats["rms_depth_deviation"].unit,
        ],
        [
            f"P(|Δh| > {number(result.tolerance)} {units['tolerance']})",
            exceed.estimate,
            exceed.low,
            exceed.high,
            stats["exceedance_fraction"].unit,
        ],
    ]
    rows: list[list[Any]] = []
    titles: list[str | None] = []
    for name, s in stats.items():
        column = np.asarray(t[name])
        for label, values in (
            [(f"{name} ({r})", column[:, j]) for j, r in enumerate(_ROLLERS)]
            if s.per_roller
            else [(name, column)]
        ):
            f = FigureSummary.of(name, values)
            m = f.mean
            rows.append([label, m.estimate, m.low, m.high, f.std, f.min, f.max, f.unit])
            titles.append(s.description)
    return [
        Table("Monte-Carlo campaign", ["setting", "value", "unit"], settings),
        Table(
            f"pooled over runs ({cs.INTERVAL_NAME.split(' of ')[0]})",
            ["figure", "estimate", "low", "high", "unit"],
            pooled,
        ),
        Table(
            "per-run statistics over runs",
            ["statistic", "mean", "low", "high", "std", "min", "max", "unit"],
            rows,
            titles,
        ),
        _step_error_table(result),
    ]


def _step_error_table(result: Any) -> Table:
    """The step error of the headline figures (:mod:`tillvib.step_check`), or why not."""
    half = getattr(result, "half_step", None)
    if half is None:
        reason = getattr(result, "step_error_reason", "not computed")
        return Table(f"step error: not checked ({reason})", ["figure"], [])
    se = result.summary().step_error
    rows = [
        [
            LABELS.get(name, name),
            f.bias,
            f.low,
            f.high,
            f.share,
            f.order,
            "" if f.step is None else f.step,
            f.unit,
        ]
        for name, f in se.figures.items()
    ]
    caption = (
        f"step error at dt = {number(se.dt)} s (against dt/2 on the first {se.runs} runs, "
        f"{se.order_source} order; {number(100 * se.cost)} % of the wall time)"
    )
    if se.warnings:
        caption += ": " + "; ".join(se.warnings)
    return Table(
        caption,
        ["figure", "bias", "low", "high", "of half-width", "order", "step that would do", "unit"],
        rows,
    )


def sweep_html(table: Any) -> str:
    """A sweep: one row per grid point (the first and last :data:`MAX_ROWS` // 2 of a
    long one), each column headed by its name and unit."""
    return tables_html(sweep_tables(table))


def sweep_tables(table: Any) -> list[Table]:
    """The table of :func:`sweep_html`."""
    names = list(table.keys())
    units = table.units()
    header = [_heading(n, units.get(n, "")) for n in names]
    rows = [[table[n][i] for n in names] for i in range(len(table))]
    valid = int(np.count_nonzero(table["valid"]))
    caption = (
        f"Sweep over {', '.join(table.params)}: {len(table)} points, {valid} valid "
        f"(method {table.method})"
    )
    return [Table(caption, header, rows)]
