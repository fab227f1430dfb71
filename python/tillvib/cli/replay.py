"""``tillvib replay SOURCE --run N | --worst rms|max``: replays one run of a campaign —
a saved result (``result.npz`` of ``tillvib montecarlo``) or a campaign file (``.toml``,
whose campaign is run first) — prints its statistics beside the campaign's row (they
are equal bit for bit), and writes its animation (``--animate run.gif`` or ``.mp4``)
and its time series (``--plot run.png``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from tillvib import validate as check
from tillvib.cli.outputs import output_file
from tillvib.config import load_campaign
from tillvib.errors import invalid
from tillvib.montecarlo import MonteCarloResult
from tillvib.simulate import STATISTICS

#: ``--worst`` choices and the per-run statistic each ranks the runs by.
WORST = {"rms": "rms_depth_deviation", "max": "max_abs_depth_deviation"}


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "replay",
        help="replay one run of a campaign (saved result or TOML): statistics, animation",
        description=__doc__,
    )
    p.add_argument("source", type=Path, help="a saved result (.npz) or a campaign file (.toml)")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--run", type=int, metavar="N", help="the run to replay")
    which.add_argument(
        "--worst",
        choices=tuple(WORST),
        help="replay the run with the largest RMS or largest |Δh| of the campaign",
    )
    p.add_argument(
        "--animate",
        type=Path,
        metavar="FILE",
        help="write the animation (.gif, or .mp4 with ffmpeg)",
    )
    p.add_argument("--plot", type=Path, metavar="FILE", help="write the time series (PNG)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    p.add_argument(
        "--start", type=float, help="first time animated, s (default: the end of the warm-up)"
    )
    p.add_argument("--window", type=float, default=10.0, help="seconds animated (default 10)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=handler)


def load_result(source: Path, run: int | None, progress: bool) -> Any:
    """The campaign's :class:`tillvib.MonteCarloResult`: read from ``.npz``, or computed
    from a ``.toml`` campaign file — after ``run`` (if given) is checked against the
    file's number of runs, so that a bad run costs no campaign."""

    suffix = source.suffix.lower()
    if suffix == ".npz":
        result = MonteCarloResult.load(source)
        if run is not None:
            pick_run(result.runs, run)
        return result
    if suffix == ".toml":
        campaign = load_campaign(source)
        if run is not None:
            pick_run(campaign.runs, run)
        return campaign.run(progress=progress)
    raise invalid(
        "source",
        str(source),
        "give a saved result (.npz, from tillvib montecarlo) or a campaign file (.toml)",
    )


def pick_run(runs: int, run: int | None, table: Any = None, worst: str | None = None) -> int:
    """The run asked for: ``run`` checked against the campaign's ``runs``, or the run with
    the largest ``WORST[worst]`` of ``table`` (the first of equals)."""

    if worst is not None:
        return int(np.argmax(table[WORST[worst]]))
    return check.integer("--run", run, 0, runs - 1)


def _shown(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return "[" + ", ".join(repr(float(v)) for v in value.ravel()) + "]"
    return repr(value.item() if isinstance(value, np.generic) else value)


def compare(replayed: dict[str, Any], row: dict[str, Any]) -> tuple[str, bool]:
    """The statistics of the replay beside the campaign's row, and whether every one is
    equal bit for bit."""

    width = max(len(s.name) for s in STATISTICS)
    lines = [f"{'statistic':<{width}}  {'unit':<5}  {'replay':<44}  campaign row"]
    same = True
    for s in STATISTICS:
        a, b = np.asarray(replayed[s.name]), np.asarray(row[s.name])
        equal = a.shape == b.shape and a.tobytes() == b.tobytes()
        same &= equal
        mark = "" if equal else "   <- differs"
        lines.append(
            f"{s.name:<{width}}  {s.unit:<5}  {_shown(replayed[s.name]):<44}  "
            f"{_shown(row[s.name])}{mark}"
        )
    return "\n".join(lines), same


def handler(args: argparse.Namespace) -> int:
    import sys

    # the outputs are checked before the campaign is read or run
    for option, path in (("--animate", args.animate), ("--plot", args.plot)):
        if path is not None:
            output_file(path, option)
    if args.animate is not None and args.animate.suffix.lower() not in (".gif", ".mp4"):
        raise invalid("--animate", str(args.animate), "must end in .gif or .mp4")
    fps = check.number("--fps", args.fps, positive=True)
    window = check.number("--window", args.window, positive=True)
    start = None if args.start is None else check.number("--start", args.start, minimum=0.0)
    result = load_result(args.source, None if args.worst else args.run, not args.no_progress)
    run = pick_run(result.runs, args.run, result.table, args.worst)
    trace = result.replay(run)
    how = f", the worst by {WORST[args.worst]}" if args.worst else ""
    print(f"run {run} of {result.runs} (seed {result.seed}){how}: {args.source}")
    text, same = compare(trace.stats(), result.row(run))
    print(text)
    if args.animate is not None:
        trace.animate(args.animate, fps=fps, start=start, duration=window)
        print(f"wrote {args.animate}")
    if args.plot is not None:
        import matplotlib.pyplot as plt

        plt.close(trace.plot(str(args.plot)))
        print(f"wrote {args.plot}")
    if not same:
        print(
            f"tillvib replay: the replay differs from the campaign's row (the result was "
            f"saved by tillvib {result.version}); the statistics above are this version's",
            file=sys.stderr,
        )
        return 1
    print("the replay's statistics equal the campaign's row bit for bit")
    return 0
