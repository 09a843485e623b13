"""The fast Observation and VelocityCommand decoders accept exactly what the pydantic models
accept, with the same values, and reject the rest with the models' reasons."""

from __future__ import annotations

import json
from collections.abc import Callable

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError, OversizedError
from pursuit_msgs.models import CommandBatch, HostObservation, Observation, VelocityCommand
from pursuit_msgs.views import (
    BadItem,
    HostObservationView,
    ObservationView,
    decode_command,
    decode_command_batch,
    decode_host_observation,
    decode_observation,
    observations_in,
)
from tests.support.hostile import (
    Hostile,
    command_fields,
    hostile_commands,
    hostile_observations,
    observation_fields,
)


def decodes_as_model(
    model: type[BaseModel], decoder: Callable[[bytes], object], payload: bytes
) -> tuple[BaseModel, object] | None:
    """The model and the view of `payload`; or None when both reject it, for the same
    reason."""
    try:
        found = codec.decode(model, payload)
    except DecodeError as exc:
        with pytest.raises(DecodeError) as got:
            decoder(payload)
        assert (type(got.value), got.value.reason) == (type(exc), exc.reason)
        return None
    return found, decoder(payload)


def same_as_model(payload: bytes) -> None:
    both = decodes_as_model(Observation, decode_observation, payload)
    if both is not None:
        model, view = both
        assert isinstance(view, ObservationView)
        assert msgspec.to_builtins(view) == model.model_dump()


@settings(max_examples=300, deadline=None)
@given(hostile_observations("r0", "r1"))
def test_hostile_observations_decode_as_the_model_decides(item: Hostile) -> None:
    same_as_model(item.build(7))


def test_sound_and_lax_observations_decode_as_the_model_decides() -> None:
    sound = observation_fields("r0", 3)
    same_as_model(json.dumps(sound).encode())
    lax = dict(sound, tick=3.0, extra="ignored")  # the model coerces and ignores these
    same_as_model(json.dumps(lax).encode())
    assert decode_observation(json.dumps(lax).encode()).tick == 3
    no_lists = {k: v for k, v in sound.items() if k not in ("obstacles", "neighbors")}
    same_as_model(json.dumps(no_lists).encode())
    for literal in ("NaN", "1e999", "-Infinity"):
        text = json.dumps(dict(sound, stamp="@")).replace('"@"', literal)
        with pytest.raises(DecodeError, match="finite"):
            decode_observation(text.encode())
    with pytest.raises(OversizedError):
        decode_observation(b" " * (codec.max_bytes(Observation) + 1))
    with pytest.raises(OversizedError):
        decode_command(json.dumps({**command_fields("r0", 1), "pad": "x" * 2000}).encode())


def same_command_as_model(payload: bytes) -> None:
    try:
        model = codec.decode(VelocityCommand, payload)
    except DecodeError as exc:
        with pytest.raises(DecodeError) as got:
            decode_command(payload)
        assert (type(got.value), got.value.reason) == (type(exc), exc.reason)
        return
    assert msgspec.to_builtins(decode_command(payload)) == model.model_dump()


@settings(max_examples=300, deadline=None)
@given(hostile_commands("r0", "r1", frozenset({"r0", "r1"})))
def test_hostile_commands_decode_as_the_model_decides(item: Hostile) -> None:
    same_command_as_model(item.build(7))


@pytest.mark.parametrize("robot_id", ["r0\n", "r0\\n", "", "a/b", "x" * 65, "ok_-9"])
def test_command_robot_ids_follow_the_model(robot_id: str) -> None:
    same_command_as_model(json.dumps(command_fields(robot_id, 3)).encode())


class _Split(msgspec.Struct):
    commands: list[msgspec.Raw]


def _splits(payload: bytes) -> bool:
    """The batch is JSON with a list of items (each item left unread)."""
    try:
        msgspec.json.decode(payload, type=_Split)
    except msgspec.DecodeError:
        return False
    return True


@settings(max_examples=150, deadline=None)
@given(st.lists(hostile_commands("r0", "r1", frozenset({"r0", "r1"})), max_size=5))
def test_a_command_batch_is_decoded_item_by_item_as_the_model_decides(
    items: list[Hostile],
) -> None:
    sound = json.dumps(command_fields("r1", 7)).encode()
    built = [item.build(7) for item in items] + [sound]
    payload = b'{"commands":[' + b",".join(built) + b"]}"
    if not _splits(payload):
        # not JSON to the fast decoder: the model decides for the batch as a whole
        try:
            whole = codec.decode(CommandBatch, payload)
        except DecodeError:
            with pytest.raises(DecodeError):
                decode_command_batch(payload)
            return
        views = decode_command_batch(payload)
        assert [msgspec.to_builtins(v) for v in views] == whole.model_dump()["commands"]
        return
    got = decode_command_batch(payload)
    assert len(got) == len(built)
    for item, view in zip(built, got, strict=True):
        try:
            model = codec.decode(VelocityCommand, item)
        except DecodeError as exc:
            assert isinstance(view, BadItem)
            assert (type(view.error), view.error.reason) == (type(exc), exc.reason)
            continue
        assert not isinstance(view, BadItem)
        assert msgspec.to_builtins(view) == model.model_dump()
    assert msgspec.to_builtins(got[-1]) == command_fields("r1", 7)


