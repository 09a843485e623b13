"""The world's loop against a fake port (no zenoh): agents that answer every observation at
once with the scalar pursuer. Lockstep gives the headless run exactly; every tick publishes
one observation per robot and one state; bad commands are dropped, counted and reported."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.codec import decode
from pursuit_msgs.models import Observation
from services.runtime.mailbox import Received
from services.runtime.signals import StopFlag
from services.sim.command import simulate
from sim_world.scenario import load_scenario
from sim_world.world import World
from tests.support.world_port import FakePort, runner_for

DATA = Path(__file__).resolve().parents[2] / "data"
W = keys.DEFAULT_WORLD


def test_lockstep_over_a_fake_port_is_the_headless_run_of_a_dense_swarm() -> None:
    scenario = load_scenario(DATA / "dense-small.yaml")
    reference = simulate(scenario, guidance="scalar")
    world = World(scenario)
    bad_robot = world.robot_ids[3]
    hostile = [
        Received(keys.cmd_key(W, bad_robot), b'{"robot_id": "s03", "tick": 5', 0.0),
        Received(keys.cmd_key(W, bad_robot), b'{"robot_id":"s03","tick":5,"stamp":0.05,'
                 b'"v":NaN,"w":0}', 0.0),
        Received(keys.cmd_key(W, "nobody"), b"{}", 0.0),
    ]  # fmt: skip
    port = FakePort(world, hostile, hostile_at=5)
    runner = runner_for(world, port)
    reason = runner.run(StopFlag())
    assert world.done and "max_time" in reason
    summary = world.summary(wall_time=0.0)
    assert summary["robots"] == reference.summary["robots"]
    np.testing.assert_array_equal(world.robot_poses(), reference.trace.robots[-1])
    # One observation per robot and one state per tick, every tick that was stepped.
    ticks = world.tick
    assert all(port.obs[t] == world.n for t in range(ticks))
    assert port.states == list(range(ticks))
    net = runner.network_summary()
    assert net["ticks_published"] == ticks
    assert net["commands_rejected"] == {"invalid": 1, "non_finite": 1, "unknown_robot": 1}
    rejected = [e for e in port.events if e.kind == "command_rejected"]
    assert {e.detail.split(":")[0] for e in rejected} == {"invalid", "non_finite", "unknown_robot"}
    assert net["lockstep_waits_timed_out"] == 0
    costs = net["cost_us_per_robot_tick"]
    assert set(costs) == {"encode", "send", "intake", "physics"}
    assert all(v > 0 for v in costs.values())
    assert port.maps >= 1


def test_an_agent_that_goes_silent_stops_its_robot_after_the_timeout() -> None:
    world = World(load_scenario(DATA / "e2e-small.yaml"))
    port = FakePort(world, [], hostile_at=-1)
    runner = runner_for(world, port, timeout=0.05)
    quiet = world.robot_ids[1]
    answer = port.put_obs

    def put_obs(robot_id: str, payload: bytes) -> None:
        if robot_id != quiet or decode(Observation, payload).tick < 3:
            answer(robot_id, payload)

    port.put_obs = put_obs  # type: ignore[method-assign]
    runner.wait_for_agents(StopFlag())
    for _ in range(6):
        runner.publish_tick()
        start = time.monotonic()
        while runner.unanswered() and time.monotonic() - start < 0.05:
            runner.take_inputs(0.01, len(runner.unanswered()))
        v, w, notices = runner.gate.velocities(time.monotonic(), require_tick=world.tick)
        runner.notices(notices)
        world.step(v, w)
    stopped = [e for e in port.events if e.kind == "robot_stopped"]
    assert [e.robot_id for e in stopped] == [quiet]
    assert world.robot_velocities()[1].tolist() == [0.0, 0.0]
