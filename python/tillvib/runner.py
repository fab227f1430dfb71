"""The one runner of every campaign kind: shards, executors, checkpoint and resume,
retries, progress, Ctrl-C and the memory budget, written once.

A campaign's runs are split into shards (ranges of run indices) and run here (the
engine using every core) or on any :class:`concurrent.futures.Executor` (a
``dask.distributed`` client's ``get_executor()`` included); each finished shard is
optionally stored in a checkpoint directory (:mod:`tillvib.checkpoint`), so that a
campaign called again with the same parameters resumes. What a shard computes and how
shards merge is the *kind*'s (:class:`Kind`): :mod:`tillvib.montecarlo`'s statistics
table, :mod:`tillvib.tails`' threshold crossings and weights. Every run depends only on
(seed, run), so the merged result is bit-identical whatever the shard size, the
executor, the number of workers or an interruption. The engine set-up is built once
per worker process per campaign (:meth:`tillvib.Campaign.engine`), not once per shard.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tillvib import _core
from tillvib import validate as check
from tillvib._core import TillvibError
from tillvib.campaign import Campaign
from tillvib.checkpoint import Checkpoint, canonical, missing_ranges
from tillvib.errors import invalid

__all__ = ["SHARD_RETRIES", "Kind", "Outcome", "default_shard_size", "run"]

#: How often a shard whose future fails in the executor (not in the model) is run again.
SHARD_RETRIES = 3

Shard = dict[str, np.ndarray]


class Kind(Protocol):
    """What a campaign computes: one shard's arrays (plain numpy, picklable, one row per
    run where they are per run) and the parameters beyond the campaign's that decide
    them. A kind is a small frozen, picklable object (Dask ships it with each shard)."""

    @property
    def name(self) -> str:
        """The progress bar's label."""
        ...

    @property
    def row_bytes(self) -> int:
        """Bytes each run's share of the merged result takes (the memory budget)."""
        ...

    def parameters(self, campaign: Campaign) -> dict[str, Any]:
        """Every parameter that decides the numbers (what a checkpoint checks)."""
        ...

    def shard(
        self,
        campaign: Campaign,
        start: int,
        stop: int,
        progress: Callable[[int], object] | None,
    ) -> Shard:
        """Runs [start, stop) of ``campaign``."""
        ...


@dataclass(frozen=True)
class Outcome:
    """The shards of a finished campaign, in run order, and how it ran."""

    shards: list[tuple[int, int, Shard]]
    parameters: dict[str, Any]
    wall_time: float
    """Wall time of this call, s."""
    computed_runs: int
    """Runs this call computed (the others were resumed from a checkpoint)."""


def default_shard_size(runs: int) -> int:
    """Shards of 64 runs, or ~1 % of the campaign if that is larger (at most 10 000):
    small enough for a progress bar and little lost work on interruption, large enough
    that the per-shard overhead (pickling, one file) is negligible."""
    return max(1, min(runs, max(64, min(10_000, math.ceil(runs / 100)))))


def _run_shard(kind: Kind, campaign: Campaign, start: int, stop: int) -> Shard:
    """One shard, as an executor runs it."""
    return kind.shard(campaign, start, stop, None)


def progress_bar(total: int, initial: int, enabled: bool, desc: str) -> Any:
    """A tqdm bar on stderr when it is a terminal (else disabled)."""
    from tqdm.auto import tqdm

    show = bool(enabled) and sys.stderr.isatty()
    return tqdm(
        total=total,
        initial=initial,
        unit="run",
        desc=desc,
        disable=not show,
        dynamic_ncols=True,
        smoothing=0.05,
    )


def check_options(
    executor: concurrent.futures.Executor | None,
    shard_size: int | None,
    checkpoint: str | os.PathLike[str] | None,
    progress: bool,
) -> bool:
    """The runner's own options, checked before anything runs; ``progress`` as a bool."""
    if shard_size is not None:
        check.integer("shard_size", shard_size, 1, check.MAX_INDEX)
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise invalid(
            "executor",
            executor,
            "has no submit(): give a concurrent.futures.Executor, e.g. "
            "dask.distributed.Client(...).get_executor(), or None",
        )
    if checkpoint is not None:
        check.path("checkpoint", checkpoint)
    return check.flag("progress", progress)


