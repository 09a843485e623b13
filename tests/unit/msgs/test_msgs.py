"""Wire messages: validation, codec round trips, key expressions, schemas."""

from __future__ import annotations

import contextlib
import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import DecodeError, KeyError_
from pursuit_msgs.models import (
    AgentStatus,
    BodyState,
    CircleObstacle,
    Event,
    Map,
    Observation,
    PolygonObstacle,
    Pose2D,
    Twist2D,
    VelocityCommand,
    WorldState,
)

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def body(ident: str = "r0") -> BodyState:
    return BodyState(id=ident, pose=Pose2D(x=1.0, y=-2.0, theta=0.5), twist=Twist2D(v=1.25, w=0.1))


def test_every_model_round_trips() -> None:
    messages = [
        Map(
            bounds=((-10.0, -10.0), (10.0, 10.0)),
            obstacles=[
                CircleObstacle(id="o0", x=1, y=2, radius=3),
                PolygonObstacle(id="p0", points=[(0, 0), (1, 0), (0, 1)], x=0.5, y=0.5, radius=0.8),
            ],
        ),
        WorldState(tick=3, stamp=0.03, goal=body("goal"), robots=[body()], captured_by=["r0"]),
        Observation(
            tick=3,
            stamp=0.03,
            robot=body(),
            goal=body("goal"),
            obstacles=[CircleObstacle(id="o0", x=1, y=2, radius=3)],
            neighbors=[body("r1")],
        ),
        VelocityCommand(robot_id="r0", tick=3, stamp=0.03, v=1.25, w=-0.2),
        AgentStatus(
            robot_id="r0",
            tick=3,
            stamp=0.03,
            mode="avoidance",
            law="dpgl",
            alpha=0.2,
            detour="left",
            waypoint=(1.0, 2.0),
            range=5.0,
            los=0.1,
            los_rate=0.01,
            blocked=[(-0.2, 0.3)],
        ),
        Event(tick=3, stamp=0.03, kind="captured", robot_id="r0", detail="r = 0.99"),
    ]
    for message in messages:
        again = codec.decode(type(message), codec.encode(message))
        assert again == message


@given(x=finite, y=finite, theta=finite)
def test_float_round_trip_is_exact(x: float, y: float, theta: float) -> None:
    pose = Pose2D(x=x, y=y, theta=theta)
    assert codec.decode(Pose2D, codec.encode(pose)) == pose


@pytest.mark.parametrize("bad", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_numbers_are_rejected(bad: str) -> None:
    payload = f'{{"robot_id": "r0", "tick": 1, "stamp": 0.0, "v": {bad}, "w": 0}}'
    with pytest.raises(DecodeError, match="v"):
        codec.decode(VelocityCommand, payload.encode())


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\xff\xfe",
        b"[]",
        b'{"robot_id": "r0"}',
        b'{"robot_id": "r/0", "tick": 1, "stamp": 0, "v": 0, "w": 0}',
        b'{"robot_id": "r0", "tick": -1, "stamp": 0, "v": 0, "w": 0}',
        b'{"robot_id": "r0", "tick": "x", "stamp": 0, "v": 0, "w": 0}',
    ],
)
def test_malformed_payloads_raise_decode_error(payload: bytes) -> None:
    with pytest.raises(DecodeError):
        codec.decode(VelocityCommand, payload)


def test_oversized_payload_is_rejected_before_parsing() -> None:
    with pytest.raises(DecodeError, match="over the limit"):
        codec.decode(VelocityCommand, b" " * (codec.MAX_PAYLOAD_BYTES + 1))


@given(st.binary(max_size=200))
def test_random_bytes_never_escape_as_other_errors(data: bytes) -> None:
    with contextlib.suppress(DecodeError):
        codec.decode(VelocityCommand, data)


def test_messages_are_frozen() -> None:
    cmd = VelocityCommand(robot_id="r0", tick=1, stamp=0.0, v=1.0, w=0.0)
    with pytest.raises(ValueError):
        cmd.v = 2.0  # type: ignore[misc]


def test_keys_follow_the_spec() -> None:
    assert keys.map_key("w1") == "pursuit/w1/map"
    assert keys.state_key() == "pursuit/default/state"
    assert keys.obs_key("w1", "r7") == "pursuit/w1/robot/r7/obs"
    assert keys.cmd_key("w1", "r7") == "pursuit/w1/robot/r7/cmd"
    assert keys.status_key("w1", "r7") == "pursuit/w1/robot/r7/status"
    assert keys.events_key("w1") == "pursuit/w1/events"
    assert keys.alive_key("w1", "agent", "r7") == "pursuit/w1/alive/agent/r7"
    assert keys.robot_id_of("pursuit/w1/robot/r7/cmd") == "r7"
    assert keys.robot_id_of("pursuit/w1/state") is None
    assert keys.alive_parts("pursuit/w1/alive/agent/r7") == ("agent", "r7", "")
    assert keys.agent_token_key("w1", "r7", "h-1") == "pursuit/w1/alive/agent/r7/h-1"
    assert keys.alive_parts("pursuit/w1/alive/agent/r7/h-1") == ("agent", "r7", "h-1")
    assert keys.alive_parts("pursuit/w1/alive/world/r7/h-1") is None
    assert keys.topic_kind("pursuit/w1/robot/r7/status") == "status"
    assert keys.topic_kind("pursuit/w1/other") is None


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "$x", "with space", "x" * 65, "é"])
def test_bad_ids_are_refused(bad: str) -> None:
    with pytest.raises(KeyError_, match="robot id"):
        keys.cmd_key("default", bad)


def test_model_for_key_and_schemas() -> None:
    assert codec.model_for_key("pursuit/w/robot/r0/cmd") is VelocityCommand
    assert codec.model_for_key("pursuit/w/state") is WorldState
    assert codec.model_for_key("pursuit/w/unknown") is None
    for model in codec.MODEL_BY_KIND.values():
        schema = json.loads(codec.json_schema_bytes(model))
        assert schema["type"] == "object"
        text = json.dumps(schema)
        # Foxglove needs self-contained schemas: only internal references.
        for ref in _refs(schema):
            assert ref.startswith("#/"), ref
        assert "properties" in schema, text


def _refs(node: object) -> list[str]:
    if isinstance(node, dict):
        found = [node["$ref"]] if "$ref" in node else []
        for value in node.values():
            found += _refs(value)
        return found
    if isinstance(node, list):
        return [r for item in node for r in _refs(item)]
    return []


def test_validation_rejects_nan_in_nested_fields() -> None:
    payload = codec.encode(body()).decode().replace("1.25", "NaN")
    with pytest.raises(DecodeError):
        codec.decode(BodyState, payload.encode())
    assert math.isfinite(body().twist.v)
