"""Running the processes by hand, one terminal each, with the usual mistakes: a world that
waits for agents that come late, a second agent for one robot, `pursuit up` on a port that is
taken, and a world that ends and starts again under a running recorder and agent host."""

from __future__ import annotations

import json
import signal
import socket
import time
from pathlib import Path

import pytest

from pursuit_msgs import codec, keys
from pursuit_msgs.models import Map
from services import cli
from services.log.reader import LogReader
from services.log.writer import LogWriter
from tests.support.processes import REPO, Procs, wait_until

SCENARIO = str(REPO / "tests" / "data" / "e2e-small.yaml")
OLD_WAIT_LIMIT_S = 10.0
"""the world used to give up waiting for its agents after this long"""


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_world_waits_for_late_agents_and_refuses_a_second_agent_for_a_robot(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    summary = tmp_path / "summary.json"
    world = procs.start(
        "world", "world", SCENARIO, "--listen", endpoint, "--summary", str(summary),
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    assert wait_until(
        lambda: "waiting: 0 of 3 agents up, missing r0, r1, r2 (3)" in procs.log("world"), 30
    ), procs.log("world")
    time.sleep(OLD_WAIT_LIMIT_S + 1.0)
    assert world.poll() is None, procs.log("world")
    assert "starting with" not in procs.log("world")

    procs.start("agent-r0", "agent", "--robot", "r0", "--connect", endpoint)
    assert wait_until(lambda: "1 of 3 agents up" in procs.log("world"), 30), procs.log("world")
    second = procs.start(
        "agent-r0-again", "agent", "--robot", "r0", "--law", "pn", "--connect", endpoint
    )
    assert procs.wait(second, 30) == 2, procs.log("agent-r0-again")
    refused = procs.log("agent-r0-again")
    assert "the world refused r0: robot r0 already has an agent" in refused, refused
    assert "refused a second agent for r0" in procs.log("world")

    # The README's two lines together: a host for every robot, r0 has its agent already.
    procs.start("host", "agents", "--all", "--connect", endpoint)
    assert procs.wait(world, 60) == 0, procs.log("world")
    assert "the world refused r0: robot r0 already has an agent" in procs.log("host")
    network = json.loads(summary.read_text())["network"]
    refusals = network["agents_refused"]
    assert len(refusals) == 2 and all(r.startswith("r0 by ") for r in refusals), refusals
    # The refused claim went away; r0's own agent never did: no loss.
    assert network["agents_lost"] == {}, network
    assert network["commands_by_robot"]["r0"] > 100
    out = procs.log("world")
    assert "{" not in out.split("network:", 1)[1], out  # counts in words, not a Python dict


@pytest.mark.e2e
@pytest.mark.timeout(60)
def test_up_says_plainly_that_its_port_is_taken(procs: Procs, free_port: int) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", free_port))
        taken.listen()
        up = procs.start("up", "up", SCENARIO, "--port", str(free_port))
        assert procs.wait(up, 30) == 2
    log = procs.log("up")
    assert log.strip() == (
        f"pursuit up: port {free_port} on 127.0.0.1 is taken (another world or router?): stop "
        "it, or pass --port N for another port (--port 0: a free one)"
    ), log


@pytest.mark.e2e
def test_a_recorder_stopped_before_any_router_leaves_a_finished_log(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    out = tmp_path / "never.mcap"
    recorder = procs.start(
        "record", "record", "--out", str(out), "--connect", endpoint, stop_signal=signal.SIGINT
    )
    line = f"no zenoh router answers at {endpoint}"
    assert wait_until(lambda: line in procs.log("record"), 30), procs.log("record")
    recorder.signal_group(signal.SIGTERM)
    assert procs.wait(recorder, 10) == 143
    info = LogReader(out).info()
    assert info.finalized and info.message_count == 0, info


@pytest.mark.e2e
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_client_without_a_router_says_what_it_waits_for(
    procs: Procs, endpoint: str, tmp_path: Path, sig: signal.Signals, status: int
) -> None:
    log = tmp_path / "some.mcap"
    with LogWriter(log) as writer:
        writer.write_model(keys.map_key(), Map(run_id="r"), 1)
    replay = procs.start(
        "replay", "replay", str(log), "--connect", endpoint, stop_signal=signal.SIGINT
    )
    line = f"no zenoh router answers at {endpoint}: waiting for one (a `pursuit world` or"
    assert wait_until(lambda: line in procs.log("replay"), 30), procs.log("replay")
    replay.signal_group(sig)
    assert procs.wait(replay, 10) == status  # the signal's own status, as later on
    assert "Traceback" not in procs.log("replay")


@pytest.mark.e2e
def test_up_agents_steer_only_their_own_run(procs: Procs, endpoint: str) -> None:
    """An agent started for one run (as `pursuit up` starts them) does not steer another
    world that answers on its port."""
    procs.start("world", "world", SCENARIO, "--listen", endpoint, "--run-id", "theirs")
    agent = procs.start("agent", "agent", "--robot", "r0", "--connect", endpoint, "--run", "mine")
    message = "runs run theirs, not mine: waiting for run mine"
    assert wait_until(lambda: message in procs.log("agent"), 30), procs.log("agent")
    time.sleep(1.0)
    assert "steering" not in procs.log("agent")
    assert "1 of 3" not in procs.log("world")
    procs.stop(agent)


def runs_in(path: Path) -> list[str | None]:
    with LogReader(path) as reader:
        maps = [codec.decode(Map, m.data) for m in reader.messages({keys.map_key()})]
    return sorted({m.run_id for m in maps}, key=str)


@pytest.mark.e2e
@pytest.mark.timeout(150)
def test_a_world_that_ends_and_starts_again_gets_a_new_log_and_one_reset(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    mcap = tmp_path / "runs.mcap"
    # The second run is another scenario: r2 steers by VPGL there, not PN.
    other = tmp_path / "other.yaml"
    other.write_text(Path(SCENARIO).read_text().replace("law: pn", "law: vpgl"))

    def world(n: int) -> int:
        child = procs.start(
            f"world-{n}", "world", SCENARIO if n == 1 else str(other), "--listen", endpoint,
            "--expect", "recorder", "--run-id", f"run-{n}", stop_signal=signal.SIGINT,
        )  # fmt: skip
        if n == 1:
            procs.start(
                "recorder", "record", "--out", str(mcap), "--connect", endpoint, "--world",
                "default", stop_signal=signal.SIGINT,
            )  # fmt: skip
            procs.start("host", "agents", "--all", "--connect", endpoint)
        return procs.wait(child, 60)

    assert world(1) == 0, procs.log("world-1")
    ended = "run run-1 ended: first_capture"
    assert wait_until(lambda: ended in procs.log("host"), 10), procs.log("host")
    assert "waiting for the next run" in procs.log("host")
    assert world(2) == 0, procs.log("world-2")
    procs.stop(*[c for c in procs.started if c.name in ("host", "recorder")])
    host = procs.log("host")
    assert host.count("a new run run-2 started") == 1 and host.count("guidance reset") == 1, host
    second = tmp_path / "runs-run2.mcap"
    assert second.is_file(), procs.log("recorder")
    assert runs_in(mcap) == ["run-1"] and runs_in(second) == ["run-2"]
    for path, law in ((mcap, "pn"), (second, "vpgl")):
        with LogReader(path) as reader:
            topic = keys.status_key("default", "r2")
            laws = {m.json()["law"] for m in reader.messages({topic})}
        assert laws == {law}, (path, laws)
    for path in (mcap, second):
        picture = tmp_path / f"{path.stem}.png"
        assert cli.main(["plot", str(path), "-o", str(picture)]) == 0
        assert picture.stat().st_size > 10_000
