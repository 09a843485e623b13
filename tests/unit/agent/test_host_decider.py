"""The agent host's decider against a fake I/O: its scalar path answers as one Pursuer per
robot, its batch path as BatchPursuer on the union of what its robots sense (and, however the
robots are split into hosts, as the headless batch run exactly), and a tick that goes back
resets guidance."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from pursuit_msgs.views import ObservationView, decode_host_observation, decode_observation
from services.agent.core import HostRow, Rejections
from services.agent.host import HostDecider
from services.convert import (
    TickPayloads,
    guidance_params,
    obstacle_json,
    perception_from_observation,
    robot_specs,
)
from services.guidance import Decision, Perception, Pursuer, RobotSpec
from services.guidance.batch import BatchDecision
from services.sim.command import simulate
from sim_world.scenario import load_scenario
from sim_world.world import World

DATA = Path(__file__).resolve().parents[2] / "data"


class FakeIO:
    """Keeps every answer; knows the last tick answered per robot (as AgentIO does)."""

    def __init__(self) -> None:
        self.answers: list[tuple[str, int, Decision]] = []
        self.last_tick: dict[str, int] = {}
        self.new_run = False

    def restarted(self) -> bool:
        new, self.new_run = self.new_run, False
        return new

    def perception(self, obs: ObservationView) -> Perception:
        return perception_from_observation(obs)

    def answer(
        self,
        spec: RobotSpec,
        tick: int,
        stamp: float,
        decision: Decision,
        full: Callable[[], Decision] | None = None,
    ) -> None:
        if full is not None:  # the full decision has the same command and mode
            whole = full()
            assert (whole.v, whole.w, whole.mode) == (decision.v, decision.w, decision.mode)
            assert whole.detour == decision.detour or decision.mode != "avoidance"
        self.answers.append((spec.id, tick, decision))
        self.last_tick[spec.id] = tick

    def answer_rows(
        self, answered: Sequence[tuple[RobotSpec, int, float, int]], out: BatchDecision
    ) -> None:
        for spec, tick, stamp, i in answered:
            self.answer(spec, tick, stamp, out.brief(i), full=out.deferred(i))


class QuickIO(FakeIO):
    """FakeIO that leaves the full decisions unbuilt, as a host does when no status is due."""

    def answer(
        self,
        spec: RobotSpec,
        tick: int,
        stamp: float,
        decision: Decision,
        full: Callable[[], Decision] | None = None,
    ) -> None:
        super().answer(spec, tick, stamp, decision)


def observations(world: World) -> list[ObservationView]:
    payloads = TickPayloads(world, world.observed_goals(), obstacle_json(world)).observations()
    return [decode_observation(p) for p in payloads]


def host_rows(world: World, parts: list[list[int]]) -> list[list[HostRow]]:
    """The rows of robots `parts` (world indices), each part in a HostObservation of its own
    (as a host gets them when the world splits a tick's, or puts some again)."""
    tick = TickPayloads(world, world.observed_goals(), obstacle_json(world))
    out = []
    for part in parts:
        (payload,) = tick.host_observations(part)
        message = decode_host_observation(payload)
        out.append([HostRow(message, k) for k in range(len(part))])
    return out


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
    io.new_run = True
    decider.decide(first, io, log)  # tick 0 again: a new run
    assert [d for _, _, d in io.answers] == start


@pytest.mark.parametrize("how", ["observations", "tables", "tables in one round"])
@pytest.mark.parametrize(
    ("split", "rounds"), [((30,), 1), ((15, 15), 1), ((7, 11, 12), 1), ((1,) * 30, 1), ((30,), 3)]
)
def test_batch_hosts_however_split_have_the_headless_batch_trajectories(
    split: tuple[int, ...], rounds: int, how: str
) -> None:
    # The engine is chosen from the run's robot count, so every split of a batch run must
    # compute the floats of `pursuit sim --guidance batch`: the same poses, not close ones;
    # also when a tick's observations reach a host in several rounds, and from its
    # HostObservations (`decide_rows`), in several messages, decided apart or in one round.
    scenario = load_scenario(DATA / "dense-small.yaml")
    reference = simulate(scenario, guidance="batch", trace_every=1)
    world = World(scenario)
    params = guidance_params(scenario)
    specs = robot_specs(world)
    starts = np.cumsum((0, *split))
    hosts = [(a, HostDecider(specs[a:b], params, batch=True)) for a, b in pairwise(starts.tolist())]
    log = Rejections("test", quiet=True)
    while not world.done:
        np.testing.assert_array_equal(world.robot_poses(), reference.trace.robots[world.tick])
        seen = observations(world)
        v = np.zeros(world.n)
        w = np.zeros(world.n)
        for a, decider in hosts:
            io = QuickIO()
            mine = seen[a : a + len(decider.specs)]
            parts = [p.tolist() for p in np.array_split(np.arange(len(mine)), rounds)]
            messages = host_rows(world, [[a + k for k in part] for part in parts])
            if how == "observations":
                for part in parts:
                    decider.decide([mine[k] for k in part], io, log)
            elif how == "tables":
                for rows in messages:
                    decider.decide_rows(rows, io, log)
            else:
                decider.decide_rows([r for rows in messages for r in rows], io, log)
            for k, (_, _, d) in enumerate(io.answers):
                v[a + k], w[a + k] = d.v, d.w
        world.step(v, w)
    assert world.tick == reference.summary["ticks"]
    np.testing.assert_array_equal(world.robot_poses(), reference.trace.robots[-1])
