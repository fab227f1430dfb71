"""Animation of one simulated run (:meth:`tillvib.Trace.animate`, ``tillvib replay``).

The implement is drawn to scale in the frame of the hitch pivot A (docs/model.md §2.1: X
relative to A, which moves uniformly with the tractor, Z absolute), with the run's own
soil profile passing under it: the hitch link AB, the body (the polygon B, O, O₁, with
its centre of mass E), the working body (E to the tip W), the rollers as circles,
filled when they carry a load and hollow when lifted, their contact points, and Δh and
the roller forces as live gauges (a cursor on the Δh time series, bars for the forces).

Every position drawn is the core's :meth:`tillvib.Implement.pose` of the recorded state
over the soil the run read (``Trace.soil``); the soil line is ``Trace.surface`` placed
at X = ``surface_origin`` + i·``surface_dx`` − V₀ t. This module only draws.

Frames: by default real time at 20 frames per second, from the end of the warm-up over
10 s (a 30 s run makes 200 frames, not the 15 000 of its steps): every ``stride``-th
recorded sample, ``stride`` = round(1 / (fps · sample spacing)), and the animation plays
at 1 / (stride · sample spacing) frames per second, i.e. in real time.

Writing: a GIF is written by Pillow as matplotlib's ``PillowWriter`` writes it, but from
blitted frames (the still parts drawn once, only the moving artists per frame) rather
than a full redraw of the figure per frame, which costs about 7 times as long
(:meth:`Animator.blitted`); an MP4 is written by matplotlib's ``FFMpegWriter`` (ffmpeg
on PATH), one full redraw per frame. The figure is a :class:`matplotlib.figure.Figure`
on its own Agg canvas: pyplot's figures and backend are left alone.
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from tillvib import validate as check
from tillvib.errors import invalid
from tillvib.files import atomic_write, write_error

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tillvib.simulate import Trace

#: Frames per second of real time, unless asked otherwise.
DEFAULT_FPS = 20.0
#: Seconds of the run animated, unless asked otherwise (from the end of the warm-up).
DEFAULT_DURATION = 10.0
#: The writers, by file suffix.
WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}
#: Resolutions a frame may have, dots per inch (below 20 the fonts cannot be drawn).
DPI_RANGE = (20.0, 600.0)
#: Figure sizes, inches (each of width and height).
FIGSIZE_RANGE = (1.0, 40.0)
#: Roller colours: carrying a load (force > 0), lifted.
CONTACT_COLOUR, LIFTED_COLOUR = "C2", "C3"


@dataclass
class Animator:
    """A figure of the run and the artists moved frame by frame.

    ``frames`` are the trace's sample indices shown, in order; ``fps`` the frame rate
    that plays them in real time. :meth:`draw` puts frame ``k`` on the figure; the
    artists are in ``artists`` by name: ``"hitch"`` (Line2D A–B), ``"body"`` (Polygon B,
    O, O₁), ``"centre_of_mass"`` and ``"tip"`` (Line2D markers), ``"working_body"``
    (Line2D E–W), ``"rollers"`` (two Circles, front, rear), ``"contacts"`` (Line2D of
    both contact points), ``"soil"`` (Line2D of the surface), ``"cursor"`` (the time
    cursor on Δh), ``"force_bars"`` (two Rectangles, kN) and ``"clock"`` (Text).
    """

    trace: Trace
    frames: npt.NDArray[np.int64]
    fps: float
    figure: Figure
    artists: dict[str, Any]

    def draw(self, k: int) -> list[Any]:
        """Moves every artist to frame ``k`` (sample ``frames[k]``); returns them."""
        tr, a = self.trace, self.artists
        i = int(self.frames[k])
        pose = tr.pose(i)
        (ax_, az), (bx, bz) = pose.hitch, pose.joint
        ex, ez = pose.centre_of_mass
        wx, wz = pose.tip
        a["hitch"].set_data([ax_, bx], [az, bz])
        a["body"].set_xy(np.array([pose.joint, *pose.axles], dtype=float))
        a["centre_of_mass"].set_data([ex], [ez])
        a["tip"].set_data([wx], [wz])
        a["working_body"].set_data([ex, wx], [ez, wz])
        for j, circle in enumerate(a["rollers"]):
            circle.set_center(pose.axles[j])
            circle.set_radius(pose.radius[j])
            loaded = bool(tr.in_contact[i, j])
            circle.set_facecolor(CONTACT_COLOUR if loaded else "none")
            circle.set_edgecolor(CONTACT_COLOUR if loaded else LIFTED_COLOUR)
        (c0x, c0z), (c1x, c1z) = pose.contact
        a["contacts"].set_data([c0x, c1x], [c0z, c1z])
        x = tr.surface_origin + tr.surface_dx * np.arange(tr.surface.size) - tr.speed * tr.t[i]
        lo, hi = self._xlim
        keep = slice(max(int(np.searchsorted(x, lo)) - 1, 0), int(np.searchsorted(x, hi)) + 1)
        a["soil"].set_data(x[keep], tr.surface[keep])
        t = float(tr.t[i])
        a["cursor"].set_xdata([t, t])
        a["cursor_dot"].set_data([t], [1e3 * tr.depth_deviation[i]])
        for j, bar in enumerate(a["force_bars"]):
            bar.set_height(1e-3 * tr.roller_force[i, j])
        a["clock"].set_text(
            f"t = {t:6.2f} s   Δh = {1e3 * tr.depth_deviation[i]:+6.1f} mm   "
            f"run {tr.run} (seed {tr.seed})"
        )
        # in drawing order: the soil under the implement, the gauges last
        return [
            a["soil"],
            a["body"],
            a["hitch"],
            a["working_body"],
            *a["rollers"],
            a["centre_of_mass"],
            a["tip"],
            a["contacts"],
            a["cursor"],
            a["cursor_dot"],
            *a["force_bars"],
            a["clock"],
        ]

    def blitted(self, dpi: float) -> Iterator[memoryview]:
        """Each frame's pixels at ``dpi`` (RGBA, height × width × 4 bytes, overwritten by
        the next frame): the still parts (axes, ticks, the Δh series, the legend) are
        drawn once, then for each frame only the moving artists over them, which is what
        makes a long animation affordable (a full redraw of this figure draws about 16
        times as long)."""
        fig = self.figure
        fig.set_dpi(dpi)
        fig.canvas.draw()  # lays the figure out with every artist in it, then freezes it
        fig.set_layout_engine("none")
        moving = self.draw(0)
        for artist in moving:
            artist.set_animated(True)
        try:
            fig.canvas.draw()
            canvas: Any = fig.canvas
            background = canvas.copy_from_bbox(fig.bbox)
            for k in range(self.frames.size):
                canvas.restore_region(background)
                for artist in self.draw(k):
                    fig.draw_artist(artist)
                yield canvas.buffer_rgba()
        finally:
            for artist in moving:
                artist.set_animated(False)

    @property
    def _xlim(self) -> tuple[float, float]:
        lo, hi = self.artists["scene"].get_xlim()
        return float(lo), float(hi)


#: The frame rates an animation accepts, frames per second (a GIF stores each frame's
#: duration in hundredths of a second, up to 655 s).
MIN_FPS, MAX_FPS = 0.01, 1000.0
#: Longest a frame may last, s: a GIF frame lasts at most 655.35 s (16-bit centiseconds).
MAX_FRAME_INTERVAL = 600.0


def frame_indices(
    trace: Trace,
    fps: float = DEFAULT_FPS,
    start: float | None = None,
    duration: float | None = DEFAULT_DURATION,
    stride: int | None = None,
) -> tuple[npt.NDArray[np.int64], float]:
    """The sample indices a :func:`build` shows and the frame rate that plays them in
    real time (see the module's documentation)."""
    t = trace.t
    if t.size < 2:
        raise invalid("trace", f"{t.size} sample(s)", "an animation needs at least 2 samples")
    spacing = float(t[1] - t[0])
    if stride is None:
        fps = check.number("fps", fps, positive=True)
        if not MIN_FPS <= fps <= MAX_FPS:
            raise invalid(
                "fps", fps, f"give a frame rate from {MIN_FPS:g} to {MAX_FPS:g} frames per second"
            )
        stride = max(1, round(1.0 / (fps * spacing)))
    else:
        stride = check.integer("stride", stride, 1, max(1, t.size - 1))
    if stride * spacing > MAX_FRAME_INTERVAL:
        raise invalid(
            "stride" if stride is not None else "fps",
            stride,
            f"shows a frame every {stride * spacing:g} s of the run, more than the "
            f"{MAX_FRAME_INTERVAL:g} s a GIF frame can last: give a smaller stride or a higher fps",
        )
    first, last = float(t[0]), float(t[-1])
    start = trace.warmup if start is None else check.number("start", start)
    if not first <= start <= last:
        raise invalid("start", start, f"must lie within the run, {first:g} … {last:g} s")
    stop = last if duration is None else start + check.number("duration", duration, positive=True)
    i0 = int(np.searchsorted(t, start - 1e-9 * spacing))
    i1 = int(np.searchsorted(t, stop + 1e-9 * spacing, side="right"))
    return np.arange(i0, i1, stride, dtype=np.int64), 1.0 / (stride * spacing)


def build(
    trace: Trace,
    *,
    fps: float = DEFAULT_FPS,
    start: float | None = None,
    duration: float | None = DEFAULT_DURATION,
    stride: int | None = None,
    figsize: tuple[float, float] = (8.0, 6.0),
) -> Animator:
    """The figure of ``trace`` with its artists, at the first frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    lo, hi = FIGSIZE_RANGE
    size = check.numbers("figsize", figsize, length=2)
    if not ((size >= lo) & (size <= hi)).all():
        raise invalid(
            "figsize", figsize, f"must be (width, height) in inches, each {lo:g} to {hi:g}"
        )
    frames, rate = frame_indices(trace, fps, start, duration, stride)
    if frames.size == 0:
        raise invalid("duration", duration, "leaves no sample to show: give a longer window")
    # a figure of its own on the Agg canvas: neither pyplot's figures nor its backend
    # are touched, so a notebook's stay as they are
    fig = Figure(figsize=(float(size[0]), float(size[1])), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 3, height_ratios=(2.2, 1.0))
    scene = fig.add_subplot(grid[0, :])
    series = fig.add_subplot(grid[1, :2])
    gauges = fig.add_subplot(grid[1, 2])

    # the scene: to scale, wide enough for every point at every frame shown
    poses = [trace.pose(int(i)) for i in frames]
    xs = [p.hitch[0] for p in poses] + [p.tip[0] for p in poses]
    zs = [p.hitch[1] for p in poses] + [p.tip[1] for p in poses]
    for p in poses:
        for (x, z), r in zip(p.axles, p.radius, strict=True):
            xs += [x - r, x + r]
            zs += [z - r, z + r]
        xs += [p.joint[0], p.centre_of_mass[0]]
        zs += [p.joint[1], p.centre_of_mass[1]]
    margin = 0.08 * (max(xs) - min(xs))
    lo_soil = float(np.min(trace.soil)) if trace.soil.size else 0.0
    scene.set_xlim(min(xs) - margin, max(xs) + margin)
    scene.set_ylim(min(min(zs), lo_soil) - margin, max(zs) + margin)
    scene.set_aspect("equal")
    scene.set_xlabel("X relative to the hitch pivot A [m] (travel →)")
    scene.set_ylabel("Z [m]")
    scene.grid(alpha=0.25)
    (soil,) = scene.plot([], [], color="saddlebrown", lw=1.5, label="soil surface ξ")
    scene.axhline(0.0, color="0.6", lw=0.6, ls=":")
    (hitch,) = scene.plot([], [], color="k", lw=2.5, marker="^", markevery=[0], label="hitch AB")
    body = Polygon(np.zeros((3, 2)), closed=True, fc="0.8", ec="0.2", lw=1.5, label="body")
    scene.add_patch(body)
    (shank,) = scene.plot([], [], color="C0", lw=3.0, label="working body")
    (tip,) = scene.plot([], [], "v", color="C0", ms=7)
    (com,) = scene.plot([], [], "o", color="k", ms=5, label="centre of mass E")
    rollers = [Circle((0.0, 0.0), 1.0, lw=2.0, alpha=0.6) for _ in range(2)]
    for c in rollers:
        scene.add_patch(c)
    (contacts,) = scene.plot([], [], "x", color="k", ms=6, label="contact points")
    clock = scene.set_title("")
    handles, _ = scene.get_legend_handles_labels()
    handles += [
        Circle(
            (0.0, 0.0), 1.0, fc=CONTACT_COLOUR, ec=CONTACT_COLOUR, alpha=0.6, label="roller loaded"
        ),
        Circle((0.0, 0.0), 1.0, fc="none", ec=LIFTED_COLOUR, lw=2.0, label="roller lifted"),
    ]
    scene.legend(handles=handles, loc="upper left", fontsize="x-small", ncols=4)

    # Δh over the window with a moving cursor
    window = slice(int(frames[0]), int(frames[-1]) + 1)
    tol_mm = 1e3 * trace.tolerance
    series.plot(trace.t[window], 1e3 * trace.depth_deviation[window], lw=0.9, color="C0")
    series.axhspan(-tol_mm, tol_mm, color="C2", alpha=0.12)
    cursor = series.axvline(float(trace.t[frames[0]]), color="C3", lw=1.0)
    (cursor_dot,) = series.plot([], [], "o", color="C3", ms=4)
    series.set_xlabel("time t [s]")
    series.set_ylabel("Δh [mm]")
    series.grid(alpha=0.3)

    # the roller forces as bars, scaled to the largest force of the window
    bars = list(gauges.bar([0, 1], [0.0, 0.0], color=["C3", "C4"], width=0.6))
    top = 1e-3 * float(np.max(trace.roller_force[window])) if frames.size else 1.0
    gauges.set_ylim(0.0, 1.1 * top if top > 0 else 1.0)
    gauges.set_xticks([0, 1], ["front", "rear"])
    gauges.set_ylabel("roller force [kN]")
    gauges.grid(alpha=0.3, axis="y")

    artists = {
        "scene": scene,
        "hitch": hitch,
        "body": body,
        "centre_of_mass": com,
        "tip": tip,
        "working_body": shank,
        "rollers": rollers,
        "contacts": contacts,
        "soil": soil,
        "cursor": cursor,
        "cursor_dot": cursor_dot,
        "force_bars": bars,
        "clock": clock,
    }
    anim = Animator(trace=trace, frames=frames, fps=rate, figure=fig, artists=artists)
    anim.draw(0)
    return anim


def animate(
    trace: Trace,
    path: str | os.PathLike[str],
    *,
    fps: float = DEFAULT_FPS,
    start: float | None = None,
    duration: float | None = DEFAULT_DURATION,
    stride: int | None = None,
    dpi: float = 80.0,
    figsize: tuple[float, float] = (8.0, 6.0),
) -> Path:
    """Writes the animation of ``trace`` to ``path``: a GIF through Pillow (``.gif``) or
    an MP4 through ffmpeg (``.mp4``, ffmpeg on PATH). Returns the path."""
    out = Path(check.path("path", path))
    writer_name = WRITERS.get(out.suffix.lower())
    if writer_name is None:
        raise invalid(
            "path", str(out), "must end in .gif (written with Pillow) or .mp4 (with ffmpeg)"
        )
    if writer_name == "ffmpeg" and shutil.which("ffmpeg") is None:
        raise invalid(
            "path",
            str(out),
            "an MP4 needs ffmpeg on PATH: install it (e.g. apt install ffmpeg, conda "
            "install ffmpeg) or write a .gif",
        )
    dpi = check.number("dpi", dpi, positive=True)
    if not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise invalid(
            "dpi", dpi, f"must be from {DPI_RANGE[0]:g} to {DPI_RANGE[1]:g} dots per inch"
        )
    if not out.parent.is_dir() or not os.access(out.parent, os.W_OK):
        code = errno.ENOENT if not out.parent.is_dir() else errno.EACCES
        raise write_error("path", out, OSError(code, os.strerror(code)), "the animation")
    anim = build(trace, fps=fps, start=start, duration=duration, stride=stride, figsize=figsize)
    if writer_name == "pillow":
        _write_gif(anim, out, dpi)
    else:
        from matplotlib.animation import FFMpegWriter

        # ffmpeg takes a fractional rate (the stub says int): real time needs it
        writer: Any = FFMpegWriter(fps=anim.fps)  # type: ignore[arg-type]
        anim.figure.canvas.draw()
        anim.figure.set_layout_engine("none")
        with writer.saving(anim.figure, str(out), dpi):
            for k in range(anim.frames.size):
                anim.draw(k)
                writer.grab_frame()
    return out


def _write_gif(anim: Animator, out: Path, dpi: float) -> None:
    """The GIF of the blitted frames, written by Pillow as matplotlib's ``PillowWriter``
    writes it (each frame an adaptive palette, ``1000/fps`` ms, looping), without its
    full redraw of every frame."""
    from PIL import Image

    images = []
    for rgba in anim.blitted(dpi):
        frame = Image.fromarray(np.asarray(rgba)).convert("RGB")  # a copy
        images.append(frame.convert("P", palette=Image.Palette.ADAPTIVE))

    atomic_write(
        out,
        lambda fh: images[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / anim.fps),
            loop=0,
        ),
        what="the animation",
    )
