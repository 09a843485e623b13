"""`pursuit sweep run` below its flags: expand the sweep, skip what the results directory
already holds (`resume`), run the rest on the chosen executor with a progress bar, write every
row as it comes."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from services.sweep.cases import expand
from services.sweep.executors import DaskCluster, Executor, LocalPool
from services.sweep.results import ResultWriter, finished_run_ids, prepare
from services.sweep.run_case import Row
from services.sweep.sweep_file import load_sweep


@dataclass(frozen=True)
class RunOptions:
    sweep: Path
    out: Path
    workers: int
    """local processes (without `cluster` and `local_cluster`)"""
    cluster: str | None = None
    """address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786"""
    local_cluster: int | None = None
    """workers of a one-machine Dask cluster started for the sweep"""
    resume: bool = False
    retry_failed: bool = False
    """with `resume`: run again the runs whose row holds an error"""
    progress: bool = True


@dataclass(frozen=True)
class Outcome:
    cases: int
    skipped: int
    """already in the results directory (resume)"""
    finished: int
    failed: int
    """finished runs whose row holds an error"""
    wall_time: float
    """s, running the runs (expansion and set-up excluded)"""

    @property
    def complete(self) -> bool:
        return self.skipped + self.finished == self.cases


def executor_for(options: RunOptions) -> Executor:
    if options.cluster is not None:
        return DaskCluster(options.cluster)
    if options.local_cluster is not None:
        return DaskCluster(None, options.local_cluster)
    return LocalPool(options.workers)


def run_sweep(options: RunOptions, should_stop: Callable[[], bool]) -> Outcome:
    """Run the sweep of `options` into `options.out`; raises `SweepError` for a bad sweep file
    or results directory before anything runs."""
    sweep = load_sweep(options.sweep)
    cases = expand(sweep)
    prepare(options.out, sweep.spec.name, options.sweep.read_text(), options.resume)
    done = (
        finished_run_ids(options.out, with_errors=not options.retry_failed)
        if options.resume
        else set()
    )
    todo = [c for c in cases if c.run_id not in done]
    executor = executor_for(options)
    if options.progress:
        print(
            f"pursuit sweep: {sweep.spec.name}: {len(cases)} runs, {len(cases) - len(todo)} "
            f"already in {options.out}, {len(todo)} to run on {executor.describe()}",
            file=sys.stderr,
        )
    failed = finished = 0
    started = time.perf_counter()
    with (
        ResultWriter(options.out) as writer,
        tqdm(
            total=len(todo),
            unit="run",
            file=sys.stderr,
            disable=None if options.progress else True,
            dynamic_ncols=True,
            smoothing=0.05,
        ) as bar,
    ):

        def on_row(row: Row) -> None:
            nonlocal failed, finished
            writer.add(row)
            finished += 1
            if row.get("error") is not None:
                failed += 1
                bar.set_postfix(failed=failed, refresh=False)
            bar.update(1)

        bar.set_postfix(failed=0, refresh=False)
        if todo:
            executor.run(todo, on_row, should_stop, writer.tick)
    return Outcome(
        cases=len(cases),
        skipped=len(cases) - len(todo),
        finished=finished,
        failed=failed,
        wall_time=time.perf_counter() - started,
    )
