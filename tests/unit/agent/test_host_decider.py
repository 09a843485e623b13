"""The agent host's decider against a fake I/O: its scalar path answers as one Pursuer per
robot, its batch path as BatchPursuer on the union of what its robots sense, and a tick that
goes back resets guidance."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from pursuit_msgs.views import ObservationView, decode_observation
from services.agent.core import Rejections
from services.agent.host import HostDecider
from services.convert import (
    TickPayloads,
    guidance_params,
    obstacle_json,
    perception_from_observation,
    robot_specs,
)
from services.guidance import Decision, Perception, Pursuer, RobotSpec
from sim_world.scenario import load_scenario
from sim_world.world import World

DATA = Path(__file__).resolve().parents[2] / "data"


class FakeIO:
    """Keeps every answer; knows the last tick answered per robot (as AgentIO does)."""

    def __init__(self) -> None:
        self.answers: list[tuple[str, int, Decision]] = []
        self.last_tick: dict[str, int] = {}

    def restarted(self, obs: ObservationView) -> bool:
        last = self.last_tick.get(obs.robot.id)
        return last is not None and obs.tick < last

    def perception(self, obs: ObservationView) -> Perception:
        return perception_from_observation(obs)

    def answer(
        self,
        spec: RobotSpec,
        obs: ObservationView,
        decision: Decision,
        full: Callable[[], Decision] | None = None,
    ) -> None:
        if full is not None:  # the full decision has the same command and mode
            whole = full()
            assert (whole.v, whole.w, whole.mode) == (decision.v, decision.w, decision.mode)
            assert whole.detour == decision.detour or decision.mode != "avoidance"
        self.answers.append((spec.id, obs.tick, decision))
        self.last_tick[spec.id] = obs.tick


def observations(world: World) -> list[ObservationView]:
    payloads = TickPayloads(world, world.observed_goals(), obstacle_json(world)).observations()
    return [decode_observation(p) for p in payloads]


@pytest.mark.parametrize("batch", [False, True])
def test_the_decider_answers_every_robot_as_its_guidance_does(batch: bool) -> None:
    world = World(load_scenario(DATA / "dense-small.yaml"))
    params = guidance_params(world.scenario)
    specs = robot_specs(world)
    mine = specs[5:20]  # a host steering some of the robots
    decider = HostDecider(mine, params, batch=batch)
    reference = [Pursuer(s, params) for s in mine]
    io = FakeIO()
    log = Rejections("test", quiet=True)
    for _ in range(30):
        seen = observations(world)[5:20]
        io.answers.clear()
        decider.decide(seen, io, log)
        assert [(rid, tick) for rid, tick, _ in io.answers] == [(s.id, world.tick) for s in mine]
        for (_, _, got), pursuer, obs in zip(io.answers, reference, seen, strict=True):
            want = pursuer.step(perception_from_observation(obs))
            if batch:  # the same law on arrays: equal to rounding
                assert (got.v, got.w) == pytest.approx((want.v, want.w), abs=1e-9)
                assert got.mode == want.mode
            else:
                assert got == want
        v = np.zeros(world.n)
        w = np.zeros(world.n)
        for k, (_, _, d) in enumerate(io.answers):
            v[5 + k], w[5 + k] = d.v, d.w
        world.step(v, w)


def test_a_tick_that_goes_back_resets_guidance() -> None:
    world = World(load_scenario(DATA / "dense-small.yaml"))
    params = guidance_params(world.scenario)
    mine = robot_specs(world)[:3]
    decider = HostDecider(mine, params, batch=False)
    io = FakeIO()
    log = Rejections("test", quiet=True)
    first = observations(world)[:3]
    decider.decide(first, io, log)
    start = [d for _, _, d in io.answers]
    world.step(np.full(world.n, 1.0), np.zeros(world.n))
    decider.decide(observations(world)[:3], io, log)
    io.answers.clear()
    decider.decide(first, io, log)  # tick 0 again: a new run
    assert [d for _, _, d in io.answers] == start
