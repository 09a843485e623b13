"""`pursuit up` leaves nothing behind: stopped by SIGINT, by SIGTERM, killed outright, or
when a child cannot start. Every test ends with the `procs` fixture's check that no process
still mentions the test's port."""

from __future__ import annotations

import json
import signal
import socket
from pathlib import Path

import pytest

from tests.support.processes import REPO, Procs, processes_matching, wait_until

pytestmark = pytest.mark.e2e

LONG = REPO / "scenarios" / "paper-s2.yaml"


def running_children(port: int) -> int:
    return len(processes_matching(f"127.0.0.1:{port}"))


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_every_child(
    procs: Procs, free_port: int, tmp_path: Path, sig: int, status: int
) -> None:
    summary = tmp_path / "s.json"
    up = procs.start("up", "up", str(LONG), "--port", str(free_port), "--summary", str(summary))
    # world + 3 agents, then let it step a little
    assert wait_until(lambda: running_children(free_port) == 4, 30), procs.log("up")
    assert wait_until(lambda: "tick" in procs.log("up") or summary.exists(), 30)
    up.popen.send_signal(sig)
    assert procs.wait(up, timeout=20) == status, procs.log("up")
    assert running_children(free_port) == 0
    got = json.loads(summary.read_text())  # the world still wrote its summary
    assert got["end"] == "interrupted"


def test_a_killed_launcher_takes_its_children_along(procs: Procs, free_port: int) -> None:
    up = procs.start("up", "up", str(LONG), "--port", str(free_port))
    assert wait_until(lambda: running_children(free_port) == 4, 30), procs.log("up")
    up.popen.send_signal(signal.SIGKILL)
    assert wait_until(lambda: running_children(free_port) == 0, 10), processes_matching(
        f"127.0.0.1:{free_port}"
    )


def test_a_world_that_cannot_start_stops_the_run(procs: Procs, free_port: int) -> None:
    with socket.socket() as busy:  # the world's port is taken
        busy.bind(("127.0.0.1", free_port))
        busy.listen()
        up = procs.start("up", "up", str(LONG), "--port", str(free_port))
        assert procs.wait(up, timeout=30) == 2, procs.log("up")
    assert f"port {free_port} on 127.0.0.1 is taken" in procs.log("up")
    assert running_children(free_port) == 0


def test_a_bad_scenario_exits_2_with_one_line(procs: Procs, free_port: int, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\ngoal: {start: [0, 0]}\nrobots: [{id: r0, start: [1, 1], law: x}]\n")
    up = procs.start("up", "up", str(bad), "--port", str(free_port))
    assert procs.wait(up, timeout=30) == 2
    lines = procs.log("up").strip().splitlines()
    assert len(lines) == 1 and "bad.yaml" in lines[0], lines
