"""Figure of one simulated run (:meth:`tillvib.simulate.Trace.plot`): the depth
deviation against the tolerance band, and the roller forces with lift-off marked."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from tillvib.files import save_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from tillvib.simulate import Trace


def plot_trace(trace: Trace, path: str | None = None, ax: Axes | None = None) -> Any:
    """Two panels over time: Δh (mm) with the ±tolerance band and the warm-up shaded,
    and both roller forces (kN). Saves a PNG to ``path`` if given; returns the figure.
    With ``ax`` only the depth panel is drawn, into that axes."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = trace.t
    tol_mm = 1e3 * trace.tolerance
    if ax is not None:
        fig = ax.figure
        axes = [ax]
    else:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5), constrained_layout=True)
    a0 = axes[0]
    a0.plot(t, 1e3 * trace.depth_deviation, lw=0.9, color="C0", label="depth deviation Δh")
    a0.axhspan(-tol_mm, tol_mm, color="C2", alpha=0.12, label=f"tolerance ±{tol_mm:g} mm")
    a0.axvspan(t[0], trace.warmup, color="0.5", alpha=0.15, label="warm-up (not counted)")
    a0.set_ylabel("Δh [mm]")
    rms = 1e3 * trace.stats()["rms_depth_deviation"]
    a0.set_title(
        f"run {trace.run} (seed {trace.seed}), {trace.model} {trace.method}: RMS Δh = {rms:.2f} mm"
    )
    a0.legend(loc="upper right", fontsize="small")
    a0.grid(alpha=0.3)
    if len(axes) > 1:
        a1 = axes[1]
        for i, name in enumerate(("front roller", "rear roller")):
            a1.plot(t, 1e-3 * trace.roller_force[:, i], lw=0.9, color=f"C{i + 3}", label=name)
            lifted = ~trace.in_contact[:, i]
            if lifted.any():
                a1.plot(
                    t[lifted], 0 * t[lifted], "|", color=f"C{i + 3}", ms=8, label=f"{name} lifted"
                )
        a1.axhline(0.0, color="k", lw=0.6)
        a1.set_xlabel("time t [s]")
        a1.set_ylabel("roller force [kN]")
        a1.legend(loc="upper right", fontsize="small")
        a1.grid(alpha=0.3)
    else:
        a0.set_xlabel("time t [s]")
    if path is not None:
        save_figure(fig.figure, path, dpi=120)
    return fig
