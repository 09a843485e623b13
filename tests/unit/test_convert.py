"""Wire <-> core conversions: the networked path feeds guidance exactly what the headless one
does, and every message the world builds is valid and survives its JSON round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic_core import to_json

from pursuit_msgs import codec
from pursuit_msgs.codec import decode, encode
from pursuit_msgs.models import (
    AgentStatus,
    CommandBatch,
    HostObservation,
    Observation,
    VelocityCommand,
    WorldMap,
    WorldState,
)
from services.convert import (
    SAME_JSON_BELOW,
    TickPayloads,
    _plain_json,
    _same_json,
    command_batches,
    command_payload,
    decision_to_command,
    decision_to_status,
    event_from,
    guidance_params,
    map_from,
    observation_for,
    observation_payload,
    obstacle_json,
    params_from_map,
    perception_for,
    perception_from_observation,
    perceptions_for,
    robot_specs,
    spec_from_info,
    status_payload,
    world_state_from,
    world_state_payload,
)
from services.guidance import Perception, Pursuer
from sim_world.scenario import load_scenario
from sim_world.world import World, WorldEvent
from tests.support.worlds import stepped

DATA = Path(__file__).resolve().parents[1] / "data"


def same(a: Perception, b: Perception) -> None:
    assert a.stamp == b.stamp
    assert a.pose == b.pose
    assert a.goal == b.goal
    assert a.goal_velocity == b.goal_velocity
    np.testing.assert_array_equal(a.obstacles, b.obstacles)
    np.testing.assert_array_equal(a.neighbors, b.neighbors)
    assert a.obstacles.shape[1:] == (3,) and a.neighbors.shape[1:] == (3,)
    assert a.neighbor_velocities is not None and b.neighbor_velocities is not None
    np.testing.assert_array_equal(a.neighbor_velocities, b.neighbor_velocities)
    assert a.neighbor_velocities.shape == (len(a.neighbors), 2)


def swarm_world(seed: int) -> World:
    return World(load_scenario(DATA / "convert-swarm.yaml"), seed=seed)


def stepped_swarm(seed: int, ticks: int) -> World:
    return stepped(load_scenario(DATA / "convert-swarm.yaml"), seed, ticks)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 60))
def test_the_wire_path_gives_guidance_the_headless_inputs_exactly(seed: int, ticks: int) -> None:
    world = stepped_swarm(seed, ticks)
    goals = world.observed_goals()
    for i in range(world.n):
        obs = observation_for(world, i, goals[i], world.tick, world.time)
        payload = observation_payload(world, i, goals[i], world.tick, world.time)
        assert payload == encode(obs)
        wire = decode(Observation, payload)
        assert wire == obs
        same(perception_from_observation(wire), perception_for(world, i, goals[i]))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 60))
def test_every_robots_perception_at_once_is_each_robots_own(seed: int, ticks: int) -> None:
    world = stepped_swarm(seed, ticks)
    goals = world.observed_goals()
    every = perceptions_for(world, goals)
    assert len(every) == world.n
    assert sum(len(p.neighbors) for p in every) > 0
    for i in range(world.n):
        same(every[i], perception_for(world, i, goals[i]))


def test_one_robots_perception_at_once_is_its_own() -> None:
    world = World(load_scenario(Path(__file__).resolve().parents[2] / "scenarios/paper-s3.yaml"))
    goals = world.observed_goals()
    (only,) = perceptions_for(world, goals)
    same(only, perception_for(world, 0, goals[0]))


def test_observation_holds_only_what_is_in_sensing_range() -> None:
    world = swarm_world(1)
    goals = world.observed_goals()
    for i in range(world.n):
        obs = observation_for(world, i, goals[i], world.tick, world.time)
        obstacles, neighbours = world.sense(i)
        assert [o.id for o in obs.obstacles] == [world.obstacles[k].id for k in obstacles]
        assert [b.id for b in obs.neighbors] == [world.robot_ids[j] for j in neighbours]
        assert obs.robot.id == world.robot_ids[i]
        assert world.robot_ids[i] not in [b.id for b in obs.neighbors]
        assert (obs.goal.pose.x, obs.goal.pose.y) == tuple(goals[i])


def test_goal_velocity_is_observed_through_heading_and_speed() -> None:
    scenario = load_scenario(DATA / "e2e-small.yaml")
    world = World(scenario)
    obs = observation_for(world, 0, world.observed_goals()[0], 0, 0.0)
    assert obs.goal.twist.v == pytest.approx(0.5)
    assert obs.goal.pose.theta == pytest.approx(1.5707963)
    p = perception_from_observation(obs)
    assert p.goal_velocity is not None
    np.testing.assert_allclose(p.goal_velocity, world.goal_velocity(), atol=1e-12)


def test_world_state_and_map_are_valid_messages() -> None:
    world = swarm_world(2)
    assert world_state_payload(world) == encode(world_state_from(world))
    state = decode(WorldState, world_state_payload(world))
    assert [b.id for b in state.robots] == world.robot_ids
    params = guidance_params(world.scenario)
    world_map = decode(WorldMap, encode(map_from(world, "w1", params)))
    assert world_map.world == "w1"
    assert [o.kind for o in world_map.obstacles] == ["circle", "polygon"]
    assert [r.id for r in world_map.robots] == world.robot_ids
    assert params_from_map(world_map) == params
    specs = [spec_from_info(r) for r in world_map.robots]
    assert specs == robot_specs(world)


def test_an_agent_from_the_map_steers_as_the_headless_one() -> None:
    world = swarm_world(4)
    params = guidance_params(world.scenario)
    world_map = decode(WorldMap, encode(map_from(world, "default", params)))
    from_map = Pursuer(spec_from_info(world_map.robots[3]), params_from_map(world_map))
    local = Pursuer(robot_specs(world)[3], params)
    for _ in range(40):
        goals = world.observed_goals()
        wire = decode(
            Observation, encode(observation_for(world, 3, goals[3], world.tick, world.time))
        )
        a = from_map.step(perception_from_observation(wire))
        b = local.step(perception_for(world, 3, goals[3]))
        assert a == b
        cmd = decode(VelocityCommand, encode(decision_to_command("b03", world.tick, world.time, a)))
        assert (cmd.v, cmd.w) == (a.v, a.w)
        status = decode(AgentStatus, encode(decision_to_status(from_map.spec, 0, 0.0, a)))
        assert status.mode == a.mode
        v = np.zeros(world.n)
        v[3] = a.v
        w = np.zeros(world.n)
        w[3] = a.w
        world.step(v, w)


def test_world_events_map_to_wire_events() -> None:
    e = event_from(WorldEvent("captured", "r0", "r0 captured the goal"), 10, 0.1)
    assert e is not None and e.kind == "captured" and e.robot_id == "r0"
    assert event_from(WorldEvent("something_new", None, ""), 1, 0.0) is None


def test_command_and_status_payloads_are_the_models_bytes() -> None:
    world = swarm_world(4)
    specs = robot_specs(world)
    pursuers = [Pursuer(s, guidance_params(world.scenario)) for s in specs]
    modes = set()
    for _ in range(200):
        goals = world.observed_goals()
        decisions = [p.step(perception_for(world, i, goals[i])) for i, p in enumerate(pursuers)]
        for spec, d in zip(specs, decisions, strict=True):
            modes.add(d.mode)
            cmd = command_payload(spec.id, world.tick, world.time, d)
            assert cmd == encode(decision_to_command(spec.id, world.tick, world.time, d))
            status = status_payload(spec, world.tick, world.time, d)
            assert status == encode(decision_to_status(spec, world.tick, world.time, d))
        world.step([d.v for d in decisions], [d.w for d in decisions])
        if world.done:
            break
    assert "avoidance" in modes


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 60), st.sets(st.integers(0, 19), min_size=1))
def test_a_host_observation_holds_each_robots_observation(
    seed: int, ticks: int, rows: set[int]
) -> None:
    world = stepped_swarm(seed, ticks)
    goals = world.observed_goals()
    tick = TickPayloads(world, goals, obstacle_json(world))
    picked = sorted(i for i in rows if i < world.n)
    (payload,) = tick.host_observations(picked)
    host = codec.decode(HostObservation, payload)
    assert host.observations() == [
        decode(Observation, observation_payload(world, i, goals[i], world.tick, world.time))
        for i in picked
    ]
    # each body and obstacle once; the observed robots first, in the order asked
    assert len(set(host.bodies.id)) == len(host.bodies.id)
    assert host.bodies.id[: len(picked)] == [world.robot_ids[i] for i in picked]
    assert len(set(host.obstacles.id)) == len(host.obstacles.id)
    # the state, its bodies made from the numbers the tables were made of: the same bytes
    assert tick.state() == world_state_payload(world)


def test_a_host_observation_over_its_limit_is_split_by_robots(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    world = stepped_swarm(3, 20)
    goals = world.observed_goals()
    tick = TickPayloads(world, goals, obstacle_json(world))
    rows = list(range(world.n))
    (whole,) = tick.host_observations(rows)
    expected = codec.decode(HostObservation, whole).observations()
    monkeypatch.setitem(codec.MAX_BYTES, HostObservation, len(whole) // 3)
    parts = tick.host_observations(rows)
    assert len(parts) > 3
    assert all(len(p) <= len(whole) // 3 for p in parts)
    again = [o for p in parts for o in codec.decode(HostObservation, p).observations()]
    assert again == expected
    commands = [f'{{"robot_id":"r{i}","tick":1,"stamp":0.01,"v":1.0,"w":0.0}}'.encode()
                for i in range(3)]  # fmt: skip
    (joined,) = command_batches(commands)
    cmds = [codec.decode(VelocityCommand, c) for c in commands]
    assert joined == encode(CommandBatch(commands=cmds))
    assert command_batches([]) == []


_plain_floats = st.floats(
    -SAME_JSON_BELOW, SAME_JSON_BELOW, exclude_min=True, exclude_max=True, allow_nan=False
)


@settings(max_examples=300)
@given(
    st.lists(_plain_floats, max_size=12),
    st.text(),
    st.dictionaries(st.text(max_size=4), st.one_of(_plain_floats, st.integers(), st.none())),
)
def test_plain_json_is_pydantics_json(
    numbers: list[float], text: str, data: dict[str, object]
) -> None:
    value = {"numbers": numbers, "text": text, "nested": [data, (1.5, -0.0)], "flag": True}
    assert _plain_json(value) == to_json(value)


def test_plain_json_writes_every_code_point_as_pydantic_does() -> None:
    text = "".join(chr(c) for c in range(0x110000) if not 0xD800 <= c < 0xE000)
    assert _plain_json(text) == to_json(text)
    assert _plain_json([np.float64(0.1), 2.5e-7]) == to_json([0.1, 2.5e-7])


def test_payloads_of_huge_numbers_are_the_models_bytes() -> None:
    # msgspec would write 1e+20 as 1e20: such numbers take pydantic's path.
    world = swarm_world(1)
    spec = robot_specs(world)[0]
    d = Pursuer(spec, guidance_params(world.scenario)).step(perception_for(world, 0, (0.0, 0.0)))
    huge = d._replace(v=1e20, los=-5.6e19, blocked=((1e17, 2.0),), waypoint=(3e16, 0.5))
    assert b"e+" in command_payload(spec.id, 7, 0.07, huge)
    assert command_payload(spec.id, 7, 0.07, huge) == encode(
        decision_to_command(spec.id, 7, 0.07, huge)
    )
    assert status_payload(spec, 7, 0.07, huge) == encode(decision_to_status(spec, 7, 0.07, huge))
    assert not _same_json(np.array([1.0, 1e16])) and not _same_json(np.array([np.nan]))
    assert _same_json(np.zeros((0, 3)), np.array([[-9.9e15, 0.0]]))
