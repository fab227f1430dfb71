"""``tillvib optimize CONFIG.toml``: bounded design optimisation (:func:`tillvib.optimize`)
from a study file (:mod:`tillvib.design.config`); prints the optimum, the improvement
and the active constraints, and writes the optimised implement if asked."""

from __future__ import annotations

import argparse

from tillvib.cli.outputs import output_file
from tillvib.design.config import load_study
from tillvib.design.optimize import optimize


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = subparsers.add_parser(
        "optimize",
        help="optimise implement parameters within bounds under constraints",
        description="Minimise a design metric over bounded implement parameters. "
        "CONFIG.toml holds [implement], [field] and [optimize] (with [optimize.bounds] and "
        "optionally [optimize.constraints]).",
    )
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--output", help="write the optimised implement (TOML) here")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    from pathlib import Path

    study = load_study(args.config, "optimize")
    output = study.pop("output")
    if args.output:
        output = Path(args.output)
    if output:
        output = output_file(output, "--output" if args.output else "optimize.output")
    result = optimize(**study)
    print(result)
    if result.constraints:
        print("constraints at the optimum (>= 0 is feasible):")
        for name, value in result.constraints.items():
            print(f"  {name}: {value:+.4g}")
    print("metrics at the optimum:")
    for name, value in result.metrics.items():
        print(f"  {name} = {value:.6g}")
    if output:
        result.implement.to_toml(output)
        print(f"optimised implement written to {output}")
    return 0 if result.feasible else 1
