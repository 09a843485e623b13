"""The world's loop against a fake port (no zenoh): agents that answer every observation at
once with the scalar pursuer. Lockstep gives the headless run exactly; every tick publishes
one observation per robot and one state; bad commands are dropped, counted and reported."""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.codec import decode, encode
from pursuit_msgs.models import Event, Observation, WorldState
from services.convert import (
    decision_to_command,
    guidance_params,
    map_from,
    perception_from_observation,
    robot_specs,
)
from services.guidance import Pursuer
from services.runtime.mailbox import BoundedFifo, FairInbox, Received
from services.runtime.signals import StopFlag
from services.sim.command import simulate
from services.world.command_gate import CommandGate
from services.world.port import WorldPort
from services.world.runner import RunOptions, WorldRunner
from sim_world.scenario import load_scenario
from sim_world.world import World

DATA = Path(__file__).resolve().parents[2] / "data"
W = keys.DEFAULT_WORLD


class FakePort:
    """A `WorldPort` whose agents answer each observation at once (and answer a re-sent one
    again); `hostile` payloads go into the inbox ahead of the answers of tick `hostile_at`."""

    def __init__(self, world: World, hostile: list[Received], hostile_at: int) -> None:
        self.commands = FairInbox(
            [keys.cmd_key(W, rid) for rid in world.robot_ids],
            per_key=10_000,
            per_key_bytes=1 << 24,
            other_capacity=10_000,
            max_payload=lambda key: 1 << 20,
        )
        self.liveliness: BoundedFifo[Received] = BoundedFifo(1000)
        params = guidance_params(world.scenario)
        self.pursuers = {s.id: Pursuer(s, params) for s in robot_specs(world)}
        for rid in world.robot_ids:
            self.liveliness.push(Received(keys.alive_key(W, "agent", rid), b"", 0.0, True))
        self.obs: Counter[int] = Counter()
        self.states: list[int] = []
        self.events: list[Event] = []
        self.maps = 0
        self._answers: dict[str, tuple[int, bytes]] = {}
        self._hostile, self._hostile_at = hostile, hostile_at

        self.unheard: frozenset[str] = frozenset()
        self.floods: dict[str, int] = {}
        """robot id -> extra commands its agent puts with each answer"""

    def hear_commands_except(self, robot_ids: frozenset[str]) -> None:
        self.unheard = robot_ids

    def put_map(self, payload: bytes) -> None:
        self.maps += 1

    def answer_queries(self) -> int:
        return 0

    def put_obs(self, robot_id: str, payload: bytes) -> None:
        obs = decode(Observation, payload)
        assert obs.robot.id == robot_id
        self.obs[obs.tick] += 1
        if obs.tick == self._hostile_at:
            for item in self._hostile:
                self.commands.push(item)
            self._hostile = []
        last = self._answers.get(robot_id)
        if last is None or last[0] != obs.tick:
            decision = self.pursuers[robot_id].step(perception_from_observation(obs))
            command = decision_to_command(robot_id, obs.tick, obs.stamp, decision)
            last = self._answers[robot_id] = (obs.tick, encode(command))
        if robot_id in self.unheard:  # zenoh routes none of its commands to the world
            return
        key = keys.cmd_key(W, robot_id)
        for _ in range(self.floods.get(robot_id, 0)):
            self.commands.push(Received(key, last[1], time.monotonic()))
        self.commands.push(Received(key, last[1], time.monotonic()))

    def put_state(self, payload: bytes) -> None:
        self.states.append(decode(WorldState, payload).tick)

    def put_event(self, payload: bytes) -> None:
        self.events.append(decode(Event, payload))


def runner_for(world: World, port: WorldPort, timeout: float = 5.0) -> WorldRunner:
    gate = CommandGate(robot_ids=list(world.robot_ids), command_timeout=timeout)
    options = RunOptions(mode="lockstep", command_timeout=timeout, wait_agents=5.0, progress=False)
    map_payload = encode(map_from(world, W, guidance_params(world.scenario)))
    return WorldRunner(world, port, gate, options, map_payload)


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
