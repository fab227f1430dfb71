"""``tillvib run [CONFIG.toml]``: the main job. Runs a Monte-Carlo campaign (by default
the built-in one: row-unit preset, ISO 8608 class C, 12 km/h, 1000 runs of 30 s,
nonlinear), prints the report and writes ``report.json`` and ``report.png``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tillvib.cli.outputs import campaign_outputs, output_dir
from tillvib.config import default_campaign, load_campaign
from tillvib.files import atomic_write
from tillvib.report import write_report
from tillvib.tails import tail_campaign
from tillvib.validate import tail_runs

if TYPE_CHECKING:
    from tillvib.config import Campaign


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a Monte-Carlo campaign (the built-in default without a file) and report it",
        description=__doc__,
    )
    p.add_argument("config", nargs="?", type=Path, help="campaign TOML (default: built-in)")
    campaign_outputs(p)
    p.add_argument(
        "--tails",
        type=int,
        nargs="?",
        const=1000,
        default=None,
        metavar="RUNS",
        help="also estimate the exceedance curve P(|Δh| > a) down to 1e-6 by importance sampling "
        "over RUNS runs (default 1000): tails.json, tails.png and a 'tails' section in report.json",
    )
    p.add_argument(
        "--no-control",
        action="store_true",
        help="no control variates (the linear model beside each nonlinear run)",
    )
    p.add_argument(
        "--no-step-error",
        action="store_true",
        help="no step-error check (the first runs again at half the step, tillvib.step_check)",
    )
    p.set_defaults(func=handler)


def load(config: Path | None) -> Campaign:
    return default_campaign() if config is None else load_campaign(config)


def handler(args: argparse.Namespace) -> int:
    campaign = load(args.config)
    if args.tails is not None:  # before the main campaign runs
        tail_runs("--tails", args.tails)
    output_dir(args.out)
    overrides: dict[str, Any] = {"control": False} if args.no_control else {}
    if args.no_step_error:
        overrides["step_error"] = False
    result = campaign.run(progress=not args.no_progress, **overrides)
    text, report = write_report(result, args.out, source=campaign.source)
    print(text)
    print(f"\nwrote {args.out / 'report.json'} and {args.out / 'report.png'}")
    if args.tails is not None:
        write_tails(campaign, args.tails, args.out, report, progress=not args.no_progress)
    return 0


def write_tails(
    campaign: Campaign, runs: int, out: Path, report: dict[str, object], progress: bool
) -> None:
    """The campaign's exceedance curve by importance sampling (docs/model.md §4.10)."""
    import json

    import matplotlib.pyplot as plt

    tails = tail_campaign(campaign.replace(runs=runs), progress=progress)
    print("\n" + tails.summary())
    report["tails"] = tails.to_dict()

    for name, doc in (("report.json", report), ("tails.json", tails.to_dict())):
        data = (json.dumps(doc, indent=2) + "\n").encode("utf-8")

        def write(fh: Any, data: bytes = data) -> None:
            fh.write(data)

        atomic_write(out / name, write, what=name)
    plt.close(tails.plot(out / "tails.png"))
    print(f"wrote {out / 'tails.json'} and {out / 'tails.png'}")
