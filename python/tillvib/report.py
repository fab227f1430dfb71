"""The report of a campaign: readable text for a terminal, ``report.json`` and
``report.png`` for files (what ``tillvib run`` and ``tillvib montecarlo`` write).

It gathers the implement's static equilibrium and modes (docs/model.md §2.4), the campaign's
statistics with confidence intervals (§2.7, :meth:`MonteCarloResult.summary`), the
analytic linear σ for comparison, and the wall time and throughput.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import step_check
from tillvib._core import TillvibError, __version__
from tillvib.files import atomic_write, write_error


def _get(obj: Any, name: str, default: Any = None) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _plain(value: Any) -> Any:
    """JSON-ready: numpy arrays to lists, non-finite floats to None."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def equilibrium_section(implement: Any) -> dict[str, Any]:
    """The flat-soil static equilibrium (q*, roller loads, penetrations, contact, h_W*)."""
    try:
        eq = implement.equilibrium()
    except TillvibError as err:  # a report still shows the campaign if this fails
        return {"error": str(err)}
    return {
        key: _plain(_get(eq, key))
        for key in ("q", "roller_load", "penetration", "in_contact", "working_depth", "warnings")
    }


def modes_section(implement: Any, carrier: bool = False) -> list[dict[str, Any]] | dict[str, str]:
    """Natural frequency, damping ratio and damped frequency of each mode (of the carrying
    vehicle with ``carrier``, docs/model.md §2.11)."""
    try:
        modes = implement.carrier_modes() if carrier else implement.modes()
    except TillvibError as err:
        return {"error": str(err)}
    rows: list[dict[str, Any]] = []
    if isinstance(modes, Mapping) or hasattr(modes, "natural_frequency"):
        fn = np.atleast_1d(np.asarray(_get(modes, "natural_frequency")))
        zeta = np.atleast_1d(np.asarray(_get(modes, "damping_ratio")))
        fd = _get(modes, "damped_frequency")
        fd = np.atleast_1d(np.asarray(fd)) if fd is not None else [None] * fn.size
        for a, b, c in zip(fn, zeta, fd, strict=False):
            rows.append(
                {
                    "natural_frequency": _plain(a),
                    "damping_ratio": _plain(b),
                    "damped_frequency": _plain(c),
                }
            )
        return rows
    for mode in modes:
        rows.append(
            {
                "natural_frequency": _plain(
                    _get(mode, "natural_frequency", _get(mode, "frequency"))
                ),
                "damping_ratio": _plain(_get(mode, "damping_ratio")),
                "damped_frequency": _plain(_get(mode, "damped_frequency")),
                "overdamped": _plain(_get(mode, "overdamped", False)),
            }
        )
    return rows


def model_limits_section(result: Any, equilibrium: Mapping[str, Any]) -> dict[str, Any]:
    """The model's limit a campaign's runs can reach unchecked (docs/model.md §4.7): the
    working body leaving the soil for a moment while its soil force still acts. A run
    whose largest |Δh| reaches the set working depth h_W* may have lifted the tool out
    of the soil (its per-run maximum shows it; its sign is not kept, so this counts the
    runs that *may* have): ``runs_out_of_soil`` of ``runs``, with ``warning`` text when
    any did."""
    depth = equilibrium.get("working_depth")
    table = getattr(result, "table", None) or {}
    maxima = table.get("max_abs_depth_deviation")
    if depth is None or maxima is None:
        return {"runs_out_of_soil": None, "runs": None, "working_depth": depth}
    maxima = np.asarray(maxima, dtype=float)
    n = int(np.sum(maxima >= float(depth)))
    out: dict[str, Any] = {
        "runs_out_of_soil": n,
        "runs": int(maxima.size),
        "working_depth": float(depth),
        "largest_abs_depth_deviation": float(np.nanmax(maxima)) if maxima.size else None,
    }
    if n:
        out["warning"] = (
            f"in {n} of {maxima.size} runs |Δh| reached the working depth h_W* = "
            f"{1e3 * float(depth):.1f} mm (largest {1e3 * out['largest_abs_depth_deviation']:.1f}"
            " mm): the tool may have left the soil, where the model still applies its soil "
            "force (docs/model.md §4.7, a model limit); check those runs (MonteCarloResult.row)"
        )
    return out