def run(
    campaign: Campaign,
    kind: Kind,
    *,
    executor: concurrent.futures.Executor | None = None,
    shard_size: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> Outcome:
    """Runs every run of ``campaign`` as shards of ``kind`` and returns them in run
    order. ``executor``: run the shards on any :class:`concurrent.futures.Executor`;
    ``None`` runs them here. ``shard_size``: runs per shard (default
    :func:`default_shard_size`). ``checkpoint``: a directory where every finished shard
    is stored; calling again with the same parameters resumes. A shard whose future
    fails in the executor's machinery (a lost worker, a broken connection) is run
    again, up to :data:`SHARD_RETRIES` times; a model error (:class:`tillvib.TillvibError`)
    or Ctrl-C is raised after every shard that finished is kept (and checkpointed)."""
    progress = check_options(executor, shard_size, checkpoint, progress)
    runs = campaign.runs
    # the shards' results and their merged copy, before a single run is made
    _core.check_memory(
        "runs", runs, 2.0 * runs * kind.row_bytes, f"the {kind.name} campaign's per-run table"
    )
    size = default_shard_size(runs) if shard_size is None else int(shard_size)
    parameters = canonical(kind.parameters(campaign))
    store = Checkpoint(checkpoint, parameters) if checkpoint is not None else None
    shards: list[tuple[int, int, Shard]] = []
    try:
        if store is not None:
            shards = store.load_finished(runs)
        resumed = sum(stop - start for start, stop, _ in shards)
        todo = missing_ranges(runs, [(a, b) for a, b, _ in shards], size)

        def finish(start: int, stop: int, shard: Shard) -> None:
            if store is not None:
                store.write(start, stop, shard)
            shards.append((start, stop, shard))

        began = time.perf_counter()
        with progress_bar(runs, resumed, progress, kind.name) as bar:
            if executor is None:
                for start, stop in todo:
                    finish(start, stop, kind.shard(campaign, start, stop, bar.update))
            else:
                _on_executor(executor, kind, campaign, todo, finish, bar.update)
        wall_time = time.perf_counter() - began
    finally:
        if store is not None:
            store.close()  # the directory is free for the next campaign
    shards.sort(key=lambda s: s[0])
    cursor = 0
    for start, stop, _ in shards:
        if start != cursor:
            raise RuntimeError(f"shards do not tile the runs: a gap or overlap at run {cursor}")
        cursor = stop
    if cursor != runs:
        raise RuntimeError(f"shards end at run {cursor}, the campaign has {runs} runs")
    return Outcome(shards, parameters, wall_time, runs - resumed)


def _on_executor(
    executor: concurrent.futures.Executor,
    kind: Kind,
    campaign: Campaign,
    todo: list[tuple[int, int]],
    finish: Callable[[int, int, Shard], None],
    update: Callable[[int], object],
) -> None:
    pending = {executor.submit(_run_shard, kind, campaign, a, b): (a, b, 0) for a, b in todo}
    try:
        while pending:
            done, _ = concurrent.futures.wait(
                pending, return_when=concurrent.futures.FIRST_COMPLETED
            )
            failure: BaseException | None = None
            # every shard that finished is kept before an error of another is raised,
            # whatever order the futures completed in
            for future in sorted(done, key=lambda f: pending[f][0]):
                start, stop, tries = pending.pop(future)
                try:
                    shard = future.result()
                except TillvibError as err:
                    failure = failure or err
                    continue
                except Exception as err:
                    if tries >= SHARD_RETRIES:
                        failure = failure or err
                        continue
                    again = executor.submit(_run_shard, kind, campaign, start, stop)
                    pending[again] = (start, stop, tries + 1)
                    continue
                except BaseException as err:  # KeyboardInterrupt in a worker
                    failure = failure or err
                    continue
                finish(start, stop, shard)
                update(stop - start)
            if failure is not None:
                raise failure
    finally:
        for future in pending:
            future.cancel()
