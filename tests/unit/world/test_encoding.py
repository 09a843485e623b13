"""The world's publish-side encoding: each tick's payloads, built from the body table once,
are the bytes of the messages built one by one, and sensing every robot at once finds what
sensing each robot alone finds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pursuit_msgs.codec import decode, encode
from pursuit_msgs.models import Observation, VelocityCommand, WorldState
from services.convert import (
    TickPayloads,
    command_payload,
    decision_to_command,
    observation_payload,
    obstacle_json,
    world_state_payload,
)
from services.guidance import Decision
from sim_world.scenario import Scenario, load_scenario
from sim_world.world import World
from tests.support.worlds import stepped

ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "tests" / "data"


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 40))
def test_tick_payloads_are_the_one_by_one_bytes(seed: int, ticks: int) -> None:
    # A noisy goal (one goal body per robot), both obstacle kinds, robots seeing each other.
    world = stepped(load_scenario(DATA / "convert-swarm.yaml"), seed, ticks)
    goals = world.observed_goals()
    payloads = TickPayloads(world, goals, obstacle_json(world))
    observations = payloads.observations()
    assert len(observations) == world.n
    for i, payload in enumerate(observations):
        assert payload == observation_payload(world, i, goals[i], world.tick, world.time)
        assert decode(Observation, payload).robot.id == world.robot_ids[i]
    assert payloads.state() == world_state_payload(world)
    assert decode(WorldState, payloads.state()).tick == world.tick


def test_dense_swarm_payloads_hold_several_neighbours() -> None:
    world = stepped(load_scenario(ROOT / "scenarios" / "dense-100.yaml"), 1, 5)
    goals = world.observed_goals()
    observations = TickPayloads(world, goals, obstacle_json(world)).observations()
    seen = [len(decode(Observation, p).neighbors) for p in observations]
    assert np.mean(seen) >= 3  # a dense swarm: each robot senses several others
    assert sum(len(decode(Observation, p).obstacles) > 0 for p in observations) >= 10
    for i in (0, 17, 99):
        assert observations[i] == observation_payload(world, i, goals[i], world.tick, world.time)


def _random_world(n: int, spread: float, seed: int, independent: bool) -> World:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-spread, spread, (n, 2))
    robots = [
        {"id": f"r{i}", "start": [float(x), float(y)], "speed": 1.0, "law": "vpgl",
         "radius": float(rng.uniform(0.1, 0.8))}
        for i, (x, y) in enumerate(xy)
    ]  # fmt: skip
    obstacles = []
    for _ in range(int(rng.integers(0, 6))):
        centre, radius = rng.uniform(-spread, spread, 2), float(rng.uniform(0.5, 4.0))
        if np.hypot(*(xy - centre).T).min() > radius + 1.0:  # no robot starts inside it
            obstacles.append({"kind": "circle", "center": centre.tolist(), "radius": radius})
    data = {
        "name": "random", "dt": 0.01, "seed": seed,
        "goal": {"start": [spread * 3, spread * 3], "motion": {"kind": "straight", "speed": 0}},
        "robots": robots, "obstacles": obstacles, "sensing": {"range": float(rng.uniform(1, 20))},
        "independent_robots": independent,
    }  # fmt: skip
    return World(Scenario.model_validate(data))


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 60),
    st.sampled_from([2.0, 10.0, 40.0, 400.0]),
    st.integers(0, 10_000),
    st.booleans(),
)
def test_sensing_all_robots_at_once_finds_what_each_finds(
    n: int, spread: float, seed: int, independent: bool
) -> None:
    world = _random_world(n, spread, seed, independent)
    obstacles, robots = world.sense_all()
    for i in range(world.n):
        want_obstacles, want_robots = world.sense(i)
        assert obstacles[i] == want_obstacles.tolist(), i
        assert robots[i] == want_robots.tolist(), i


@settings(max_examples=6, deadline=None)
@given(
    st.integers(129, 320),
    st.sampled_from([10.0, 40.0, 100.0]),
    st.integers(0, 10_000),
)
def test_many_robots_sensed_through_the_grid_find_what_each_finds(
    n: int, spread: float, seed: int
) -> None:
    world = _random_world(n, spread, seed, False)
    rng = np.random.default_rng(seed)
    # a swarm too sparse for any robot to sense another would test nothing
    assume(sum(map(len, world.sense_all()[1])) > 0)
    for _ in range(2):  # each tick measures its own pairs (none are kept from the last)
        obstacles, robots = world.sense_all()
        for i in range(world.n):
            want_obstacles, want_robots = world.sense(i)
            assert obstacles[i] == want_obstacles.tolist(), i
            assert robots[i] == want_robots.tolist(), i
        world.step(rng.uniform(0, 1.0, world.n) * 50, rng.uniform(-3, 3, world.n))


@given(
    st.floats(allow_nan=False, allow_infinity=False),
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(0, 2**53 - 1),
    st.floats(min_value=0.0, allow_nan=False, allow_infinity=False),
)
def test_command_payload_is_the_model_bytes(v: float, w: float, tick: int, stamp: float) -> None:
    d = Decision(v=v, w=w, mode="pursuit", theta_star=0.0, detour=None, waypoint=None,
                 range=1.0, los=0.0, los_rate=0.0, blocked=())  # fmt: skip
    payload = command_payload("s01", tick, stamp, d)
    assert payload == encode(decision_to_command("s01", tick, stamp, d))
    assert decode(VelocityCommand, payload).v == v