def build_report(result: Any, source: str = "") -> dict[str, Any]:
    """Everything ``report.json`` holds (JSON-ready)."""
    summary = result.summary()
    report: dict[str, Any] = _plain(
        {
            "tillvib_version": __version__,
            "source": source,
            "parameters": result.parameters,
            "equilibrium": equilibrium_section(result.implement),
            "modes": modes_section(result.implement),
            "statistics": summary.to_dict(),
        }
    )
    report["model_limits"] = _plain(model_limits_section(result, report["equilibrium"]))
    if getattr(result.implement, "carrier", None) is not None:
        report["carrier"] = _plain(
            {
                "parameters": result.implement.carrier,
                "modes": modes_section(result.implement, carrier=True),
            }
        )
    return report


def _mm(x: Any) -> str:
    return "n/a" if x is None else f"{x * 1e3:.3f} mm"


#: Most decimals a figure is printed with.
_MAX_DECIMALS = 12


def _decimals(low: Any, high: Any, scale: float, least: int) -> int:
    """Decimals that resolve an interval: two significant digits of its half-width (so
    that no interval that has width prints as a point), at least ``least``."""
    if low is None or high is None:
        return least
    half = 0.5 * (float(high) - float(low)) * scale
    if not (math.isfinite(half) and half > 0):
        return least
    return int(min(_MAX_DECIMALS, max(least, math.ceil(-math.log10(half)) + 1)))


def _span(est: Any, low: Any, high: Any, scale: float, unit: str, least: int) -> str:
    """``est unit  [low unit, high unit]`` with as many decimals as the interval needs."""
    d = _decimals(low, high, scale, least)

    def f(x: Any) -> str:
        return "n/a" if x is None else f"{float(x) * scale:.{d}f} {unit}"

    return f"{f(est)}  [{f(low)}, {f(high)}]"


def _ci_mm(d: Mapping[str, Any], lo: str = "ci_low", hi: str = "ci_high", est: str = "mean") -> str:
    return _span(d[est], d[lo], d[hi], 1e3, "mm", 3)


def _pct(d: Mapping[str, Any]) -> str:
    # three significant digits of the largest figure shown, more if the interval needs them
    shown = [abs(float(x)) for x in (d["estimate"], d["high"]) if x is not None]
    top = max((x for x in shown if math.isfinite(x)), default=0.0)
    least = 2 if not top > 0 else max(0, 2 - math.floor(math.log10(100 * top)))
    return _span(d["estimate"], d["low"], d["high"], 100.0, "%", least)


def _factor(x: Any) -> str:
    return "n/a" if x is None else f"{x:.3g}"


def _control_lines(cv: Mapping[str, Any] | None, tolerance: float) -> list[str]:
    """The control-variate estimates beside the plain ones, each labelled."""
    if not cv:
        return []
    if not cv.get("enabled"):
        return ["", f"Control variates: off ({cv.get('reason', 'not computed')})"]
    lines = ["", f"Control variates ({cv['estimator']})"]
    if not cv["expectations"].get("bounds_known"):
        lines.append(
            "  the controls' expectations have no error bound: these intervals take them as exact"
        )
    r = cv["rms_depth_deviation"]
    lines.append(
        f"  RMS depth deviation:  control variate {_ci_mm(r, 'low', 'high', 'estimate')}"
        f"   plain {_ci_mm(r['plain'], 'low', 'high', 'estimate')}"
        f"   variance reduction x{_factor(r['variance_reduction'])}"
    )

    def fraction(label: str, d: Mapping[str, Any]) -> str:
        how = {
            "control variate": "control variate",
            # fewer than control_variates.MIN_EVENTS runs saw the event
            "plain (few events)": f"plain, {d.get('events', 0)} runs saw it (small-count interval)",
        }.get(d["method"], "plain (control idle)")
        return (
            f"  {label}  {how} {_pct(d)}   plain {_pct(d['plain'])}"
            f"   variance reduction x{_factor(d['variance_reduction'])}"
        )

    lines.append(fraction(f"P(|Δh| > {tolerance * 1e3:g} mm):", cv["exceedance_fraction"]))
    for roller in ("front", "rear"):
        lines.append(fraction(f"{roller} roller lifted:", cv["liftoff_fraction"][roller]))
    return lines


