"""One case, run where an executor puts it (a pool process or a Dask worker): the case's
scenario read back from its YAML text exactly as `pursuit sim FILE` reads a file, then the same
`simulate` call `pursuit sim` makes, so a row holds what `pursuit sim` of its scenario reports.

A run that raises becomes a row with its error: a failure is a row, never a lost one.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Callable
from typing import Any

from services.sim.command import SimResult, simulate
from services.sweep.cases import Case
from sim_world.scenario import scenario_from_yaml

Row = dict[str, Any]


def _never() -> bool:
    return False


def run_case(case: Case, should_stop: Callable[[], bool] = _never) -> Row | None:
    """The results row of `case` (see `results.SCHEMA`), or None when `should_stop` ended the
    run before its end condition (an unfinished run is no result)."""
    started = time.perf_counter()
    row = case_row(case)
    try:
        scenario = scenario_from_yaml(case.scenario_yaml, f"run {case.run_id}")
        result = simulate(scenario, should_stop=should_stop)
        if should_stop() and not result.world.done:
            return None
        row.update(outcome(result))
    except Exception as exc:  # any failure of a run is reported in its row, whatever it is
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_time"] = time.perf_counter() - started
    return row


def case_row(case: Case, error: str | None = None) -> Row:
    """The columns a row has before (or without) its run: what the case is, where it runs."""
    return {
        "run_id": case.run_id,
        "index": case.index,
        "draw": case.draw,
        "sweep": case.sweep,
        "params": json.dumps(case.params, sort_keys=True),
        **case.columns,
        "scenario": case.scenario_yaml,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "error": error,
    }


def outcome(result: SimResult) -> Row:
    """The measured columns of a finished run: from `pursuit sim`'s summary, plus the time in
    avoidance from the run's trace of modes."""
    summary = result.summary
    robots = summary["robots"]
    clearances = [r["min_clearance"] for r in robots if r["min_clearance"] is not None]
    paths = [float(r["path_length"]) for r in robots]
    first = summary["captured_by"][0] if summary["captured_by"] else None
    return {
        "captured": bool(summary["captured"]),
        "capture_time": summary["capture_time"],
        "captured_by": first,
        "sim_time": float(summary["sim_time"]),
        "ticks": int(summary["ticks"]),
        "end_reason": result.world.end_reason,
        "path_length": sum(paths) / len(paths),
        "path_length_capturer": next(
            (float(r["path_length"]) for r in robots if r["id"] == first), None
        ),
        "min_clearance": min(clearances) if clearances else None,
        "collisions": sum(int(r["collisions"]) for r in robots),
        "time_in_avoidance": avoidance_time(result),
        "sim_wall_time": float(summary["wall_time"]),
        "summary": json.dumps(summary, sort_keys=True),
    }


def avoidance_time(result: SimResult) -> float:
    """Mean over the robots of the sim time (s) spent in avoidance mode, from the trace: each
    sample but the final one stands for the `every` ticks that follow it (0.1 s at the default
    10 ticks of 0.01 s). The trace is what `pursuit sim` records anyway, so measuring costs the
    run nothing."""
    trace = result.trace
    samples = trace.modes[:-1]
    if not samples or not samples[0]:
        return 0.0
    per_sample = trace.every * result.world.scenario.dt
    total = sum(modes.count("avoidance") for modes in samples)
    return per_sample * total / len(samples[0])
