"""Figures of the mechanism model (docs/model.md §2.4): the Bode-style plot of the depth
frequency response, magnitude and phase, with the natural frequencies marked."""

from __future__ import annotations

from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tillvib.files import save_figure
from tillvib.implement import at_speed

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tillvib.implement import Implement


def plot_depth_frf(
    implement: Implement,
    speed: float,
    freq_hz: npt.ArrayLike | None = None,
    path: str | PathLike[str] | None = None,
    title: str | None = None,
) -> Figure:
    """|H| and phase of the transfer from the soil track to the depth deviation at
    travel speed ``speed`` (m/s); saved as a PNG to ``path`` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.geomspace(0.05, 50.0, 800) if freq_hz is None else np.asarray(freq_hz, dtype=float)
    h = implement.depth_frf(f, speed)

    modes = at_speed(implement, speed).modes()
    fig, (ax_mag, ax_phase) = plt.subplots(
        2, 1, sharex=True, figsize=(7.5, 6.0), layout="constrained"
    )
    ax_mag.loglog(f, np.abs(h), color="C0", label="|H| = |Δh / ξ|")
    ax_mag.axhline(1.0, color="0.6", lw=0.8, ls=":", label="|H| = 1 (depth follows the soil)")
    ax_phase.semilogx(f, np.degrees(np.unwrap(np.angle(h))), color="C1")
    for i, mode in enumerate(modes):
        label: Any = f"f_n = {mode.natural_frequency:.2f} Hz, ζ = {mode.damping_ratio:.2f}"
        for ax in (ax_mag, ax_phase):
            ax.axvline(mode.natural_frequency, color=f"C{i + 2}", ls="--", lw=1.0, label=label)
            label = None
    ax_mag.set_ylabel("|H|  (m depth per m soil)")
    ax_phase.set_ylabel("phase of H  (deg)")
    ax_phase.set_xlabel("frequency  (Hz)")
    ax_mag.legend(loc="upper left", fontsize=8)
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)
    ax_mag.set_title(
        title or f"Depth frequency response, {implement.hitch} hitch, V₀ = {speed:g} m/s"
    )
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig


def _posture(params: dict[str, Any], q: npt.ArrayLike) -> dict[str, np.ndarray]:
    """Positions of A, B, E, W, O, O₁ in posture q (docs/model.md §2.1), A at X = 0."""
    q = np.asarray(q, dtype=float)
    phi = float(q[0])
    gamma = float(q[1]) if params["hitch"] == "pin" and q.size > 1 else 0.0
    alpha = params["phi0"] + phi
    b = np.array([-params["l_ab"] * np.cos(alpha), params["h_a"] - params["l_ab"] * np.sin(alpha)])
    rot = np.array([[np.cos(gamma), -np.sin(gamma)], [np.sin(gamma), np.cos(gamma)]])
    points = {"A": np.array([0.0, params["h_a"]]), "B": b}
    points["E"] = b + rot @ np.asarray(params["e"], dtype=float)
    points["W"] = b + rot @ np.asarray(params["w"], dtype=float)
    for name, roller in zip(("O", "O1"), params["rollers"], strict=True):
        points[name] = b + rot @ np.array([roller["x"], roller["z"]])
    return points


def plot_implement(
    implement: Implement,
    path: str | PathLike[str] | None = None,
    title: str | None = None,
) -> Figure:
    """Side view of the implement: the reference posture (q = 0, dashed) and the static
    equilibrium on flat soil (solid), with the hitch link, the body's points, the
    rollers and the soil surface; saved as a PNG to ``path`` if given."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    params = implement.to_dict()
    eq = implement.equilibrium()
    fig, ax = plt.subplots(figsize=(8.0, 3.8), layout="constrained")
    for q, style, alpha, label in (
        (np.zeros(2), "--", 0.45, "reference posture q = 0"),
        (eq.q, "-", 1.0, "static equilibrium"),
    ):
        pts = _posture(params, q)
        ax.plot(
            *np.column_stack([pts["A"], pts["B"]]), style, color="k", lw=2, alpha=alpha, label=label
        )
        for name in ("E", "W", "O", "O1"):
            ax.plot(*np.column_stack([pts["B"], pts[name]]), style, color="0.4", lw=1, alpha=alpha)
        for name, roller in zip(("O", "O1"), params["rollers"], strict=True):
            ax.add_patch(
                Circle(tuple(pts[name]), roller["r"], fill=False, ls=style, alpha=alpha, color="C0")
            )
        if style == "-":
            for name, marker, color in (
                ("E", "o", "C3"),
                ("W", "v", "C2"),
                ("B", "s", "k"),
                ("A", "^", "k"),
            ):
                ax.plot(*pts[name], marker, color=color, ms=7)
                ax.annotate(
                    name,
                    (float(pts[name][0]), float(pts[name][1])),
                    textcoords="offset points",
                    xytext=(5, 5),
                )
            for name in ("O", "O1"):
                ax.annotate(
                    name,
                    (float(pts[name][0]), float(pts[name][1])),
                    textcoords="offset points",
                    xytext=(5, 5),
                )
    xs = [p[0] for p in _posture(params, eq.q).values()]
    span = (min(xs) - 0.3, max(xs) + 0.3)
    ax.fill_between(span, [-0.15, -0.15], [0.0, 0.0], color="peru", alpha=0.25, lw=0)
    ax.axhline(0.0, color="peru", lw=1.5, label="mean soil surface Z = 0")
    ax.set_xlim(*span)
    ax.set_aspect("equal")
    ax.set_xlabel("X relative to the hitch pivot A  (m, forward →)")
    ax.set_ylabel("Z  (m)")
    loads = ", ".join(f"{f:.0f} N" for f in eq.roller_load)
    depth_mm = 1000 * eq.working_depth
    default = f"{implement.hitch} hitch: roller loads {loads}, working depth {depth_mm:.0f} mm"
    ax.set_title(title or default)
    ax.legend(loc="lower left", fontsize=8)
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
