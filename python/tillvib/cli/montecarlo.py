"""``tillvib montecarlo CONFIG.toml``: any campaign with every option — runs, seed, shard
size, checkpoint directory, and where it runs (here, a Dask scheduler, or a local Dask
cluster of N worker processes). Writes ``result.npz`` (:meth:`MonteCarloResult.save`),
``report.json`` and ``report.png``."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Any

from tillvib._core import ParameterError
from tillvib.campaign import MODELS
from tillvib.cli.outputs import campaign_outputs, output_dir
from tillvib.config import load_campaign
from tillvib.errors import invalid
from tillvib.report import write_report

#: Seconds to wait for the ``--dask-scheduler`` to answer before giving up.
DASK_CONNECT_TIMEOUT_S = 5.0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "montecarlo",
        help="run a campaign file with every option (shards, checkpoint, Dask)",
        description=__doc__,
    )
    p.add_argument("config", type=Path, help="campaign TOML")
    p.add_argument("--runs", type=int, help="number of runs (overrides the file)")
    p.add_argument("--seed", type=int, help="seed (overrides the file)")
    p.add_argument("--model", choices=MODELS, help="overrides the file")
    p.add_argument("--shard-size", type=int, help="runs per shard")
    p.add_argument(
        "--checkpoint",
        type=Path,
        metavar="DIR",
        help="store finished shards in DIR; run again to resume",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--dask-scheduler",
        metavar="ADDRESS",
        help="run on a dask.distributed cluster (e.g. tcp://host:8786)",
    )
    where.add_argument(
        "--dask-local",
        type=int,
        metavar="N",
        help="start a local dask.distributed cluster of N worker processes",
    )
    campaign_outputs(p)
    p.add_argument("--no-plot", action="store_true", help="skip report.png")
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


@contextlib.contextmanager
def executor_for(args: argparse.Namespace) -> Any:
    """None (run here), or a Dask client's executor, shut down afterwards."""
    if args.dask_scheduler is None and args.dask_local is None:
        yield None
        return

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:
        raise ParameterError(
            "--dask-scheduler/--dask-local need dask.distributed: "
            "python3 -m pip install 'tillvib[distributed]'"
        ) from err
    if args.dask_local is not None:
        if not 1 <= args.dask_local <= 1024:
            raise invalid("--dask-local", args.dask_local, "must be from 1 to 1024 workers")
        with (
            LocalCluster(
                n_workers=args.dask_local,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield client.get_executor()
    else:
        try:
            client = Client(args.dask_scheduler, timeout=DASK_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            # OSError/TimeoutError: nobody answers; ValueError/TypeError: not an address
            raise invalid(
                "--dask-scheduler",
                args.dask_scheduler,
                f"no Dask scheduler answered there within {DASK_CONNECT_TIMEOUT_S:g} s "
                f"({type(err).__name__}); start one (dask scheduler) or give its "
                "address, e.g. tcp://host:8786",
            ) from None
        with client:
            yield client.get_executor()


def handler(args: argparse.Namespace) -> int:
    campaign = load_campaign(args.config)
    output_dir(args.out)
    overrides = {
        key: value
        for key, value in (
            ("runs", args.runs),
            ("seed", args.seed),
            ("model", args.model),
            ("shard_size", args.shard_size),
            ("checkpoint", args.checkpoint),
            ("control", False if args.no_control else None),
            ("step_error", False if args.no_step_error else None),
        )
        if value is not None
    }
    with executor_for(args) as executor:
        result = campaign.run(executor=executor, progress=not args.no_progress, **overrides)
    args.out.mkdir(parents=True, exist_ok=True)
    result.save(args.out / "result.npz")
    text, _ = write_report(result, args.out, source=campaign.source, plot=not args.no_plot)
    print(text)
    wrote = ["result.npz", "report.json"] + ([] if args.no_plot else ["report.png"])
    print(f"\nwrote {', '.join(str(args.out / w) for w in wrote)}")
    return 0
