"""The figure of a Monte-Carlo campaign (docs/model.md §2.7): how far the working body
strays, how often it leaves the tolerance band, and at which frequencies it moves."""

from __future__ import annotations

import math
import os
import warnings
from typing import Any

import numpy as np

from tillvib._core import TillvibError
from tillvib.files import save_figure

MM = 1e3  # the figure shows depths in mm


def _mark_tolerance(ax: Any, tol_mm: float, data_max: float) -> None:
    """A vertical line at the tolerance, or, when the tolerance is far beyond the data
    (the usual case of a good implement), an entry in the legend that says so."""
    if tol_mm <= 1.5 * data_max:
        ax.axvline(tol_mm, color="C3", label=f"tolerance {tol_mm:g} mm")
        return
    ax.plot([], [], " ", label=f"tolerance {tol_mm:g} mm: beyond the axis →")


def _headroom(ax: Any, share: float = 0.55) -> None:
    """Raise the top of ``ax`` so that the data fill the lower ``share`` of its height,
    leaving the upper part to the legend."""
    bottom, top = ax.get_ylim()
    ax.set_ylim(bottom, bottom + (top - bottom) / share)


# merges that keep 0 and ±tolerance edges of the engine's bins (docs/model.md §4.4)
_MERGES = (1, 2, 4, 5, 10, 20, 25, 50, 100)


