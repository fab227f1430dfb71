"""The worked design study of docs/design-study.md: does the consistent mechanism model
agree with the paper's recommended hitch geometry (l_AB = 0.5 m, l_BE = 0.25 m)?

The row-unit preset is swept over the hitch link length l_ab and the centre of mass's
offset from the hitch joint B (e = (e_x, e_z); l_BE = |e|) at two ISO 8608 field
classes and two speeds, with the analytic (linear, Gaussian) metrics. Run it with

    python docs/design_study.py [--plot docs/design-study.png]

and it prints every number the page quotes.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import tillvib
from tillvib.design import with_params

L_AB = np.round(np.arange(0.15, 1.201, 0.05), 3)
E_X = np.round(-np.arange(0.05, 0.651, 0.05), 3)  # centre of mass behind B
#: ISO 8608's own classification band, cycles/m. The study was made over it (before
#: tillvib had one default band, docs/model.md §3.2), so it names it explicitly.
ISO_BAND = (0.011, 2.83)
FIELDS = {cls: tillvib.Field.iso8608(cls, band=ISO_BAND) for cls in ("C", "E")}
SPEEDS = (2.0, 3.0)  # m/s: 7.2 and 10.8 km/h
METRICS = [
    "rms_depth_deviation",
    "exceedance_fraction",
    "liftoff_fraction_max",
    "natural_frequency",
]


def l_be(e_x: float, e_z: float) -> float:
    return math.hypot(e_x, e_z)


def study(implement: tillvib.Implement, label: str) -> dict:
    e_z = implement.to_dict()["e"][1]
    print(f"\n=== {label}: hitch = {implement.hitch}, e_z = {e_z} m ===")
    tables = {}
    for cls, field in FIELDS.items():
        for v in SPEEDS:
            t = tillvib.sweep(implement, {"l_ab": L_AB, "e.0": E_X}, field, v, metric=METRICS)
            tables[(cls, v)] = t
            rms = t.grid("rms_depth_deviation")
            valid = t.grid("valid")
            print(f"\nclass {cls}, {v} m/s ({3.6 * v:.1f} km/h): {valid.sum()}/{valid.size} valid")
            if not valid.any():
                print("  no valid geometry:", t["reason"][0])
                continue
            best = t.best("rms_depth_deviation")
            print(
                f"  smallest RMS {1e3 * best['rms_depth_deviation']:.3f} mm at l_ab = "
                f"{best['l_ab']:.2f} m, e_x = {best['e.0']:.2f} m "
                f"(l_BE = {l_be(best['e.0'], e_z):.3f} m); "
                f"f1 = {best['natural_frequency_1']:.2f} Hz"
            )
            rows = np.isfinite(rms).sum(axis=1) >= 2  # l_ab with two or more valid e_x
            spread = np.nanmax(rms[rows], axis=1) / np.nanmin(rms[rows], axis=1) - 1.0
            print(f"  effect of e_x at fixed l_ab: RMS varies by up to {100 * spread.max():.3g} %")
            j = int(np.argmin(np.abs(E_X - (-0.25))))
            if not np.isfinite(rms[:, j]).any():  # l_BE = 0.25 m is not a valid geometry
                print(f"  e_x = {E_X[j]:.2f} m: no valid l_ab ({t.grid('reason')[0, j][:80]}…)")
                j = int(np.argmin(np.abs(E_X - best["e.0"])))
            i05 = int(np.argmin(np.abs(L_AB - 0.5)))
            col = rms[:, j]
            print(f"  along e_x = {E_X[j]:.2f} m (l_BE = {l_be(E_X[j], e_z):.3f} m):")
            for i in range(len(L_AB)):
                if L_AB[i] in (0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2) and valid[i, j]:
                    print(
                        f"    l_ab = {L_AB[i]:.2f}: RMS {1e3 * col[i]:.3f} mm, "
                        f"P(|dh| > 0.02) {t.grid('exceedance_fraction')[i, j]:.2e}, "
                        f"lift-off {t.grid('liftoff_fraction_max')[i, j]:.2e}"
                    )
            finite = np.isfinite(col)
            if finite.any():
                floor = np.nanmin(col)
                within = L_AB[finite & (col <= 1.05 * floor)]
                print(
                    f"    RMS at l_ab = 0.5 is {col[i05] / floor:.3f} x the smallest in "
                    f"[{L_AB[0]}, {L_AB[-1]}] m; within 5 % of it from l_ab = {within.min():.2f} m"
                )
    return tables


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", help="write the figure here (PNG)")
    args = parser.parse_args()

    row = tillvib.Implement.preset("row-unit")
    print("row-unit preset:", {k: row.to_dict()[k] for k in ("hitch", "l_ab", "e", "m", "h_a")})
    tables = study(row, "row-unit preset (parallelogram hitch)")

    # The same unit on a pin hitch, where the body pitches and E's position matters.
    pin = with_params(row, {"hitch": "pin"})
    pin_tables = study(pin, "row-unit on a pin hitch")

    s = tillvib.sensitivity(row, "C", 2.0, params=["l_ab", "e.0", "e.1", "m", "h_a"])
    print("\nsensitivities of the RMS, row-unit, class C, 2 m/s:")
    print(s.to_text())
    best = pin_tables[("C", 2.0)].best("rms_depth_deviation")
    pin_best = with_params(pin, {"l_ab": best["l_ab"], "e.0": best["e.0"]})
    s = tillvib.sensitivity(pin_best, "C", 2.0, params=["l_ab", "e.0", "e.1", "m", "i_e", "h_a"])
    print(f"\nsensitivities of the RMS, pin hitch at l_ab = {best['l_ab']}, e_x = {best['e.0']}:")
    print(s.to_text())
    print("its equilibrium:", pin_best.equilibrium())

    # The nonlinear answer where the Gaussian one is doubtful (class E: the rollers'
    # linear forces go negative a quarter of the time): Monte-Carlo campaigns.
    print("\nnonlinear Monte-Carlo, row-unit preset, 2 m/s, 64 runs x 30 s per point:")
    for cls, field in FIELDS.items():
        grid = {"l_ab": [0.2, 0.3, 0.5, 0.8, 1.2]}
        names = ["rms_depth_deviation", "exceedance_fraction", "liftoff_fraction_max"]
        lin = tillvib.sweep(row, grid, field, 2.0, metric=names)
        mc = tillvib.sweep(
            row, grid, field, 2.0, metric=names, method="montecarlo", runs=64, duration=30.0
        )
        print(f"  class {cls}:")
        for i, la in enumerate(grid["l_ab"]):
            print(
                f"    l_ab = {la:.1f}: RMS {1e3 * mc['rms_depth_deviation'][i]:.3f} mm "
                f"[{1e3 * mc['rms_depth_deviation_ci_low'][i]:.3f}, "
                f"{1e3 * mc['rms_depth_deviation_ci_high'][i]:.3f}] (linear "
                f"{1e3 * lin['rms_depth_deviation'][i]:.3f}); "
                f"P(|dh| > 0.02) {mc['exceedance_fraction'][i]:.2e} "
                f"(linear {lin['exceedance_fraction'][i]:.2e}); "
                f"lift-off {mc['liftoff_fraction_max'][i]:.3f} "
                f"(linear {lin['liftoff_fraction_max'][i]:.3f})"
            )

    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from tillvib.plotting.design import plot_sweep

        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
        ax = axes[0]
        j = int(np.argmin(np.abs(E_X - (-0.25))))
        for (cls, v), t in tables.items():
            rms = t.grid("rms_depth_deviation")[:, j]
            ax.plot(
                L_AB,
                rms / rms.min(),
                marker="o",
                ms=3,
                label=f"class {cls}, {3.6 * v:.1f} km/h ({1e3 * rms.min():.2f} mm)",
            )
        ax.axvline(0.5, color="grey", ls="--", lw=1)
        ax.text(0.52, 1.36, "paper: l_AB = 0.5 m", fontsize="small", va="top")
        ax.set_xlabel("l_ab (m)")
        ax.set_ylabel("RMS depth deviation / smallest in the range")
        ax.set_title("row-unit preset (parallelogram hitch), any e_x", fontsize="medium")
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize="small")
        plot_sweep(pin_tables[("C", 2.0)], "rms_depth_deviation", ax=axes[1])
        axes[1].set_title("pin hitch, class C, 7.2 km/h: RMS (m); gaps: invalid", fontsize="medium")
        fig.savefig(args.plot, dpi=90)
        print(f"\nfigure written to {args.plot}")


if __name__ == "__main__":
    main()