def _step_error_lines(se: Mapping[str, Any] | None) -> list[str]:
    """The discretisation error of each headline figure (:mod:`tillvib.step_check`) and
    a warning, with a step that would do, where it exceeds a fifth of the half-width."""
    if not se:
        return []
    if not se.get("enabled"):
        return ["", f"Step error: not checked ({se.get('reason', 'not computed')})"]
    cost = se.get("cost")
    lines = [
        "",
        f"Step error (dt = {1e3 * se['dt']:.4g} ms against dt/2 on the first {se['runs']} runs; "
        f"Richardson, the order {se['order']}: the estimate's per figure, the interval's "
        f"any order >= {se['min_order']}"
        + (f"; {100 * cost:.3g} % of the campaign's wall time" if cost is not None else "")
        + ")",
    ]
    for name, f in se["figures"].items():
        scale, unit, least = (1e3, "mm", 4) if f["unit"] == "m" else (100.0, "%", 3)
        label = step_check.LABELS.get(name, name)
        share = f.get("share_of_half_width")
        lines.append(
            f"  {label + ':':29s} bias {_span(f['bias'], f['low'], f['high'], scale, unit, least)}"
            f"  (order {f['order']}; "
            + (f"{share:.2g} of the half-width" if share is not None else "no half-width")
            + ")"
        )
    for w in se.get("warnings") or []:
        lines.append(f"  warning: {w}")
    return lines


def _pct_value(x: Any) -> str:
    return "n/a" if x is None else f"{100 * float(x):.3g} %"


def _linear_gap_line(lin: Mapping[str, Any], model: str) -> str:
    """The campaign's RMS against the linear model: for a linear campaign whether the
    analytic σ lies in its interval (the step and the noise apart); for a nonlinear one
    the paired nonlinear − linear gap over the same surfaces, from the runs' control
    statistics (the linear model stepped beside each run)."""
    rms = {"estimate": lin["monte_carlo_rms"], "low": lin["ci_low"], "high": lin["ci_high"]}
    text = f"  Monte-Carlo RMS {_span(rms['estimate'], rms['low'], rms['high'], 1e3, 'mm', 3)}"
    if model == "linear":
        sigma = lin["analytic_sigma"]
        inside = lin["ci_low"] <= sigma <= lin["ci_high"]
        return text + (
            "; σ lies inside its interval"
            if inside
            else "; σ lies outside its interval: the step dt or the band differs from the "
            "analytic model's (the engine integrates at dt; see the step's error)"
        )
    gap = lin.get("same_surfaces")
    if not gap:
        return text + " (no linear run on the same surfaces: the campaign ran without controls)"
    g = gap["difference"]
    return (
        text
        + "\n  nonlinear − linear on the same surfaces: "
        + _span(g["estimate"], g["low"], g["high"], 1e3, "mm", 4)
        + " (paired over the runs; the linear model's RMS there "
        + _span(gap["a"]["estimate"], gap["a"]["low"], gap["a"]["high"], 1e3, "mm", 3)
        + ")"
    )


