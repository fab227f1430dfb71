"""``tillvib sweep CONFIG.toml``: a design sweep (:func:`tillvib.sweep`) from a study
file (:mod:`tillvib.design.config`); prints the table, writes the CSV and the plot the
file asks for."""

from __future__ import annotations

import argparse

from tillvib.cli.outputs import output_file
from tillvib.design.config import load_study
from tillvib.design.sweep import sweep


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "sweep",
        help="sweep implement parameters over a grid (analytic design metrics)",
        description="Evaluate design metrics on a grid of implement parameters. CONFIG.toml "
        "holds [implement], [field] and [sweep] (with [sweep.params]).",
    )
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--plot", help="write the plot here (overrides the file's sweep.plot)")
    p.add_argument("--csv", help="write the table here (overrides the file's sweep.csv)")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from pathlib import Path

    study = load_study(args.config, "sweep")
    csv = Path(args.csv) if args.csv else study.pop("csv")
    plot = Path(args.plot) if args.plot else study.pop("plot")
    if csv:
        csv = output_file(csv, "--csv" if args.csv else "sweep.csv")
    if plot:
        plot = output_file(plot, "--plot" if args.plot else "sweep.plot")
    study.pop("csv", None)
    study.pop("plot", None)
    table = sweep(**study)
    print(table.to_text())
    bad = int((~table["valid"]).sum())
    print(f"\n{len(table)} points, {len(table) - bad} valid", end="")
    if bad < len(table):
        best = table.best()
        where = ", ".join(f"{p} = {best[p]:.6g}" for p in table.params)
        print(f"; smallest {table.metrics[0]} = {best[table.metrics[0]]:.6g} at {where}")
    else:
        print()
    if csv:
        table.to_csv(csv)
        print(f"table written to {csv}")
    if plot:
        if len(table.params) <= 2:
            table.plot(path=plot)
            print(f"plot written to {plot}")
        else:
            print(f"no plot: {len(table.params)} swept parameters (plots take one or two)")
    return 0
