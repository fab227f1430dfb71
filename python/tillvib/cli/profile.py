"""``tillvib profile``: synthesise one random field profile (docs/model.md §3), plot it
with its estimated PSD against the target, save it as CSV, and print its RMS."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tillvib.cli.outputs import output_dir
from tillvib.field import DEFAULT_BAND, Field
from tillvib.plotting.profile import plot_profile


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "profile",
        help="synthesise and plot an ISO 8608 field profile",
        description="Synthesise one ISO 8608 field profile, write a PNG of it and of its "
        "estimated PSD against the target, and a CSV (x, z in m); print its RMS.",
    )
    p.add_argument("--class", dest="iso_class", required=True, help="ISO 8608 class, A..H")
    p.add_argument("--w", type=float, default=2.0, help="waviness exponent (default 2)")
    p.add_argument(
        "--band",
        type=float,
        nargs=2,
        metavar=("N_MIN", "N_MAX"),
        default=None,
        help=f"spatial-frequency band, cycles/m (default {DEFAULT_BAND[0]:g} {DEFAULT_BAND[1]:g})",
    )
    p.add_argument("--length", type=float, default=None, help="m (default: max(200, 5/n_min))")
    p.add_argument("--dx", type=float, default=None, help="spacing, m (default: 1/(4 n_max))")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--run", type=int, default=0, help="run index within the seed (default 0)")
    p.add_argument(
        "--radius", type=float, default=None, help="also draw a roller's envelope, radius m"
    )
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:

    output_dir(args.out)
    field = Field.iso8608(args.iso_class, w=args.w, band=args.band)
    n_min, n_max = field.band
    length = args.length if args.length is not None else max(200.0, 5.0 / n_min)
    dx = args.dx if args.dx is not None else 0.25 / n_max
    heights = field.sample(length, dx, args.seed, args.run)
    envelope = None
    if args.radius is not None:
        envelope = field.envelope(args.radius, length, dx, args.seed, args.run)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = f"profile_{field.iso_class}_seed{args.seed}_run{args.run}"
    png = args.out / f"{stem}.png"
    csv = args.out / f"{stem}.csv"
    plot_profile(field, heights, dx, path=png, envelope=envelope, radius=args.radius)
    x = np.arange(heights.size) * dx
    np.savetxt(csv, np.column_stack([x, heights]), delimiter=",", header="x,z", comments="")
    rms = float(np.sqrt(np.mean((heights - heights.mean()) ** 2)))
    print(f"class {field.iso_class}, band {n_min:g}-{n_max:g} cycles/m, {heights.size} samples")
    print(f"RMS height: {rms:.6g} m (expected {field.rms():.6g} m)")
    print(f"wrote {png}")
    print(f"wrote {csv}")
    return 0
