"""Helpers for the sweep tests: a real Dask scheduler and workers as separate processes on
127.0.0.1, and rows compared without what differs between machines (wall times, worker)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from services.runtime.children import Child
from tests.support.processes import REPO, Procs

SMOKE = REPO / "sweeps" / "smoke.yaml"
SLOW = REPO / "tests" / "data" / "sweeps" / "slow.yaml"
MACHINE_COLUMNS = ("wall_time", "sim_wall_time", "worker", "summary")


def dask_argv(*args: str) -> list[str]:
    """The `dask` command of this interpreter's environment."""
    return [str(Path(sys.executable).parent / "dask"), *args]


def start_dask(procs: Procs, port: int, workers: int) -> tuple[str, Child, list[Child]]:
    """A scheduler on 127.0.0.1:`port` (no dashboard) and `workers` one-thread workers, each
    its own `dask worker` process group; returns (address, scheduler, workers) once every
    worker has joined."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{port}"
    scheduler = _start(
        procs,
        "scheduler",
        dask_argv("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"),
    )
    started = [
        _start(
            procs,
            f"worker{k}",
            dask_argv(
                "worker",
                address,
                "--host",
                "127.0.0.1",
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--name",
                f"w{k}",
            ),
        )
        for k in range(workers)
    ]
    with Client(address, timeout="30s") as client:
        client.wait_for_workers(workers, timeout=60)
    return address, scheduler, started


def _start(procs: Procs, name: str, argv: list[str]) -> Child:
    log = (procs.logs / f"{name}.log").open("wb")
    try:
        child = procs.children.start(name, argv, stdout=log, stderr=log, cwd=REPO)
    finally:
        log.close()
    procs.started.append(child)
    return child


def comparable(row: dict[str, Any]) -> dict[str, Any]:
    """A row without its machine-dependent columns, its summary without the wall time."""
    out = {k: v for k, v in row.items() if k not in MACHINE_COLUMNS}
    if row.get("summary") is not None:
        out["summary"] = without_wall_time(json.loads(row["summary"]))
    return out


def without_wall_time(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k != "wall_time"}
