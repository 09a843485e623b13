"""A fake `WorldPort` (no zenoh) whose agents answer every observation at once with the scalar
pursuer, and a lockstep runner over it."""

from __future__ import annotations

import time
from collections import Counter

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
from services.world.command_gate import CommandGate
from services.world.port import WorldPort
from services.world.runner import RunOptions, WorldRunner
from sim_world.world import World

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
        self.notices: list[Event] = []
        """the events also put on the notices key"""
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

    def add_host(self, host: str) -> None:
        raise AssertionError(f"no agent host here, but {host} was added")

    def drop_host(self, host: str) -> None:
        raise AssertionError(f"no agent host here, but {host} was dropped")

    def put_host_obs(self, host: str, payload: bytes) -> None:
        raise AssertionError(f"no agent host here, but {host} got a batch")

    def put_state(self, payload: bytes) -> None:
        self.states.append(decode(WorldState, payload).tick)

    def put_event(self, payload: bytes, *, notice: bool = False) -> None:
        self.events.append(decode(Event, payload))
        if notice:
            self.notices.append(decode(Event, payload))


def runner_for(world: World, port: WorldPort, timeout: float = 5.0) -> WorldRunner:
    gate = CommandGate(robot_ids=list(world.robot_ids), command_timeout=timeout)
    options = RunOptions(mode="lockstep", command_timeout=timeout, wait_agents=5.0, progress=False)
    map_payload = encode(map_from(world, W, guidance_params(world.scenario)))
    return WorldRunner(world, port, gate, options, map_payload)
