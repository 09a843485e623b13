"""Helpers for the sweep tests: a real Dask scheduler and workers as separate processes on
127.0.0.1, and rows compared without what differs between machines (wall times, worker)."""

from __future__ import annotations

import ipaddress
import json
import os
import sys
from pathlib import Path
from typing import Any

from services.runtime.children import Child
from tests.support.processes import REPO, Procs

SMOKE = REPO / "sweeps" / "smoke.yaml"
SLOW = REPO / "tests" / "data" / "sweeps" / "slow.yaml"
NO_DASHBOARD = ("--no-dashboard", "--dashboard-address", "127.0.0.1:0")
"""`--no-dashboard` alone still leaves an HTTP server on 0.0.0.0 (8787 for the scheduler)."""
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
        dask_argv("scheduler", "--host", "127.0.0.1", "--port", str(port), *NO_DASHBOARD),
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
                *NO_DASHBOARD,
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
    """A summary without its wall time, nor the sentence `pursuit sim` adds on how the run
    ended (`end`; a row has the reason itself in `end_reason`)."""
    return {k: v for k, v in summary.items() if k not in ("wall_time", "end")}


def listening_addresses(pgid: int) -> set[str]:
    """'ip:port' of every TCP socket listening in process group `pgid` (from /proc)."""
    inodes: dict[str, str] = {}
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state == "0A":  # LISTEN
                inodes[inode] = _address(local, width)
    found = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if os.getpgid(int(proc.name)) != pgid:
                continue
            links = [os.readlink(fd) for fd in (proc / "fd").iterdir()]
        except OSError:
            continue
        for link in links:
            if link.startswith("socket:[") and link[8:-1] in inodes:
                found.add(inodes[link[8:-1]])
    return found


def _address(hex_address: str, width: int) -> str:
    ip_hex, port_hex = hex_address.split(":")
    port = int(port_hex, 16)
    if width == 8:  # IPv4, little-endian
        ip = ".".join(str(b) for b in bytes.fromhex(ip_hex)[::-1])
    else:
        words = [bytes.fromhex(ip_hex[k : k + 8])[::-1].hex() for k in range(0, 32, 8)]
        ip = str(ipaddress.IPv6Address(bytes.fromhex("".join(words))))
    return f"{ip}:{port}"
