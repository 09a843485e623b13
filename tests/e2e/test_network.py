"""The processes over zenoh beyond the happy path: an agent fed hostile observations keeps
its last good state and says so; a deployment through `pursuit router` with the shipped
configs (deploy/zenoh) runs the scenario as `pursuit sim` does."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import decode, encode
from pursuit_msgs.models import (
    BodyState,
    Event,
    Observation,
    Pose2D,
    RobotInfo,
    Twist2D,
    VelocityCommand,
    WorldMap,
)
from services.runtime.mailbox import BoundedFifo, Received, received
from services.runtime.zenoh_config import ZenohOptions, build_config
from services.sim.command import simulate
from sim_world.scenario import load_scenario
from tests.support.processes import REPO, Procs, wait_until

pytestmark = pytest.mark.e2e

W = keys.DEFAULT_WORLD


def observation(tick: int, robot: str = "r0") -> Observation:
    return Observation(
        tick=tick,
        stamp=tick * 0.01,
        robot=BodyState(id=robot, pose=Pose2D(x=-10.0, y=-10.0, theta=0.3), radius=0.3),
        goal=BodyState(
            id="goal", pose=Pose2D(x=0.0, y=0.01 * tick, theta=1.57), twist=Twist2D(v=1)
        ),
    )


def test_agent_keeps_steering_through_hostile_observations(procs: Procs, endpoint: str) -> None:
    world_map = WorldMap(
        robots=[RobotInfo(id="r0", law="vpgl", speed=1.25, max_turn_rate=3.0, radius=0.3)]
    )
    config = build_config(ZenohOptions(mode="router", listen=(endpoint,)))
    inbox: BoundedFifo[Received] = BoundedFifo(10_000)
    with zenoh.open(config) as session:
        queryable = session.declare_queryable(
            keys.map_key(W), lambda q: q.reply(keys.map_key(W), encode(world_map))
        )
        subs = [
            session.declare_subscriber(keys.cmd_key(W, "r0"), lambda s: inbox.push(received(s))),
            session.declare_subscriber(keys.events_key(W), lambda s: inbox.push(received(s))),
        ]
        alive: BoundedFifo[Received] = BoundedFifo(100)
        subs.append(
            session.liveliness().declare_subscriber(
                keys.all_agent_tokens(W), lambda s: alive.push(received(s)), history=True
            )
        )
        agent = procs.start("agent", "agent", "--robot", "r0", "--connect", endpoint)
        assert wait_until(lambda: bool(alive.drain()), 30), procs.log("agent")
        obs_key = keys.obs_key(W, "r0")
        got: list[Received] = []

        def commands() -> list[VelocityCommand]:
            got.extend(inbox.drain())
            return [decode(VelocityCommand, r.payload) for r in got if r.key.endswith("/cmd")]

        def rejections() -> list[Event]:
            got.extend(inbox.drain())
            return [decode(Event, r.payload) for r in got if r.key.endswith("/events")]

        session.put(obs_key, encode(observation(1)))
        assert wait_until(lambda: [c.tick for c in commands()] == [1], 10), procs.log("agent")
        good = encode(observation(2))
        hostile = [
            b"not json at all",
            good.replace(b'"x":-10.0', b'"x":NaN'),
            good.replace(b'"x":-10.0', b'"x":1e999'),
            encode(observation(2, robot="r7")),  # another robot's observation on r0's key
            b"{" + b" " * (2 << 20) + b"}",  # over the size limit
        ]
        for payload in hostile:
            session.put(obs_key, payload)
            time.sleep(0.05)  # one at a time: the agent keeps only the newest
        assert wait_until(lambda: len(rejections()) >= 3, 10), procs.log("agent")
        reasons = " ".join(e.detail for e in rejections())
        assert all(e.kind == "observation_rejected" and e.robot_id == "r0" for e in rejections())
        for reason in ("invalid", "non_finite", "wrong_robot"):
            assert reason in reasons, reasons
        assert [c.tick for c in commands()] == [1]  # nothing answered the bad ones
        session.put(obs_key, good)
        assert wait_until(lambda: [c.tick for c in commands()] == [1, 2], 10), procs.log("agent")
        assert agent.poll() is None
        agent.popen.send_signal(signal.SIGINT)
        assert procs.wait(agent, timeout=10) == 130
        for sub in subs:
            sub.undeclare()
        queryable.undeclare()
    log = procs.log("agent")
    assert "observations rejected:" in log and "wrong_robot" in log


def test_a_routed_deployment_with_the_shipped_configs(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    client = str(REPO / "deploy" / "zenoh" / "client.json5")
    router = str(REPO / "deploy" / "zenoh" / "router.json5")
    scenario = REPO / "tests" / "data" / "e2e-small.yaml"
    summary = tmp_path / "routed.json"
    # Flags override the files' endpoints: everything stays on 127.0.0.1.
    procs.start("router", "router", "--zenoh-config", router, "--listen", endpoint)
    zenoh_args = ("--zenoh-config", client, "--connect", endpoint)
    world = procs.start(
        "world", "world", str(scenario), "--summary", str(summary), *zenoh_args,
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    procs.start("agents", "agents", "--robots", "r0,r1", *zenoh_args)
    procs.start("agent", "agent", "--robot", "r2", *zenoh_args)
    assert procs.wait(world, timeout=90) == 0, procs.log("world")
    got = json.loads(summary.read_text())
    reference = simulate(load_scenario(scenario)).summary
    assert got["robots"] == reference["robots"]
    assert got["network"]["agents_joined"].get("router") == 1
