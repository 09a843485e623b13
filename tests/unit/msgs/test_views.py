"""The fast Observation and VelocityCommand decoders accept exactly what the pydantic models
accept, with the same values, and reject the rest with the models' reasons."""

from __future__ import annotations

import json

import msgspec
import pytest
from hypothesis import given, settings

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import Observation, VelocityCommand
from pursuit_msgs.views import ObservationView, decode_command, decode_observation
from tests.support.hostile import (
    Hostile,
    command_fields,
    hostile_commands,
    hostile_observations,
    observation_fields,
)


def same_as_model(payload: bytes) -> None:
    try:
        model = codec.decode(Observation, payload)
    except DecodeError as exc:
        with pytest.raises(DecodeError) as got:
            decode_observation(payload)
        assert got.value.reason == exc.reason
        return
    view = decode_observation(payload)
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
    with pytest.raises(DecodeError, match="over the limit"):
        decode_observation(b" " * (codec.MAX_PAYLOAD_BYTES + 1))


def same_command_as_model(payload: bytes) -> None:
    try:
        model = codec.decode(VelocityCommand, payload)
    except DecodeError as exc:
        with pytest.raises(DecodeError) as got:
            decode_command(payload)
        assert got.value.reason == exc.reason
        return
    assert msgspec.to_builtins(decode_command(payload)) == model.model_dump()


@settings(max_examples=300, deadline=None)
@given(hostile_commands("r0", "r1", frozenset({"r0", "r1"})))
def test_hostile_commands_decode_as_the_model_decides(item: Hostile) -> None:
    same_command_as_model(item.build(7))


@pytest.mark.parametrize("robot_id", ["r0\n", "r0\\n", "", "a/b", "x" * 65, "ok_-9"])
def test_command_robot_ids_follow_the_model(robot_id: str) -> None:
    same_command_as_model(json.dumps(command_fields(robot_id, 3)).encode())
