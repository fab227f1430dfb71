"""``tillvib modes`` and ``tillvib frf``: an implement's static equilibrium, modes and
(for a parallelogram hitch) its consistent single-coordinate coefficients; and a
Bode-style PNG of its depth frequency response (docs/model.md §2.4)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Sequence
from pathlib import Path

from tillvib._core import ParameterError
from tillvib.cli.outputs import output_dir
from tillvib.errors import invalid
from tillvib.implement import Implement
from tillvib.plotting.mechanism import plot_depth_frf, plot_implement


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Adds the ``modes`` and ``frf`` subcommands."""
    modes = subparsers.add_parser(
        "modes",
        help="static equilibrium, natural frequencies and damping of an implement",
        description="Static equilibrium (roller loads, penetrations, working depth, contact), "
        "the modes of the linear model and, for a parallelogram hitch, the consistent "
        "coefficients a, b, c, d of a phi'' + b phi' + c phi = d.",
    )
    _source_arguments(modes)
    modes.add_argument(
        "--plot", type=Path, metavar="DIR", help="also write implement.png (side view) into DIR"
    )
    modes.set_defaults(func=run_modes)

    frf = subparsers.add_parser(
        "frf",
        help="Bode plot of the depth frequency response",
        description="Writes depth_frf.png (|H| and phase of the transfer from the soil track "
        "to the depth deviation) into --out.",
    )
    _source_arguments(frf)
    frf.add_argument("--speed", type=float, required=True, help="travel speed V0, m/s")
    frf.add_argument("--out", type=Path, required=True, help="output directory")
    frf.add_argument("--fmin", type=float, default=0.05, help="lowest frequency, Hz (default 0.05)")
    frf.add_argument("--fmax", type=float, default=50.0, help="highest frequency, Hz (default 50)")
    frf.set_defaults(func=run_frf)


def _source_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "config", nargs="?", type=Path, help="implement TOML file (docs/model.md §2.6 names)"
    )
    parser.add_argument(
        "--preset", choices=Implement.PRESETS, help="use a documented preset instead"
    )


def _implement(args: argparse.Namespace) -> Implement:
    if (args.config is None) == (args.preset is None):
        raise ParameterError("give either an implement TOML file or --preset NAME (exactly one)")
    if args.preset is not None:
        return Implement.preset(args.preset)
    if not args.config.is_file():
        raise ParameterError(f"implement file {str(args.config)!r} does not exist")
    return Implement.from_toml(args.config)


def run_modes(args: argparse.Namespace) -> int:
    imp = _implement(args)
    if args.plot is not None:
        output_dir(args.plot)
    eq = imp.equilibrium()
    names = ("phi", "gamma")[: imp.dof]
    print(f"hitch: {imp.hitch} ({imp.dof} degree{'s' if imp.dof > 1 else ''} of freedom)")
    print("static equilibrium on flat soil:")
    for name, value in zip(names, eq.q, strict=True):
        print(f"  {name}* = {value:+.5f} rad")
    for label, load, pen, touch in zip(
        ("front roller O ", "rear roller O1"),
        eq.roller_load,
        eq.penetration,
        eq.in_contact,
        strict=True,
    ):
        state = "in contact" if touch else "LIFTED"
        print(f"  {label}: load {load:9.1f} N, penetration {pen * 1000:+7.2f} mm, {state}")
    print(
        f"  working depth h_W* = {eq.working_depth * 1000:.1f} mm "
        f"(set depth {imp.set_depth * 1000:.1f} mm)"
    )
    for warning in eq.warnings:
        print(f"  warning: {warning}")
    print("modes of the linear model:")
    for mode in imp.modes():
        if mode.overdamped:
            print(f"  overdamped: lambda = {mode.eigenvalue.real:.3f} 1/s")
        else:
            print(
                f"  f_n = {mode.natural_frequency:7.3f} Hz, zeta = {mode.damping_ratio:.3f}, "
                f"damped {mode.damped_frequency:7.3f} Hz, shape {_shape(mode.shape, names)}"
            )
    if imp.hitch == "parallelogram":
        co = imp.coefficients()
        print("consistent single-coordinate equation a phi'' + b phi' + c phi = d (+ soil inputs):")
        print(
            f"  a = {co.a:.6g} kg m^2, b = {co.b:.6g} N m s/rad, "
            f"c = {co.c:.6g} N m/rad, d = {co.d:.6g} N m"
        )
    if args.plot is not None:
        import matplotlib.pyplot as plt

        args.plot.mkdir(parents=True, exist_ok=True)
        path = args.plot / "implement.png"
        plt.close(plot_implement(imp, path=path))
        print(f"wrote {path}")
    return 0


def _shape(shape: Iterable[complex], names: Sequence[str]) -> str:
    return ", ".join(
        f"{n}: {abs(v):.3f}∠{_deg(v):+.0f}°" for n, v in zip(names, shape, strict=True)
    )


def _deg(v: complex) -> float:
    import cmath
    import math

    return math.degrees(cmath.phase(v))


def run_frf(args: argparse.Namespace) -> int:
    import numpy as np

    imp = _implement(args)
    if not (0.0 < args.fmin < args.fmax):
        raise invalid("--fmin", args.fmin, f"need 0 < --fmin < --fmax (--fmax is {args.fmax})")
    if not (math.isfinite(args.speed) and args.speed > 0.0):
        raise invalid("--speed", args.speed, "must be a travel speed > 0 m/s")
    output_dir(args.out)
    path = args.out / "depth_frf.png"
    source = args.preset or args.config.name
    fig = plot_depth_frf(
        imp,
        args.speed,
        np.geomspace(args.fmin, args.fmax, 800),
        path=path,
        title=f"Depth frequency response: {source}, V0 = {args.speed:g} m/s",
    )
    import matplotlib.pyplot as plt

    plt.close(fig)
    print(f"wrote {path}")
    return 0