def host_fields() -> dict[str, object]:
    """A HostObservation of r0 and r1, each sensing the other, r1 an obstacle and r2."""
    bodies = {"id": ["r0", "r1", "r2"], "x": [0.0, 1.0, 2.5], "y": [0.0, 0.5, 1.0],
              "theta": [0.1, -0.2, 3.0], "v": [1.0, 0.8, 0.0], "w": [0.0, 0.1, 0.0],
              "radius": [0.3, 0.3, 0.4]}  # fmt: skip
    return {
        "tick": 7, "stamp": 0.07, "bodies": bodies, "goal_x": [9.0, 9.5], "goal_y": [1.0, 1.0],
        "goal_speed": 0.5, "goal_heading": 1.5,
        "obstacles": {"id": ["o1"], "x": [3.0], "y": [-1.0], "radius": [0.5]},
        "sensed_robots": [[1], [0, 2]], "sensed_obstacles": [[], [0]],
    }  # fmt: skip


def same_host_as_model(payload: bytes) -> None:
    both = decodes_as_model(HostObservation, decode_host_observation, payload)
    if both is not None:
        model, view = both
        assert isinstance(model, HostObservation) and isinstance(view, HostObservationView)
        assert msgspec.to_builtins(view) == model.model_dump()
        assert [msgspec.to_builtins(o) for o in observations_in(view)] == [
            o.model_dump() for o in model.observations()
        ]


def test_host_observations_decode_as_the_model_decides() -> None:
    sound = host_fields()
    same_host_as_model(json.dumps(sound).encode())
    view = decode_host_observation(json.dumps(sound).encode())
    r1 = observations_in(view)[1]
    assert [b.id for b in r1.neighbors] == ["r0", "r2"] and r1.obstacles[0].id == "o1"
    assert (r1.goal.pose.x, r1.goal.twist.v, r1.goal.pose.theta) == (9.5, 0.5, 1.5)
    bodies = sound["bodies"]
    assert isinstance(bodies, dict)
    hostile = [
        dict(sound, tick=7.0, extra="ignored"),  # the model coerces and ignores these
        dict(sound, bodies=dict(bodies, x=[0.0, 1.0])),  # columns of unequal lengths
        dict(sound, bodies=dict(bodies, id=["r0", "r/1", "r2"])),  # not a robot id
        dict(sound, bodies=dict(bodies, id=["r0", "r1", "a\nb"])),  # nor is this one
        dict(sound, bodies=dict(bodies, id=["r0", "r1", "r0"])),  # a body twice
        dict(sound, obstacles={"id": ["o1", "o1"], "x": [3.0, 4.0], "y": [-1.0, 1.0],
                               "radius": [0.5, 0.5]}),  # an obstacle twice
        dict(sound, bodies=dict(bodies, radius=[0.3, -0.3, 0.4])),
        dict(sound, obstacles={"id": ["o1"], "x": [3.0], "y": [-1.0], "radius": []}),
        dict(sound, sensed_robots=[[1], [0, 3]]),  # past the table
        dict(sound, sensed_robots=[[1], [-1]]),
        dict(sound, sensed_robots=[[0], [0]]),  # r0 senses itself
        dict(sound, sensed_obstacles=[[], [1]]),
        dict(sound, sensed_obstacles=[[]]),
        dict(sound, goal_x=[9.0]),
        dict(sound, sensed_robots=[[], [], [], []], sensed_obstacles=[[], [], [], []],
             goal_x=[0.0] * 4, goal_y=[0.0] * 4),  # more observed robots than bodies
        {k: v for k, v in sound.items() if k != "obstacles"},
    ]  # fmt: skip
    for fields in hostile:
        same_host_as_model(json.dumps(fields).encode())
    far = json.dumps(dict(sound, stamp="@")).replace('"@"', "1e999").encode()
    with pytest.raises(DecodeError) as got:
        decode_host_observation(far)
    assert got.value.category == "non_finite"
    for whole in (b"[]", b"{", b" " * (1 + codec.max_bytes(HostObservation))):
        with pytest.raises(DecodeError):
            decode_host_observation(whole)
