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
from pursuit_msgs.models import HostObservation, Observation
from services.convert import (
    decision_to_command,
    perception_from_observation,
)
from services.runtime.mailbox import BoundedFifo, Received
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
    # the events an agent acts on go on the notices key too, and no other
    runner.event("agent_refused", "s00", "a second agent refused")
    runner.event("end", None, "over")
    assert {"command_rejected", "agent_refused", "end"} <= {e.kind for e in port.events}
    assert [e.kind for e in port.notices] == ["agent_refused", "end"]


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


class HostPort(FakePort):
    """A `WorldPort` whose robots are driven by two agent hosts, each answering its batch of
    observations with one CommandBatch; `hostile` batch payloads on host h0's key go into the
    inbox ahead of the answers of tick `hostile_at`."""

    def __init__(self, world: World, hosts: dict[str, list[str]], hostile: list[bytes]) -> None:
        super().__init__(world, [], hostile_at=-1)
        self.liveliness = BoundedFifo(1000)
        for host, robots in hosts.items():
            self.liveliness.push(Received(keys.alive_key(W, "agents", host), b"", 0.0, True))
            for rid in robots:
                token = keys.agent_token_key(W, rid, host)
                self.liveliness.push(Received(token, b"", 0.0, True))
        self.added: list[str] = []
        self.alone: Counter[int] = Counter()
        self.batches: Counter[tuple[str, int]] = Counter()
        self._batch_hostile = hostile

    def add_host(self, host: str) -> None:
        self.added.append(host)
        self.commands.open_key(keys.host_cmd_key(W, host), 100, 1 << 24)

    def drop_host(self, host: str) -> None:
        raise AssertionError(f"{host} still drives its robots")

    def put_obs(self, robot_id: str, payload: bytes) -> None:
        # Before the world has heard of the hosts (tick 0's first put): unheard, unanswered.
        self.alone[decode(Observation, payload).tick] += 1

    def put_host_obs(self, host: str, payload: bytes) -> None:
        observations = decode(HostObservation, payload).observations()
        tick = observations[0].tick
        self.batches[(host, tick)] += 1
        key = keys.host_cmd_key(W, host)
        if tick == 5 and host == "h0":
            for item in self._batch_hostile:
                self.commands.push(Received(key, item, time.monotonic()))
        answers = []
        for obs in observations:
            rid = obs.robot.id
            self.obs[obs.tick] += 1
            last = self._answers.get(rid)
            if last is None or last[0] != obs.tick:
                decision = self.pursuers[rid].step(perception_from_observation(obs))
                command = decision_to_command(rid, obs.tick, obs.stamp, decision)
                last = self._answers[rid] = (obs.tick, encode(command))
            answers.append(last[1])
        body = b'{"commands":[' + b",".join(answers) + b"]}"
        self.commands.push(Received(key, body, time.monotonic()))


def test_lockstep_with_agent_hosts_puts_one_batch_a_host_and_tick() -> None:
    """Two hosts: one HostObservation per host and tick, answered by one CommandBatch; the
    run is the headless one; in a hostile batch on h0's key each bad command is rejected
    alone, under its reason, and the good one beside them is taken."""
    scenario = load_scenario(DATA / "dense-small.yaml")
    reference = simulate(scenario, guidance="scalar")
    world = World(scenario)
    ids = list(world.robot_ids)
    hosts = {"h0": ids[:10], "h1": ids[10:]}
    mine, theirs = ids[0], ids[10]

    def cmd(rid: str, v: str = "0.5") -> str:
        return f'{{"robot_id":"{rid}","tick":5,"stamp":0.05,"v":{v},"w":0}}'

    hostile = [
        ('{"commands":[' + ",".join([
            cmd(theirs),  # not h0's robot: wrong_robot
            cmd(mine), cmd(mine),  # the second time: repeated
            cmd("nobody"),  # unknown_robot
            cmd(ids[1], "1e999"),  # non_finite, alone
            '{"robot_id":"s01"}',  # invalid, alone (under s01: it names one of h0's)
        ]) + "]}").encode(),
        b'{"commands": 5}',  # not a batch at all: invalid
    ]  # fmt: skip
    port = HostPort(world, hosts, hostile)
    runner = runner_for(world, port)
    assert "max_time" in runner.run(StopFlag())
    assert world.summary(wall_time=0.0)["robots"] == reference.summary["robots"]
    np.testing.assert_array_equal(world.robot_poses(), reference.trace.robots[-1])
    ticks = world.tick
    assert sorted(port.added) == ["h0", "h1"]
    assert port.batches == {(h, t): 1 for h in hosts for t in range(ticks)}
    assert set(port.alone) <= {0}
    assert all(port.obs[t] == world.n for t in range(ticks))
    net = runner.network_summary()
    assert net["observation_puts"] == 2 * ticks + sum(port.alone.values())
    assert net["commands_rejected"] == {
        "wrong_robot": 1, "repeated": 1, "unknown_robot": 1, "non_finite": 1, "invalid": 2,
    }  # fmt: skip
    by_robot = net["commands_rejected_by_robot"]
    assert by_robot == {
        theirs: {"wrong_robot": 1},
        mine: {"repeated": 1},
        ids[1]: {"non_finite": 1, "invalid": 1},
    }
    assert net["lockstep_waits_timed_out"] == 0
