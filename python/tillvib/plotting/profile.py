"""Figures of field profiles (docs/model.md §3): a sampled profile, optionally with the
envelope a roller rides on, and its estimated PSD against the target spectrum."""

from __future__ import annotations

from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tillvib.field import welch_psd
from tillvib.files import save_figure

if TYPE_CHECKING:
    from tillvib.field import Field


def plot_profile(
    field: Field,
    heights: npt.ArrayLike,
    dx: float,
    path: str | PathLike[str] | None = None,
    envelope: npt.ArrayLike | None = None,
    radius: float | None = None,
    title: str | None = None,
) -> Any:
    """Two panels: heights (mm) against distance, and the profile's Welch PSD against
    the field's target ``G_d(n)`` on log-log axes. Saves a PNG to ``path`` if given;
    returns the matplotlib figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = np.asarray(heights, dtype=float)
    x = np.arange(h.size) * dx
    rows = 3 if envelope is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(9, 3.3 * rows), constrained_layout=True)
    ax_z, ax_g = axes[0], axes[-1]
    ax_z.plot(x, 1e3 * h, lw=0.7, color="tab:brown", label="profile ξ(X)")
    ax_z.set_xlabel("distance X (m)")
    ax_z.set_ylabel("height (mm)")
    ax_z.grid(alpha=0.3)
    ax_z.legend(loc="upper right")
    ax_z.set_title(title or repr(field))
    if envelope is not None:
        # the envelope differs from the profile on the scale of the roller: zoom in
        ax_e = axes[1]
        stop = min(h.size, max(2, round(min(x[-1], 20 * (radius or 0.25)) / dx)))
        label = "roller envelope" + (f" (r = {radius:g} m)" if radius is not None else "")
        env = 1e3 * np.asarray(envelope)[:stop]
        ax_e.plot(x[:stop], env, lw=2.5, color="tab:blue", alpha=0.5, label=label)
        ax_e.plot(x[:stop], 1e3 * h[:stop], lw=0.8, color="tab:brown", label="profile ξ(X)")
        ax_e.set_xlabel("distance X (m)")
        ax_e.set_ylabel("height (mm)")
        ax_e.grid(alpha=0.3)
        ax_e.legend(loc="upper right")
        ax_e.set_title("what the roller rides on (first stretch)")

    n_min, n_max = field.band
    freq, g = welch_psd(h, dx)
    keep = freq > 0
    ax_g.loglog(freq[keep], g[keep], lw=0.8, color="tab:brown", label="Welch estimate")
    n = np.geomspace(max(n_min, freq[keep][0]), n_max, 200)
    target_label = "survey (Welch) $G_d(n)$" if field.kind == "measured" else "target $G_d(n)$"
    ax_g.loglog(n, field.psd_at(n), "k--", lw=1.2, label=target_label)
    ax_g.axvspan(n_min, n_max, color="0.9", zorder=0, label="band")
    target_min = float(field.psd_at(np.array([n_max]))[0]) if field.kind != "measured" else 0.0
    if target_min > 0:
        ax_g.set_ylim(bottom=target_min * 1e-3)
    ax_g.set_xlabel("spatial frequency n (cycles/m)")
    ax_g.set_ylabel("$G_d$ (m³)")
    ax_g.grid(alpha=0.3)
    ax_g.legend(loc="lower left")
    rms = float(np.sqrt(np.mean((h - h.mean()) ** 2)))
    ax_g.set_title(
        f"RMS: this profile {1e3 * rms:.2f} mm, expected √∫G_d dn = {1e3 * field.rms():.2f} mm"
    )
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
