"""``tillvib paper``: the paper layer end to end (docs/model.md §1). Prints Table 1, the
coefficients (7)–(10), and Tables 2–4 beside the model (c1 from ``--c1`` or identified
from the published periods), and writes figures like the paper's Figs. 2–5."""

from __future__ import annotations

import argparse

from tillvib import paper
from tillvib._core import UnstableError
from tillvib.cli.outputs import output_dir
from tillvib.plotting.paper import write_figures


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's model, Tables 2–4 and Figs. 2–5",
        description=__doc__,
    )
    p.add_argument(
        "--c1", type=float, default=None, help="c1 of (9); default: identified from Tables 2–4"
    )
    p.add_argument("--k1", type=float, default=None, help="k1 of (8), (9); default: k_k of Table 1")
    p.add_argument(
        "--out", default="tillvib-out", help="directory for the figures (default: tillvib-out)"
    )
    p.add_argument("--no-figures", action="store_true", help="print the tables only")
    p.set_defaults(func=handler)


def _table1() -> str:
    lines = ["Table 1 of the paper (tillvib names; used as printed):"]
    for s in paper.INPUTS:
        if s.in_table1:
            lines.append(f"  {s.name:<11} {s.symbol:<7} {s.default:>8g} {s.unit:<8} {s.note}")
    lines.append("Symbols of (7)–(10) that Table 1 does not give (explicit inputs):")
    for s in paper.INPUTS:
        if not s.in_table1:
            default = f"= {s.same_as}" if s.same_as else "required (no value in the paper)"
            lines.append(f"  {s.name:<11} {s.symbol:<7} {default:<34} {s.note}")
    return "\n".join(lines)


def handler(args: argparse.Namespace) -> int:
    if not args.no_figures:
        from pathlib import Path

        output_dir(Path(args.out))
    print(_table1())
    print()
    inputs: dict[str, float] = {}
    if args.k1 is not None:
        inputs["k1"] = args.k1
    if args.c1 is not None:
        inputs["c1"] = args.c1
        paper.resolve(**inputs)  # a bad value is an error before anything is printed as used
        print(f"c1 = {args.c1:g}, given with --c1.")
    else:
        ident = paper.identify(("c1",)) if args.k1 is None else paper.identify(("c1",), k1=args.k1)
        inputs["c1"] = ident.estimates["c1"]
        print(
            f"c1 = {inputs['c1']:.6g} ± {ident.standard_errors['c1']:.3g}, "
            "identified by least squares "
            f"from the {len(ident.cells)} published periods T_A, T_B of Tables 2–4 "
            f"(RMS relative difference {100 * ident.rms_relative_difference:.1f} %; "
            "pass --c1 to set it)."
        )
    print()
    k = paper.coefficients(**inputs)
    print("Coefficients of (6) at Table 1, by (7)–(10) as printed:")
    print(f"  a = {k.a:.6g}   b = {k.b:.6g}   c = {k.c:.6g}   d = {k.d:.6g}")
    try:
        pts = paper.characteristic_points(**inputs)
        print(
            f"  n = {pts.n:.4g} 1/s, k = {pts.k:.4g} rad/s, φ∞ = {pts.phi_inf:.4g} rad; "
            f"{pts.statement}"
        )
    except UnstableError as err:
        print(f"  {err}")
    print()
    print("Tables 2–4, the paper's value beside the model's (H = |Δz| in m, T in s):")
    print(paper.study(**inputs).format())
    print(
        "The model of (6) has T_B = 2 T_A exactly, the published tables do not, so no c1 "
        "matches every cell; H also depends on d of (10), whose units are mixed as printed."
    )
    if not args.no_figures:
        for path in write_figures(args.out, inputs):
            print(f"wrote {path}")
    return 0
