"""Real-time mode and its faults, with real processes on 127.0.0.1: 20 agent processes chase
the goal on the wall clock; an agent killed with SIGKILL stops its robot while the others go
on; an agent that joins late gets the map and steers."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from services.world.runner import LATE_TICKS_KEPT
from tests.support.processes import REPO, Observers, Procs, wait_until

pytestmark = pytest.mark.e2e

SMALL = REPO / "tests" / "data" / "e2e-small.yaml"


def world_args(endpoint: str, scenario: Path, summary: Path, *extra: str) -> list[str]:
    return [
        "world", str(scenario), "--mode", "realtime", "--listen", endpoint,
        "--summary", str(summary), *extra,
    ]  # fmt: skip


def test_twenty_agent_processes_capture_in_real_time(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    summary = tmp_path / "rt.json"
    child = procs.start(
        "up", "up", str(REPO / "scenarios" / "swarm-20.yaml"), "--mode", "realtime",
        "--time-scale", "2", "--port", str(free_port), "--summary", str(summary), "--quiet",
    )  # fmt: skip
    assert procs.wait(child, timeout=120) == 0, procs.log("up")
    got = json.loads(summary.read_text())
    assert got["captured"]
    net = got["network"]
    assert len(net["commands_by_robot"]) == 20
    assert all(n > 0 for n in net["commands_by_robot"].values()), net["commands_by_robot"]
    assert net["realtime_ticks"] > 0
    assert net["steps_per_tick"] == 2  # 50 Hz control on a 0.01 s physics step


def test_killed_agent_stops_its_robot_and_the_others_go_on(
    procs: Procs, endpoint: str, observers: Observers, tmp_path: Path
) -> None:
    summary = tmp_path / "kill.json"
    timeout = 0.3
    world = procs.start(
        "world",
        *world_args(
            endpoint, SMALL, summary, "--time-scale", "2", "--command-timeout", str(timeout)
        ),
        stop_signal=signal.SIGINT,
    )
    agents = {
        rid: procs.start(f"agent-{rid}", "agent", "--robot", rid, "--connect", endpoint)
        for rid in ("r0", "r1", "r2")
    }
    observer = observers.connect()
    observer.wait_ticking()
    time.sleep(1.0)
    assert observer.robot("r0")["twist"]["v"] > 0
    agents["r0"].popen.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    lost = observer.wait_event("agent_lost", "r0", timeout=5)
    stopped = observer.wait_event("robot_stopped", "r0", timeout=5)
    assert lost - killed < 1.5
    assert stopped - killed < timeout + 0.5  # the command timeout plus a wall tick or two
    time.sleep(0.5)
    assert observer.robot("r0")["twist"]["v"] == 0.0
    assert observer.robot("r1")["twist"]["v"] > 0.0
    assert observer.robot("r2")["twist"]["v"] > 0.0
    world.popen.send_signal(signal.SIGINT)
    assert procs.wait(world, timeout=20) == 130, procs.log("world")
    got = json.loads(summary.read_text())
    r0 = next(r for r in got["robots"] if r["id"] == "r0")
    r1 = next(r for r in got["robots"] if r["id"] == "r1")
    assert r0["path_length"] < r1["path_length"]  # r0 stood still since the kill
    net = got["network"]
    assert net["agents_lost"] == {"agent": 1}
    assert net["agents_lost_by_robot"] == {"r0": 1}
    # The ticks not all in time are named (the first LATE_TICKS_KEPT), in order.
    late = net["realtime_ticks"] - net["realtime_ticks_all_in_time"]
    named = net["realtime_late_ticks"]
    assert len(named) == min(late, LATE_TICKS_KEPT)
    assert named == sorted(set(named)) and all(t >= 0 for t in named)


def test_late_agent_gets_the_map_and_steers(
    procs: Procs, endpoint: str, observers: Observers, tmp_path: Path
) -> None:
    summary = tmp_path / "late.json"
    world = procs.start(
        "world", *world_args(endpoint, SMALL, summary, "--wait-agents", "0"),
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    observer = observers.connect()
    observer.wait_ticking()
    start = observer.robot("r2")["pose"]
    time.sleep(1.0)
    assert observer.robot("r2")["pose"] == start  # nobody drives it yet
    assert observer.robot("r2")["twist"]["v"] == 0.0
    procs.start("agent-r2", "agent", "--robot", "r2", "--connect", endpoint)
    observer.wait_event("agent_joined", "r2", timeout=30)
    observer.wait_event("robot_resumed", "r2", timeout=10)
    assert wait_until(lambda: observer.robot("r2")["pose"] != start, 5.0)
    assert observer.robot("r2")["twist"]["v"] > 0.0
    assert wait_until(lambda: observer.statuses.get("r2", 0) > 10, 5.0)
    world.popen.send_signal(signal.SIGINT)
    assert procs.wait(world, timeout=15) == 130
    got = json.loads(summary.read_text())
    assert got["end"] == "interrupted"
    assert observer.find("end")
