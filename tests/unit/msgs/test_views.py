"""The fast Observation and VelocityCommand decoders accept exactly what the pydantic models
accept, with the same values, and reject the rest with the models' reasons."""

from __future__ import annotations

import json

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError, OversizedError
from pursuit_msgs.models import CommandBatch, Observation, ObservationBatch, VelocityCommand
from pursuit_msgs.views import (
    BadItem,
    ObservationView,
    decode_command,
    decode_command_batch,
    decode_observation,
    decode_observation_batch,
)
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
        assert (type(got.value), got.value.reason) == (type(exc), exc.reason)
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


def test_an_observation_batch_keeps_its_good_items_and_names_the_bad_ones() -> None:
    good = json.dumps(observation_fields("r0", 3)).encode()
    far = json.dumps(dict(observation_fields("r1", 3), stamp="@")).replace('"@"', "1e999")
    payload = b'{"observations":[' + b",".join([good, far.encode(), b'{"tick": 1}']) + b"]}"
    first, second, third = decode_observation_batch(payload)
    assert isinstance(first, ObservationView) and first.robot.id == "r0"
    assert isinstance(second, BadItem) and second.robot_id == "r1"
    assert second.error.category == "non_finite"
    assert isinstance(third, BadItem) and third.robot_id is None
    for whole in (
        b"[]",
        b'{"observations": {}}',
        b"{",
        b" " * (1 + codec.max_bytes(ObservationBatch)),
    ):
        with pytest.raises(DecodeError):
            decode_observation_batch(whole)
