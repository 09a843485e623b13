"""The world killed with SIGKILL mid-run and started again: the agents and the recorder, never
restarted, reconnect by themselves, take the new run from tick 0 and let the world step again
within 2 s; the new run captures the goal exactly as `pursuit sim` does (lockstep)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pursuit_msgs import keys
from services.log.reader import LogReader
from tests.support.bus import watching
from tests.support.processes import REPO, Procs, wait_until

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"
ROBOTS = ("r0", "r1", "r2")
RESUME_S = 2.0
OUTAGE_S = 4.0
"""wall s without a world"""


def headless_capture_time(tmp_path: Path) -> float:
    out = tmp_path / "sim.json"
    subprocess.run(
        [sys.executable, "-m", "services.cli", "sim", str(SCENARIO), "--summary", str(out)],
        check=True,
        capture_output=True,
        cwd=REPO,
    )
    time_s: float = json.loads(out.read_text())["capture_time"]
    return time_s


def listening(endpoint: str) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=0.2).close()
    except OSError:
        return False
    return True


def world_argv(endpoint: str, summary: Path) -> list[str]:
    return [
        "world", str(SCENARIO), "--listen", endpoint, "--wait-agents", "30",
        "--expect", "recorder", "--summary", str(summary),
    ]  # fmt: skip


@pytest.mark.e2e
@pytest.mark.timeout(120)
@pytest.mark.parametrize("host", [False, True], ids=["agents", "host"])
def test_agents_and_recorder_survive_a_world_restart(
    procs: Procs, endpoint: str, tmp_path: Path, host: bool
) -> None:
    expected = headless_capture_time(tmp_path)
    first = procs.start("world-1", *world_argv(endpoint, tmp_path / "w1.json"))
    mcap = tmp_path / "run.mcap"
    recorder = procs.start(
        "recorder", "record", "--out", str(mcap), "--connect", endpoint, "--world", "default",
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    if host:  # one agent host steers them all: the new world sends its batches to it again
        procs.start("agent-host", "agents", "--robots", ",".join(ROBOTS), "--id", "h0",
                    "--connect", endpoint)  # fmt: skip
    else:
        for robot in ROBOTS:
            procs.start(f"agent-{robot}", "agent", "--robot", robot, "--connect", endpoint)
    with watching(endpoint) as bus:
        assert bus.wait_state(min_tick=300, timeout=60), procs.log("world-1")
        first.signal_group(signal.SIGKILL)
        first.popen.wait(timeout=5)
        killed = time.monotonic()
        time.sleep(OUTAGE_S)
        second = procs.start("world-2", *world_argv(endpoint, tmp_path / "w2.json"))
        assert wait_until(lambda: listening(endpoint), 30, interval=0.01), procs.log("world-2")
        up = time.monotonic()
        heard = bus.wait_state(min_tick=1, since=killed, timeout=30)
        assert heard is not None, procs.log("world-2")
        stepping = heard.wall
        assert stepping - up <= RESUME_S, f"resumed {stepping - up:.2f} s after the world was up"
        print(f"world restart: stepping again {stepping - up:.2f} s after the world listened")
        assert procs.wait(second, 90) == 0, procs.log("world-2")
        procs.stop(*[c for c in procs.started if c.name.startswith("agent-")])
        procs.stop(recorder)
    result = json.loads((tmp_path / "w2.json").read_text())
    assert result["captured"] and result["capture_time"] == pytest.approx(expected, abs=1e-9)
    for name in ["host"] if host else ROBOTS:
        log = procs.log(f"agent-{name}")
        assert log.count("a new run") == 1 and log.count("guidance reset") == 1, log
        assert "Traceback" not in log
    # The recorder kept going (the world waited for it: `--expect recorder`): one file per
    # run, the second from its first ticks.
    second_log = mcap.with_name("run-run2.mcap")
    assert second_log.is_file(), procs.log("recorder")
    first_ticks = [
        json.loads(m.data)["tick"] for m in LogReader(mcap).messages({keys.state_key("default")})
    ]
    assert first_ticks == sorted(first_ticks) and first_ticks[-1] >= 300
    second_run = [
        json.loads(m.data)["tick"]
        for m in LogReader(second_log).messages({keys.state_key("default")})
    ]
    # (the world ends on the capturing step without publishing its state)
    assert second_run[0] <= 1 and second_run[-1] >= result["ticks"] - 1
    # States go out with congestion control DROP (they are for the record, not for the loop):
    # a few may be lost on a loaded machine, in any run.
    missing = set(range(second_run[0], second_run[-1] + 1)) - set(second_run)
    assert len(missing) <= 0.02 * len(second_run), sorted(missing)
