"""Figures of the paper layer (docs/model.md §1), like the paper's Figs. 2–5: the transients
Δz(t) of the study's variants with the characteristic points A and B marked, and the
normalised amplitude spectra of the transients."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import paper
from tillvib._core import TillvibError
from tillvib.files import save_figure

_UNITS = {"l_ab": "m", "l_be": "m", "m3": "N"}


#: (label, inputs, points or None, note) of one variant.
_Variant = tuple[str, dict[str, float], paper.CharacteristicPoints | None, str]


def _variants(
    variable: str, values: Sequence[float], inputs: Mapping[str, float]
) -> list[_Variant]:
    """(label, inputs, points or None, note) of each variant."""
    out: list[_Variant] = []
    for v in values:
        inp = {**inputs, variable: v}
        label = f"{variable} = {v:g} {_UNITS.get(variable, '')}".rstrip()
        try:
            pts = paper.characteristic_points(**inp)
        except TillvibError as err:
            out.append((label, inp, None, str(err)))
            continue
        out.append((label, inp, pts, pts.statement))
    return out


def _legend(ax: Any, inputs: Mapping[str, float]) -> None:
    c1 = inputs.get("c1")
    ax.legend(fontsize=8, title=None if c1 is None else f"c1 = {c1:.4g}", title_fontsize=8)


def _duration(variants: Sequence[_Variant]) -> float:
    ends: list[float] = []
    for _, _, pts, _ in variants:
        if pts is None:
            continue
        if pts.B is not None:
            ends.append(2.5 * pts.B.time)
        else:
            ends.append(5.0 / max(pts.n - np.sqrt(max(pts.n**2 - pts.k**2, 0.0)), 1e-3))
    return float(min(max(ends, default=3.0), 60.0))


def plot_transients(
    variable: str, values: Sequence[float], inputs: Mapping[str, float], ax: Any = None
) -> Any:
    """Δz(t) of each variant (``variable`` set to each of ``values``, the rest ``inputs``),
    with A and B marked; returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.subplots(figsize=(7, 4.2))[1]
    variants = _variants(variable, values, inputs)
    t = np.linspace(0.0, _duration(variants), 800)
    for label, inp, pts, _ in variants:
        if pts is None:
            ax.plot([], [], " ", label=f"{label}: statically unstable")
            continue
        (line,) = ax.plot(t, paper.displacement(t, **inp), label=label)
        for name, pt, marker in (("A", pts.A, "o"), ("B", pts.B, "s")):
            if pt is not None:
                ax.plot(pt.time, pt.delta_z, marker, color=line.get_color(), ms=6)
                ax.annotate(
                    name,
                    (pt.time, pt.delta_z),
                    textcoords="offset points",
                    xytext=(4, 4),
                    fontsize=8,
                )
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("vertical displacement Δz (m)")
    ax.set_title(f"Transient of (6) from rest, varying {variable} (o A, □ B)")
    ax.grid(alpha=0.3)
    _legend(ax, inputs)
    return ax


def plot_spectra(
    variable: str, values: Sequence[float], inputs: Mapping[str, float], ax: Any = None
) -> Any:
    """Normalised amplitude spectrum of φ(t) − φ∞ of each variant, against frequency in Hz."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.subplots(figsize=(7, 4.2))[1]
    variants = _variants(variable, values, inputs)
    peaks = [paper.spectrum_peak_frequency(**inp) for _, inp, pts, _ in variants if pts is not None]
    f_max = max([3.0 * w / (2 * np.pi) for w in peaks] + [1.0])
    # the peaks are narrow: put them on the grid so that each curve reaches 1
    f = np.union1d(np.linspace(0.0, f_max, 1000), np.array(peaks) / (2 * np.pi))
    for label, inp, pts, _ in variants:
        if pts is None:
            ax.plot([], [], " ", label=f"{label}: statically unstable")
            continue
        ax.plot(f, paper.transient_spectrum(2 * np.pi * f, **inp), label=label)
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("normalised amplitude |X(f)| / max")
    ax.set_ylim(0.0, 1.05)
    ax.set_title(f"Normalised amplitude spectrum of φ(t) − φ∞, varying {variable}")
    ax.grid(alpha=0.3)
    _legend(ax, inputs)
    return ax


def write_figures(out_dir: str | Path, inputs: Mapping[str, float]) -> list[Path]:
    """Writes the paper-like figures as PNGs into ``out_dir``; returns their paths.

    fig2: Δz(t) for the l_ab variants (Table 2); fig3–fig5: for l_ab, l_be, m3 (Tables
    2–4), (a) Δz(t) with A and B, (b) the normalised spectra.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, ax = plt.subplots(figsize=(7, 4.2))
    # fixed margins: a layout engine doubles the time of the whole command
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.12, top=0.92)
    plot_transients("l_ab", paper.TABLES[2]["values"], inputs, ax)
    paths.append(out / "fig2_transients_l_ab.png")

    save_figure(fig, paths[-1], dpi=110)
    plt.close(fig)
    for number, table in ((3, 2), (4, 3), (5, 4)):
        spec = paper.TABLES[table]
        fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.4))
        fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.92, wspace=0.22)
        plot_transients(spec["variable"], spec["values"], inputs, a)
        plot_spectra(spec["variable"], spec["values"], inputs, b)
        a.set_title(f"(a) Δz(t), Table {table} variants")
        b.set_title("(b) normalised amplitude spectrum")
        paths.append(out / f"fig{number}_{spec['variable']}.png")

        save_figure(fig, paths[-1], dpi=100)
        plt.close(fig)
    return paths