def display_bins(
    edges: np.ndarray, counts: np.ndarray, tolerance: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pooled histogram merged k bins at a time for display: k the largest of
    ``_MERGES`` that divides the bins per tolerance and the bins, with a merged width of
    at most a fifth of the pooled standard deviation (one bin where nothing is spread).
    0 and ±tolerance stay edges, and the counts keep their sum."""
    edges = np.asarray(edges, dtype=np.float64)
    counts = np.asarray(counts)
    width = float(edges[1] - edges[0])
    total = int(counts.sum())
    if total == 0:
        return edges, counts
    centres = 0.5 * (edges[:-1] + edges[1:])
    mean = float(np.dot(counts, centres)) / total
    sd = math.sqrt(max(float(np.dot(counts, (centres - mean) ** 2)) / total, 0.0))
    per = round(tolerance / width)
    k = 1
    for m in _MERGES:
        if per % m == 0 and counts.size % m == 0 and m * width <= sd / 5.0:
            k = m
    return edges[::k], counts.reshape(-1, k).sum(axis=1)


def plot_campaign(result: Any, path: str | os.PathLike[str] | None = None) -> Any:
    """Four panels: the distribution of the runs' RMS depth deviation (campaign RMS
    with its 95 % interval, the analytic linear σ, the tolerance); the pooled
    distribution of Δh with the ±tolerance band; exceedance — the pooled probability
    P(|Δh| > a) and the share of runs whose max |Δh| exceeds a, with the tolerance and
    its pooled probability and interval; the mean response spectrum against the analytic
    linear one. Saved as PNG (Agg) when ``path`` is given; returns the figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    s = result.summary()
    tol = result.tolerance * MM
    c = result.campaign
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    fig.suptitle(
        f"{result.runs} runs of {c['duration']:g} s at {c['speed'] * 3.6:.3g} km/h, "
        f"{c['model']} model, seed {c['seed']}"
    )
    bins = min(60, max(10, result.runs // 10))

    # --- how far: the runs' RMS
    ax = axes[0, 0]
    rms = result.table["rms_depth_deviation"] * MM
    ax.hist(rms, bins=bins, color="C0", alpha=0.7, label="runs")
    pooled = s.pooled_rms
    ax.axvline(
        pooled.estimate * MM,
        color="C0",
        lw=2,
        label=f"campaign RMS {pooled.estimate * MM:.3g} mm",
    )
    ax.axvspan(pooled.low * MM, pooled.high * MM, color="C0", alpha=0.25, label="its 95 % interval")
    _headroom(ax)
    controls = s.control_variates
    if controls.enabled:
        r = controls.estimates["rms_depth_deviation"]
        ax.errorbar(
            [r.estimate * MM],
            [ax.get_ylim()[1] * 0.5],
            xerr=[[(r.estimate - r.low) * MM], [(r.high - r.estimate) * MM]],
            fmt="s",
            color="C5",
            capsize=4,
            label=f"control-variate RMS {r.estimate * MM:.4g} mm, 95 % CI "
            f"(variance ÷{controls.variance_reduction['rms_depth_deviation']:.3g})",
        )
    sigma = s.linear_reference.analytic_sigma
    if not s.linear_reference.error:
        ax.axvline(sigma * MM, color="k", ls="--", label=f"analytic linear σ {sigma * MM:.3g} mm")
    _mark_tolerance(ax, tol, float(rms.max()))
    ax.set_xlabel("RMS depth deviation of a run [mm]")
    ax.set_ylabel("runs")
    ax.set_title("How far the working body strays")
    ax.legend(fontsize=8, loc="upper left")

    # --- the pooled distribution of Δh
    ax = axes[0, 1]
    edges, counts = display_bins(result.histogram_edges, result.histogram_counts, result.tolerance)
    edges = edges * MM
    width = np.diff(edges)
    total = result.runs * result.samples_per_run
    density = counts / (total * width) if total else counts * 0.0
    ax.stairs(
        density, edges, fill=True, color="C2", alpha=0.8, label="all counted samples of all runs"
    )
    ax.axvspan(-tol, tol, color="0.9", zorder=0, label=f"±{tol:g} mm tolerance")
    used = np.flatnonzero(counts)
    if used.size:
        reach = max(abs(edges[used[0]]), abs(edges[used[-1] + 1]))
        ax.set_xlim(-1.1 * reach, 1.1 * reach)
        ax.set_yscale("log")
    ax.set_xlabel("depth deviation Δh [mm]")
    ax.set_ylabel("probability density [1/mm]")
    ax.set_title("Distribution of the depth deviation")
    # the upper corners: above a filled distribution that peaks in the middle
    ax.legend(fontsize=8, loc="upper right")

    # --- how often: exceedance
    ax = axes[1, 0]
    p = s.exceedance_fraction
    # P(|Δh| > a) at the histogram's edges: 1 - share of samples inside [-a, a], counted
    # against runs x samples (the engine puts tails beyond ±10 tolerance in the end bins)
    levels = edges[edges >= 0]
    eps = 1e-9 * tol  # ±a are edges up to rounding
    inside = np.array(
        [counts[(edges[:-1] >= -a - eps) & (edges[1:] <= a + eps)].sum() for a in levels]
    )
    exceed = 1.0 - inside / total if total else inside * 0.0
    keep = exceed > 0
    ax.semilogy(
        levels[keep], exceed[keep], "o-", color="C1", ms=3, label="P(|Δh| > a) at a random time"
    )
    peaks = np.sort(result.table["max_abs_depth_deviation"] * MM)
    share = 1.0 - np.arange(1, peaks.size + 1) / peaks.size
    ax.semilogy(
        peaks[share > 0], share[share > 0], color="C4", label="share of runs with max |Δh| > a"
    )
    if tol <= 1.5 * max(levels[keep].max() if keep.any() else 0.0, peaks.max()):
        ax.axvline(tol, color="C3", label=f"tolerance {tol:g} mm")
        if p.estimate > 0:
            ax.errorbar(
                [tol],
                [p.estimate],
                yerr=[[p.estimate - p.low], [p.high - p.estimate]],
                fmt="ko",
                capsize=4,
                label="pooled P at the tolerance, 95 % CI",
            )
        q = controls.estimates.get("exceedance_fraction") if controls.enabled else None
        if q is not None and q.method == "control variate" and q.estimate > 0:
            ax.errorbar(
                [tol],
                [q.estimate],
                yerr=[[q.estimate - q.low], [q.high - q.estimate]],
                fmt="s",
                color="C5",
                capsize=4,
                label="control-variate P at the tolerance, 95 % CI",
            )
    else:
        ax.plot(
            [],
            [],
            " ",
            label=f"tolerance {tol:g} mm, beyond the axis: P(|Δh| > tol) < {p.high:.2g} (95 %)",
        )
    shown = np.concatenate([exceed[keep], share[share > 0]])
    if shown.size and shown.min() > 0:
        # room below the lowest point for the legend
        ax.set_ylim(bottom=shown.min() / 300.0)
    ax.set_xlabel("threshold a [mm]")
    ax.set_ylabel("exceedance probability")
    ax.set_title("How often it leaves the tolerance")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")

    # --- at which frequencies
    ax = axes[1, 1]
    f = result.spectrum_freq
    # the surface holds no wave above the band's n_max: Δh has no power above n_max·V,
    # so the curves end there, with the edge marked, rather than fall off a cliff
    band = getattr(result.field, "band", None)
    f_top = float(band[1]) * result.speed if band is not None else math.inf
    if f.size:
        keep = (f > 0) & (f <= f_top * (1 + 1e-9))
        mean = result.mean_spectrum[keep] * MM**2
        ax.loglog(
            f[keep], mean, color="C0", label=f"Monte-Carlo mean of {result.spectra.shape[0]} runs"
        )
        depth_spectrum = getattr(result.implement, "depth_spectrum", None)
        try:  # the analytic curve is a comparison only: without it the figure still stands
            if depth_spectrum is not None:
                analytic = np.asarray(depth_spectrum(f[keep], result.speed, result.field))
                ax.loglog(f[keep], analytic * MM**2, "k--", lw=1, label="analytic, linear model")
        except TillvibError as err:
            warnings.warn(f"no analytic spectrum in the plot: {err}", stacklevel=2)
        if mean.max() > 0:
            ax.set_ylim(bottom=mean.max() * 1e-6)
        if math.isfinite(f_top) and f_top < f.max():
            ax.axvline(
                f_top,
                color="0.4",
                ls=":",
                label=f"the band's upper edge n_max·V = {f_top:.3g} Hz",
            )
        ax.legend(fontsize=8, loc="lower left")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of Δh [mm²/Hz]")
    ax.set_title("Response spectrum")
    ax.grid(True, which="both", alpha=0.3)
    ax.xaxis.set_minor_formatter(NullFormatter())

    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
