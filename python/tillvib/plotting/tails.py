"""The exceedance curve of a tail campaign (docs/model.md §4.10): P(|Δh| > a) and
P(max |Δh| > a) against the threshold, importance-sampled with 95 % intervals, beside the
plain estimates (upper bounds where no plain run exceeded) and the linear model's exact
Gaussian answer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tillvib.files import save_figure

MM = 1e3


def plot_tails(result: Any, path: Path | None = None) -> Any:
    """One panel on a log scale; saved as PNG (Agg) when ``path`` is given."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    a = np.array([p.threshold for p in result.points]) * MM

    def series(name: str) -> tuple[np.ndarray, np.ndarray]:
        est = np.array([getattr(p, name).estimate for p in result.points])
        lo = np.array([getattr(p, name).low for p in result.points])
        hi = np.array([getattr(p, name).high for p in result.points])
        low = np.clip(est - lo, 0.0, None)
        # a log axis cannot show a lower end at 0: draw the bar down to a tenth
        low = np.where(lo <= 0.0, est * 0.9, low)
        return est, np.vstack([low, np.clip(hi - est, 0.0, None)])

    est, err = series("exceedance")
    ax.errorbar(
        a, est, yerr=err, fmt="o-", color="C0", capsize=3, label="P(|Δh| > a), importance sampling"
    )
    est, err = series("max_exceedance")
    ax.errorbar(
        a,
        est,
        yerr=err,
        fmt="s-",
        color="C1",
        capsize=3,
        label="P(max |Δh| > a) per run, importance sampling",
    )
    plain = np.array([p.plain_exceedance.estimate for p in result.points])
    bound = np.array([p.plain_exceedance.high for p in result.points])
    seen = plain > 0
    ax.plot(
        a[seen],
        plain[seen],
        "x",
        color="C2",
        label=f"P(|Δh| > a), plain ({result.plain_runs} runs)",
    )
    ax.plot(
        a[~seen], bound[~seen], "v", color="C2", alpha=0.6, label="plain: upper bound (none seen)"
    )
    ax.plot(
        a, [p.linear_exact for p in result.points], "--", color="0.4", label="linear model, exact"
    )
    ax.set_yscale("log")
    ax.set_xlabel("threshold a, mm")
    ax.set_ylabel("probability")
    ax.set_title(
        f"{result.model}, {result.speed:g} m/s, {result.runs} runs of {result.duration:g} s "
        f"(ESS {result.effective_sample_size:.0f})",
        fontsize=10,
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
