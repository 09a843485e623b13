"""Agents killed with SIGKILL at random moments of a real-time swarm run (seeded).

Each killed robot must stop within the command timeout (a `robot_stopped` Event, then zero
speed and a fixed position in every WorldState), the world must report `agent_lost` and go on
stepping the others, and a restarted agent takes its robot back (`robot_resumed`); the goal is
still captured at the end.
"""

from __future__ import annotations

import json
import random
import signal
import time
from pathlib import Path

import pytest

from pursuit_msgs.models import WorldState
from tests.support.bus import Bus, watching
from tests.support.processes import REPO, Procs, wait_until

SCENARIO = REPO / "tests" / "data" / "fault-swarm.yaml"
ROBOTS = [f"f{i}" for i in range(6)]
COMMAND_TIMEOUT = 0.5
"""wall s: the world's watchdog"""
SLACK = 0.6
"""wall s allowed beyond the timeout on a loaded two-core machine"""


def start_world(procs: Procs, endpoint: str, summary: Path) -> None:
    procs.start(
        "world", "world", str(SCENARIO), "--mode", "realtime", "--rate", "20",
        "--time-scale", "4", "--command-timeout", str(COMMAND_TIMEOUT), "--listen", endpoint,
        "--wait-agents", "60", "--summary", str(summary), stop_signal=signal.SIGINT,
    )  # fmt: skip


def start_agent(procs: Procs, endpoint: str, robot: str, generation: int) -> None:
    procs.start(f"agent-{robot}-{generation}", "agent", "--robot", robot, "--connect", endpoint)


def kill_and_check(procs: Procs, bus: Bus, robot: str, generation: int) -> None:
    child = next(c for c in procs.started if c.name == f"agent-{robot}-{generation}")
    killed = time.monotonic()
    child.signal_group(signal.SIGKILL)
    child.popen.wait(timeout=5)
    assert bus.wait_event("agent_lost", robot, since=killed, timeout=3.0), robot
    heard = bus.wait_event("robot_stopped", robot, since=killed, timeout=3.0)
    assert heard is not None, f"{robot} never stopped"
    stopped = heard.wall
    assert stopped - killed <= COMMAND_TIMEOUT + SLACK, f"{robot} stopped after {stopped - killed}"
    # Stand still from then on, while the others keep going.
    time.sleep(0.6)
    after = bus.states_since(stopped + 0.15)
    assert len(after) >= 5, "the world stopped publishing"
    mine = [next(r for r in s.robots if r.id == robot) for s in after]
    assert all(r.twist.v == 0.0 and r.twist.w == 0.0 for r in mine)
    assert len({(r.pose.x, r.pose.y) for r in mine}) == 1
    assert after[-1].tick > after[0].tick
    others = [r for r in after[-1].robots if r.id != robot and r.id not in after[-1].captured_by]
    assert any(r.twist.v > 0.0 for r in others), "the other robots stopped too"


@pytest.mark.e2e
@pytest.mark.timeout(240)
@pytest.mark.parametrize("seed", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_killed_agents_stop_their_robots_and_come_back(
    procs: Procs, endpoint: str, tmp_path: Path, seed: int
) -> None:
    rng = random.Random(seed)
    summary = tmp_path / "summary.json"
    start_world(procs, endpoint, summary)
    with watching(endpoint) as bus:  # a client waits for its router: start the world first
        generation = dict.fromkeys(ROBOTS, 0)
        for robot in ROBOTS:
            start_agent(procs, endpoint, robot, 0)
        assert wait_until(lambda: bus.running(), 60.0), procs.log("world")
        for _ in range(3):
            time.sleep(rng.uniform(0.0, 1.0))
            robot = rng.choice(ROBOTS)
            kill_and_check(procs, bus, robot, generation[robot])
            generation[robot] += 1
            restarted = time.monotonic()
            start_agent(procs, endpoint, robot, generation[robot])
            # a new agent process starts (imports, session, map) before it resumes: seconds
            # on a quiet machine, far longer on a busy one
            assert bus.wait_event("robot_resumed", robot, since=restarted, timeout=45.0)
            assert bus.events_of("agent_joined", robot, since=restarted)
        world = next(c for c in procs.started if c.name == "world")
        assert procs.wait(world, 90.0) == 0, procs.log("world")
    result = json.loads(summary.read_text())
    assert result["captured"], result
    assert result["network"]["agents_lost"]["agent"] == 3
    assert sum(result["network"]["agents_lost_by_robot"].values()) == 3
    assert not result["network"]["commands_rejected"].get("invalid")


def start_host(procs: Procs, endpoint: str, host: str, robots: list[str], generation: int) -> None:
    procs.start(f"{host}-{generation}", "agents", "--robots", ",".join(robots), "--id", host,
                "--connect", endpoint, "--quiet")  # fmt: skip


@pytest.mark.e2e
@pytest.mark.timeout(240)
def test_a_killed_agent_host_stops_its_robots_and_a_restarted_one_takes_them_back(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    """Two agent hosts of three robots (one batch each way per tick): the killed one's robots
    stop within the command timeout while the other host's keep going; the host started again
    under its id gets its batches again and its robots resume."""
    hosts = {"h0": ROBOTS[:3], "h1": ROBOTS[3:]}
    summary = tmp_path / "summary.json"
    start_world(procs, endpoint, summary)
    with watching(endpoint) as bus:
        for host, robots in hosts.items():
            start_host(procs, endpoint, host, robots, 0)
        assert wait_until(lambda: bus.running(), 60.0), procs.log("world")
        time.sleep(0.5)
        child = next(c for c in procs.started if c.name == "h0-0")
        killed = time.monotonic()
        child.signal_group(signal.SIGKILL)
        child.popen.wait(timeout=5)
        for robot in hosts["h0"]:
            assert bus.wait_event("agent_lost", robot, since=killed, timeout=3.0), robot
            heard = bus.wait_event("robot_stopped", robot, since=killed, timeout=3.0)
            assert heard is not None, f"{robot} never stopped"
            assert heard.wall - killed <= COMMAND_TIMEOUT + SLACK, robot
        time.sleep(0.6)
        # the next state heard (on a loaded machine none may have arrived in the last 0.3 s)
        heard_state = bus.wait_state(since=time.monotonic(), timeout=5.0)
        assert heard_state is not None, "the world stopped publishing"
        last = heard_state.message
        assert isinstance(last, WorldState)
        moving = {r.id for r in last.robots if r.twist.v > 0.0}
        assert not moving & set(hosts["h0"]), moving
        assert moving & (set(hosts["h1"]) - set(last.captured_by)), "h1's robots stopped too"
        restarted = time.monotonic()
        start_host(procs, endpoint, "h0", hosts["h0"], 1)
        for robot in hosts["h0"]:
            assert bus.wait_event("robot_resumed", robot, since=restarted, timeout=45.0), robot
        world = next(c for c in procs.started if c.name == "world")
        assert procs.wait(world, 90.0) == 0, procs.log("world")
    net = json.loads(summary.read_text())["network"]
    assert net["agents_lost"] == {"agent": 3, "agents": 1}, net
    assert net["agents_lost_by_robot"] == dict.fromkeys(hosts["h0"], 1), net
    assert net["commands_rejected"] == {}, net
    assert all(n > 0 for n in net["commands_by_robot"].values()), net
