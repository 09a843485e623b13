"""`pursuit bench sweep`: runs/s of `pursuit sweep` on 1 and 2 local workers and on a local Dask
cluster, and the cost of a run in a sweep against a bare `simulate` call of the same scenario.

The cases are `sweeps/bench.yaml`: runs of equal cost (a fixed number of ticks, checked), so the
baseline measured first in this process, one run after another, is the cost of each of them;
two processes of such bare calls side by side show what the machine itself gives two workers.
The 1-worker figure is given whole (the pool's start-up included) and in steady state (the
interval between two finished runs, which is what one run costs the sweep). Scaling is the
2-worker rate over the 1-worker rate; on a machine shared with other work it can only be lower
than the number of idle cores allows.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from services.runtime.children import pursuit_argv
from services.sim.command import simulate
from services.sweep.cases import Case, expand
from services.sweep.executors import DaskCluster, Executor, LocalPool
from services.sweep.run_case import Row
from services.sweep.sweep_file import load_sweep
from sim_world.scenario import scenario_from_yaml

BENCH_SWEEP = Path(__file__).resolve().parents[2] / "sweeps" / "bench.yaml"


@dataclass(frozen=True)
class SweepBenchOptions:
    sweep: Path = BENCH_SWEEP
    runs: int = 16
    dask: bool = True


@dataclass(frozen=True)
class Timing:
    wall: float
    """s, from the first submission to the last row"""
    finished: list[float]
    """s since the start, when each row arrived"""
    rows: list[Row]

    def in_worker_extra(self) -> float:
        """s per run spent on the worker outside `simulate` (reading the scenario, the row),
        median: both times are taken on the worker, so other load on the machine cancels."""
        return statistics.median(r["wall_time"] - r["sim_wall_time"] for r in self.rows)

    def gap_between_runs(self) -> float:
        """s from one row's arrival to the next, less the next run's own time on the worker:
        what the pool adds between two runs (submission, pickling, the result's way back),
        median. Meaningful with one worker, which runs the cases back to back."""
        gaps = [
            later - earlier - row["wall_time"]
            for earlier, later, row in zip(
                self.finished, self.finished[1:], self.rows[1:], strict=False
            )
        ]
        return max(0.0, statistics.median(gaps)) if gaps else 0.0

    def busy_workers(self) -> float:
        """Σ run time on the workers / elapsed: how many workers were kept busy on average
        (what the sweep controls; the machine's other load slows each run instead)."""
        return sum(r["wall_time"] for r in self.rows) / self.wall

    def simulate_time(self) -> float:
        """s, median time of the `simulate` call itself on the worker"""
        return statistics.median(r["sim_wall_time"] for r in self.rows)

    @property
    def rate(self) -> float:
        return len(self.finished) / self.wall

    def steady_per_run(self) -> float:
        gaps = [b - a for a, b in zip(self.finished, self.finished[1:], strict=False)]
        return statistics.median(gaps) if gaps else self.wall


def time_executor(executor: Executor, cases: Sequence[Case]) -> Timing:
    finished: list[float] = []
    failed: list[str] = []
    rows: list[Row] = []
    started = time.perf_counter()

    def on_row(row: Row) -> None:
        finished.append(time.perf_counter() - started)
        rows.append(row)
        if row.get("error"):
            failed.append(str(row["error"]))

    executor.run(cases, on_row, lambda: False, lambda: None)
    if failed or len(finished) != len(cases):
        raise RuntimeError(f"benchmark runs failed: {failed[:3]}")
    return Timing(time.perf_counter() - started, finished, rows)


def bare_runs(cases: Sequence[Case]) -> list[float]:
    """s per case: `simulate` of its scenario in this process, as `pursuit sim` calls it. Raises
    when the cases are not of equal cost (a run that ends early would make the baseline lie)."""
    times = []
    ticks = set()
    for case in cases:
        scenario = scenario_from_yaml(case.scenario_yaml)
        t0 = time.perf_counter()
        result = simulate(scenario)
        times.append(time.perf_counter() - t0)
        ticks.add(result.world.tick)
    if len(ticks) > 1:
        raise RuntimeError(f"benchmark cases of unequal length: {sorted(ticks)} ticks")
    return times


def _bare_in_process(cases: Sequence[Case]) -> None:
    bare_runs(cases)


def bare_side_by_side(cases: Sequence[Case]) -> float:
    """runs/s of two spawned processes running half the cases each with bare `simulate`
    calls: what the machine itself allows two workers (start-up excluded)."""
    context = multiprocessing.get_context("spawn")
    half = len(cases) // 2
    warm = [context.Process(target=_bare_in_process, args=([],)) for _ in range(2)]
    for process in warm:
        process.start()
    for process in warm:
        process.join()
    processes = [
        context.Process(target=_bare_in_process, args=(part,))
        for part in (cases[:half], cases[half : 2 * half])
    ]
    t0 = time.perf_counter()
    for process in processes:
        process.start()
    for process in processes:
        process.join()
    wall = time.perf_counter() - t0
    if any(process.exitcode != 0 for process in processes):
        raise RuntimeError("a side-by-side baseline process failed")
    return 2 * half / wall


def pursuit_sim_process(case: Case) -> float:
    """s for one `pursuit sim FILE --quiet` process: what a shell loop pays per run."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "case.yaml"
        path.write_text(case.scenario_yaml)
        t0 = time.perf_counter()
        subprocess.run([*pursuit_argv("sim", str(path), "--quiet")], check=True)
        return time.perf_counter() - t0


def measure(options: SweepBenchOptions, say: Callable[[str], None] = print) -> None:
    cases = expand(load_sweep(options.sweep))[: options.runs]
    n = len(cases)
    bare = bare_runs(cases)
    per_bare = statistics.median(bare)
    say(
        f"bare simulate(), {n} runs one after another: {per_bare:.3f} s per run, median "
        f"(baseline; {min(bare):.3f} to {max(bare):.3f} s)"
    )
    process = pursuit_sim_process(cases[0])
    say(f"one `pursuit sim` process per run: {process:.3f} s ({process / per_bare:.2f}x baseline)")
    side = bare_side_by_side(cases)
    say(
        f"two processes of bare simulate() calls side by side: {side:.3f} runs/s = "
        f"x{side * per_bare:.2f} one process (what this machine allows two workers now)"
    )

    one = time_executor(LocalPool(1), cases)
    steady = one.steady_per_run()
    sim = one.simulate_time()
    extra = one.in_worker_extra()
    gap = one.gap_between_runs()
    say(
        f"sweep, 1 local worker: {one.rate:.3f} runs/s; per run {one.wall / n:.3f} s with the "
        f"pool's start-up, {steady:.3f} s steady ({100 * (steady / per_bare - 1):+.1f} % over "
        f"baseline)"
    )
    say(
        f"  per-run overhead against the same simulate() call on the worker ({sim:.3f} s): "
        f"{1e3 * extra:.1f} ms on the worker + {1e3 * gap:.1f} ms between runs = "
        f"{100 * (extra + gap) / sim:.2f} % (target <= 5 %)"
    )
    two = time_executor(LocalPool(2), cases)
    say(
        f"sweep, 2 local workers: {two.rate:.3f} runs/s = x{two.rate / one.rate:.2f} the "
        f"1-worker rate (target x1.8 on 2 idle cores; the machine's own side-by-side figure "
        f"above: x{side * per_bare:.2f}); {two.busy_workers():.2f} of 2 workers busy on "
        f"average (1 worker: {one.busy_workers():.2f})"
    )
    say(
        f"  2 workers against the two bare processes side by side: x{two.rate / side:.2f} "
        f"(1.00: the sweep adds nothing to what the machine gives two processes)"
    )
    if options.dask:
        dask = time_executor(DaskCluster(None, 2), cases)
        say(
            f"sweep, local Dask cluster of 2 workers: {dask.rate:.3f} runs/s "
            f"(x{dask.rate / one.rate:.2f} the 1-worker pool; cluster start-up included)"
        )


def bench(args: argparse.Namespace) -> int:
    measure(SweepBenchOptions(runs=4 if args.quick else 16))
    return 0
