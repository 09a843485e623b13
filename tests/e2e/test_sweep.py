"""`pursuit sweep run` on a local pool and on a real Dask cluster (a scheduler and two workers,
each its own process on 127.0.0.1): the same rows, each equal to `pursuit sim` of its
scenario; a worker killed mid-sweep loses and duplicates nothing; Ctrl-C keeps what finished
and `--resume` completes it."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
from collections import Counter
from pathlib import Path

import pytest

from services.cli import main
from services.sweep.cases import expand
from services.sweep.executors import LocalPool
from services.sweep.results import read_rows
from services.sweep.sweep_file import load_sweep
from tests.support.processes import Procs, wait_until
from tests.support.sweep import (
    SLOW,
    SMOKE,
    comparable,
    listening_addresses,
    start_dask,
    without_wall_time,
)

pytestmark = pytest.mark.e2e


def _expected_ids(path: Path) -> set[str]:
    return {c.run_id for c in expand(load_sweep(path))}


def test_local_pool_and_dask_cluster_give_the_rows_of_pursuit_sim(
    tmp_path: Path, procs: Procs, free_port: int
) -> None:
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main(["sweep", "run", str(SMOKE), "--out", str(local), "--workers", "2", "--quiet"]) == 0
    address, scheduler, workers = start_dask(procs, free_port, workers=2)
    for process in (scheduler, *workers):
        listening = listening_addresses(process.pid)
        assert listening and all(a.startswith("127.0.0.1:") for a in listening), listening
    assert (
        main(["sweep", "run", str(SMOKE), "--out", str(dask), "--cluster", address, "--quiet"]) == 0
    )

    local_rows = {r["run_id"]: r for r in read_rows(local)}
    dask_rows = {r["run_id"]: r for r in read_rows(dask)}
    assert set(local_rows) == set(dask_rows) == _expected_ids(SMOKE)
    assert len(local_rows) == len(read_rows(local)) == 16
    assert len({r["worker"] for r in dask_rows.values()}) == 2, "both Dask workers ran cases"
    for run_id, row in local_rows.items():
        assert row["error"] is None, row["error"]
        assert comparable(row) == comparable(dask_rows[run_id])

    for run_id, row in local_rows.items():
        scenario = tmp_path / f"{run_id}.yaml"
        scenario.write_text(row["scenario"])
        summary_file = tmp_path / f"{run_id}.json"
        assert main(["sim", str(scenario), "--summary", str(summary_file), "--quiet"]) == 0
        summary = json.loads(summary_file.read_text())
        assert without_wall_time(summary) == without_wall_time(json.loads(row["summary"]))
        assert (row["captured"], row["capture_time"], row["ticks"]) == (
            summary["captured"],
            summary["capture_time"],
            summary["ticks"],
        )
        assert row["collisions"] == sum(r["collisions"] for r in summary["robots"])
        assert summary["end"].startswith(f"{row['end_reason']} ("), summary["end"]


def test_a_worker_killed_mid_sweep_loses_and_duplicates_no_run(
    tmp_path: Path, procs: Procs, free_port: int
) -> None:
    out = tmp_path / "out"
    address, _, workers = start_dask(procs, free_port, workers=2)
    sweep = procs.start("sweep", "sweep", "run", str(SLOW), "--out", str(out), "--cluster", address)
    assert wait_until(lambda: bool(read_rows(out)), 120.0), procs.log("sweep")
    first = read_rows(out)
    assert sweep.poll() is None and len(first) < len(_expected_ids(SLOW)) - 2, "runs remain"
    first_pid = int(first[0]["worker"].rsplit(":", 1)[1])
    # Kill the worker that did not report first: it is in the middle of a run.
    victim = next(w for w in workers if os.getpgid(first_pid) != w.pid)
    victim.signal_group(signal.SIGKILL)
    victim.popen.wait(timeout=10)
    assert sweep.popen.wait(timeout=180) == 0, procs.log("sweep")

    rows = read_rows(out)
    counts = Counter(r["run_id"] for r in rows)
    assert set(counts) == _expected_ids(SLOW)
    assert max(counts.values()) == 1, f"duplicated rows: {counts}"
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]
    by_survivor = [r for r in rows if r["worker"] == first[0]["worker"]]
    assert len(by_survivor) > sum(1 for r in first if r["worker"] == first[0]["worker"]), (
        "the surviving worker took over the remaining runs"
    )


def test_ctrl_c_keeps_the_finished_runs_and_resume_completes_them(
    tmp_path: Path, procs: Procs
) -> None:
    out = tmp_path / "out"
    sweep = procs.start("sweep", "sweep", "run", str(SLOW), "--out", str(out), "--workers", "2")
    assert wait_until(lambda: bool(read_rows(out)), 120.0), procs.log("sweep")
    sweep.signal_group(signal.SIGINT)  # as a terminal's Ctrl-C: the sweep and its workers
    assert sweep.popen.wait(timeout=60) == 130, procs.log("sweep")
    kept = read_rows(out)
    expected = _expected_ids(SLOW)
    assert 1 <= len(kept) < len(expected), "interrupted part-way"
    assert len({r["run_id"] for r in kept}) == len(kept)
    assert "--resume" in procs.log("sweep")

    assert main(["sweep", "run", str(SLOW), "--out", str(out), "--quiet"]) == 2, "needs --resume"
    assert main(["sweep", "run", str(SLOW), "--out", str(out), "--resume", "--quiet"]) == 0
    rows = read_rows(out)
    assert Counter(r["run_id"] for r in rows) == Counter(expected)
    assert {r["run_id"] for r in kept} <= {r["run_id"] for r in rows}


def test_a_local_worker_killed_mid_sweep_loses_and_duplicates_no_run() -> None:
    cases = expand(load_sweep(SLOW))[:4]
    rows: list[dict[str, object]] = []
    killed: list[int] = []

    def on_row(row: dict[str, object]) -> None:
        rows.append(row)
        if not killed:  # the other worker is in the middle of a run
            victim = next(p for p in multiprocessing.active_children() if p.pid != row_pid(row))
            assert victim.pid is not None
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    LocalPool(2).run(cases, on_row, lambda: False, lambda: None)
    assert killed
    counts = Counter(r["run_id"] for r in rows)
    assert set(counts) == {c.run_id for c in cases}
    assert max(counts.values()) == 1, f"duplicated rows: {counts}"
    assert all(r["error"] is None for r in rows), [r["error"] for r in rows]


def row_pid(row: dict[str, object]) -> int:
    return int(str(row["worker"]).rsplit(":", 1)[1])


def test_a_local_cluster_listens_on_loopback_only_and_stops_on_ctrl_c(
    tmp_path: Path, procs: Procs
) -> None:
    out = tmp_path / "out"
    sweep = procs.start(
        "sweep", "sweep", "run", str(SLOW), "--out", str(out), "--local-cluster", "2"
    )
    assert wait_until(lambda: bool(read_rows(out)), 120.0), procs.log("sweep")
    listening = listening_addresses(sweep.pid)
    assert len(listening) >= 3, listening  # the scheduler, and a worker and a nanny each
    assert all(a.startswith("127.0.0.1:") for a in listening), listening
    sweep.signal_group(signal.SIGINT)
    assert sweep.popen.wait(timeout=60) == 130, procs.log("sweep")
    assert "Traceback" not in procs.log("sweep"), procs.log("sweep")
    assert 1 <= len(read_rows(out)) < len(_expected_ids(SLOW))
