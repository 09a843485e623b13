"""A routed deployment (world, agents and recorder all clients of `pursuit router`, as across
machines): the router is killed with SIGKILL and started again on the same port; every
process reconnects by itself, the robots are driven again and the goal is still captured."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from pursuit_msgs import keys
from services.log.reader import LogReader
from tests.support.bus import watching
from tests.support.processes import REPO, Procs

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"
ROBOTS = ("r0", "r1", "r2")
OUTAGE_S = 1.0
BACK_S = 3.0
"""wall s after the new router is up by which every robot is driven again"""


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_everyone_reconnects_after_a_router_restart(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    router = procs.start("router-1", "router", "--listen", endpoint, stop_signal=signal.SIGINT)
    client = ("--zenoh-mode", "client", "--connect", endpoint)
    summary = tmp_path / "summary.json"
    world = procs.start(
        "world", "world", str(SCENARIO), "--mode", "realtime", "--rate", "20",
        "--time-scale", "2", "--wait-agents", "30", "--expect", "recorder",
        "--summary", str(summary), *client, stop_signal=signal.SIGINT,
    )  # fmt: skip
    mcap = tmp_path / "run.mcap"
    recorder = procs.start(
        "recorder", "record", "--out", str(mcap), "--world", "default", *client,
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    for robot in ROBOTS:
        procs.start(f"agent-{robot}", "agent", "--robot", robot, *client)
    with watching(endpoint) as bus:
        assert bus.wait_state(min_tick=100, timeout=60), procs.log("world")
        router.signal_group(signal.SIGKILL)
        router.popen.wait(timeout=5)
        killed = time.monotonic()
        time.sleep(OUTAGE_S)
        procs.start("router-2", "router", "--listen", endpoint, stop_signal=signal.SIGINT)
        restarted = time.monotonic()
        for robot in ROBOTS:
            heard = bus.wait_event("robot_resumed", robot, since=killed, timeout=15.0)
            assert heard is not None, f"{robot} not driven again:\n{procs.log('world')}"
            assert heard.wall - restarted <= BACK_S + 1.0  # + the router's own start
            print(f"router restart: {robot} driven again {heard.wall - restarted:.2f} s later")
        assert bus.wait_state(min_tick=0, since=restarted, timeout=5.0)
        assert procs.wait(world, 90) == 0, procs.log("world")
        procs.stop(*[c for c in procs.started if c.name.startswith("agent-")])
        procs.stop(recorder)
    result = json.loads(summary.read_text())
    assert result["captured"], result
    lost = result["network"]["agents_lost"]
    assert lost.get("agent") == len(ROBOTS) and lost.get("recorder") == 1, lost
    # The recorder wrote on after the restart: states up to the end of the run.
    ticks = [json.loads(m.data)["tick"] for m in LogReader(mcap).messages({keys.state_key()})]
    steps = result["network"]["steps_per_tick"]
    assert ticks[-1] >= result["ticks"] - 2 * steps and max(ticks) == ticks[-1]
    for name in ("world", "recorder", *(f"agent-{r}" for r in ROBOTS)):
        assert "Traceback" not in procs.log(name), procs.log(name)