def format_report(report: Mapping[str, Any]) -> str:
    """The readable text of a report made by :func:`build_report`."""
    s = report["statistics"]
    c = s["campaign"]
    out: list[str] = []
    add = out.append
    add(
        f"tillvib {report['tillvib_version']} — Monte-Carlo campaign"
        + (f" ({report['source']})" if report.get("source") else "")
    )
    hitch = report["parameters"]["implement"].get("hitch", "?")
    add(
        f"  {c['runs']} runs of {c['duration']:g} s at {c['speed']:.4g} m/s "
        f"({c['speed'] * 3.6:.3g} km/h), {c['model']} model ({c['method']}), "
        f"dt = {s['dt']:.3g} s, warm-up {s['warmup']:.3g} s, seed {c['seed']}, "
        f"{hitch} hitch"
    )
    add("")
    add("Static equilibrium on flat soil")
    eq = report["equilibrium"]
    if "error" in eq:
        add(f"  not available: {eq['error']}")
    else:
        for j, roller in enumerate(("front", "rear")):
            load = eq["roller_load"][j] if eq.get("roller_load") else None
            pen = eq["penetration"][j] if eq.get("penetration") else None
            contact = eq["in_contact"][j] if eq.get("in_contact") else None
            add(
                f"  {roller} roller: load {load:.1f} N, penetration {_mm(pen)}, "
                f"{'in contact' if contact else 'LIFTED'}"
                if load is not None
                else f"  {roller} roller: n/a"
            )
        add(f"  working depth h_W* = {_mm(eq.get('working_depth'))}")
        for w in eq.get("warnings") or []:
            add(f"  warning: {w}")
    limit = (report.get("model_limits") or {}).get("warning")
    if limit:
        add(f"  warning: {limit}")
    add("")
    add("Modes of the linear model")
    modes = report["modes"]
    if isinstance(modes, Mapping):
        add(f"  not available: {modes.get('error')}")
    else:
        for i, m in enumerate(modes, start=1):
            fn, zeta = m.get("natural_frequency"), m.get("damping_ratio")
            if m.get("overdamped"):
                add(f"  mode {i}: overdamped (real eigenvalue), corner {fn:.3f} Hz")
            elif fn is not None and zeta is not None:
                add(f"  mode {i}: f_n = {fn:.3f} Hz, damping ratio {zeta:.3f}")
            else:
                add(f"  mode {i}: {m}")
    carrier = report.get("carrier")
    if carrier:
        add("")
        add("Modes of the carrier (docs/model.md §2.11)")
        for i, m in enumerate(carrier.get("modes") or [], start=1):
            fn, zeta = m.get("natural_frequency"), m.get("damping_ratio")
            if fn is not None and zeta is not None:
                add(f"  mode {i}: f_n = {fn:.3f} Hz, damping ratio {zeta:.3f}")
    add("")
    add(f"Statistics over runs (mean and {s['interval']})")
    d = s["depth_deviation"]
    add(f"  RMS depth deviation, campaign:  {_ci_mm(d['pooled_rms'], 'low', 'high', 'estimate')}")
    add(
        f"  RMS depth deviation per run:    {_ci_mm(d['rms'])}"
        f"   5-95 %: {_mm(d['rms']['quantiles']['q05'])} … {_mm(d['rms']['quantiles']['q95'])}"
    )
    add(f"  mean depth deviation per run:   {_ci_mm(d['mean'])}")
    add(
        f"  max |Δh| per run:               {_ci_mm(d['max_abs'])}"
        f"   95 %: {_mm(d['max_abs']['quantiles']['q95'])}"
    )
    e = s["exceedance"]
    if e["runs_exceeding"]["estimate"] == 0:
        # the pooled fraction is then 0 with the bound of the share of runs: say what
        # was seen instead, and where the probability can be had
        add(
            f"  P(|Δh| > {e['tolerance'] * 1e3:g} mm): no sample exceeded it (largest |Δh| "
            f"{_mm(d['max_abs']['max'])}); fewer than {_pct_value(e['runs_exceeding']['high'])} "
            "of runs would (95 %); `tillvib run --tails N` estimates the probability"
        )
    else:
        add(f"  P(|Δh| > {e['tolerance'] * 1e3:g} mm), pooled:   {_pct(e['exceedance_fraction'])}")
    add(f"  runs ever outside the tolerance: {_pct(e['runs_exceeding'])}")
    for roller in ("front", "rear"):
        r = s["rollers"][roller]
        add(
            f"  {roller} roller: lifted {_pct(r['liftoff_fraction'])} of the time; runs with a "
            f"lift-off {_pct(r['runs_with_liftoff'])}; min force "
            f"{r['min_roller_force']['mean']:.1f} N (mean over runs)"
        )
    out.extend(_control_lines(s.get("control_variates"), e["tolerance"]))
    out.extend(_step_error_lines(s.get("step_error")))
    lin = s["linear_reference"]
    add("")
    if "error" in lin:
        add(f"Analytic linear σ: not available ({lin['error']})")
    else:
        note = "" if lin["comparable"] else " (linear model: a reference, not the same model)"
        add(f"Analytic linear σ of Δh (docs/model.md §2.4): {_mm(lin['analytic_sigma'])}{note}")
        if lin.get("soil_variance", 0.0) > 0.0 or lin.get("vehicle_variance", 0.0) != 0.0:
            add(
                f"  share of its variance: surface (A fixed) {100 * lin['surface_share']:.1f} %, "
                f"carrier {100 * lin['vehicle_share']:.1f} %, "
                f"soil variability {100 * lin['soil_share']:.1f} % (docs/model.md §2.11, §3.8)"
            )
        add(_linear_gap_line(lin, c["model"]))
    add("")
    wall = s.get("wall_time")
    tput = s.get("throughput")
    if wall is not None:
        add(
            f"Wall time {wall:.2f} s"
            + (f", throughput {tput:.3g} run-steps/s" if tput is not None else "")
        )
    return "\n".join(out)


def write_report(
    result: Any, out_dir: str | os.PathLike[str], source: str = "", plot: bool = True
) -> tuple[str, dict[str, Any]]:
    """Write ``report.json`` (and ``report.png`` when ``plot``) into ``out_dir``;
    return the readable text and the report."""

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise write_error("out_dir", out, err, "the report's folder") from None
    report = build_report(result, source)
    text = (json.dumps(report, indent=2) + "\n").encode("utf-8")
    atomic_write(out / "report.json", lambda fh: fh.write(text), what="the report")
    if plot:
        import matplotlib.pyplot as plt

        fig = result.plot(out / "report.png")
        plt.close(fig)
    return format_report(report), report
