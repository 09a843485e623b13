"""Foxglove SceneUpdate messages: they validate against the schema and draw what they should."""

from __future__ import annotations

import io
import json
import math

import jsonschema
import pytest

from pursuit_msgs import keys
from pursuit_msgs.models import (
    BodyState,
    CircleObstacle,
    Map,
    PolygonObstacle,
    Pose2D,
    WorldState,
)
from services.log import scene
from services.log.profile import TopicSchema
from services.log.reader import LogReader
from services.log.writer import LogWriter


def world() -> tuple[WorldState, Map]:
    state = WorldState(
        tick=120,
        stamp=1.2,
        goal=BodyState(id="goal", pose=Pose2D(x=0.0, y=1.2, theta=math.pi / 2)),
        robots=[
            BodyState(id="r0", pose=Pose2D(x=5.0, y=5.0, theta=-2.0), radius=0.3),
            BodyState(id="r1", pose=Pose2D(x=-5.0, y=5.0, theta=-1.0), radius=0.3),
        ],
        captured_by=["r1"],
    )
    world_map = Map(
        bounds=((-20.0, -20.0), (20.0, 20.0)),
        obstacles=[
            CircleObstacle(id="c0", x=2.0, y=3.0, radius=1.5),
            PolygonObstacle(
                id="p0", points=[(0, 0), (2, 0), (2, 1), (0, 1)], x=1.0, y=0.5, radius=1.2
            ),
        ],
        capture_radius=1.0,
    )
    return state, world_map


@pytest.mark.parametrize("strict", [False, True])
def test_schema_is_a_valid_json_schema(strict: bool) -> None:
    schema = scene.scene_update_schema(strict=strict)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["title"] == "foxglove.SceneUpdate"
    entity = schema["properties"]["entities"]["items"]["properties"]
    for name in ("id", "frame_id", "timestamp", "lifetime", "frame_locked", "metadata"):
        assert name in entity
    for name in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        assert entity[name]["type"] == "array"


def test_update_validates_strictly_and_draws_the_world() -> None:
    state, world_map = world()
    update = scene.scene_update(state, world_map)
    jsonschema.validate(update, scene.scene_update_schema(strict=True))
    # the published, non-strict schema accepts it too (it is what goes into the file)
    jsonschema.validate(update, json.loads(scene.schema_bytes()))
    by_id = {e["id"]: e for e in update["entities"]}
    assert set(by_id) == {"goal", "robot/r0", "robot/r1", "obstacle/c0", "obstacle/p0", "bounds"}
    assert by_id["goal"]["timestamp"] == {"sec": 1, "nsec": 200_000_000}
    r0 = by_id["robot/r0"]
    assert len(r0["spheres"]) == len(r0["arrows"]) == 1 and r0["texts"][0]["text"] == "r0"
    q = r0["arrows"][0]["pose"]["orientation"]
    assert math.isclose(2 * math.atan2(q["z"], q["w"]), -2.0)
    assert by_id["robot/r1"]["spheres"][0]["color"]["g"] > 0.5  # the captor is green
    cylinder = by_id["obstacle/c0"]["cylinders"][0]
    assert cylinder["size"]["x"] == 3.0 and cylinder["pose"]["position"]["x"] == 2.0
    outline = by_id["obstacle/p0"]["lines"][0]["points"]
    assert len(outline) == 5 and outline[0] == outline[-1]
    ring = by_id["goal"]["lines"][0]["points"]
    assert all(math.isclose(math.hypot(p["x"], p["y"] - 1.2), 1.0) for p in ring)


def test_without_map() -> None:
    state, world_map = world()
    update = scene.scene_update(state, world_map, include_map=False)
    assert {e["id"] for e in update["entities"]} == {"goal", "robot/r0", "robot/r1"}
    jsonschema.validate(scene.scene_update(state), scene.scene_update_schema(strict=True))


def test_strict_schema_rejects_a_malformed_entity() -> None:
    state, _ = world()
    update = scene.scene_update(state)
    del update["entities"][0]["frame_id"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(update, scene.scene_update_schema(strict=True))


def test_scene_channel_in_a_log() -> None:
    state, world_map = world()
    buf = io.BytesIO()
    with LogWriter(buf) as writer:
        schema = TopicSchema(scene.SCHEMA_NAME, "jsonschema", scene.schema_bytes())
        writer.register_topic(keys.scene_key(), schema)
        writer.write(keys.scene_key(), scene.encode(scene.scene_update(state, world_map)), 1, 1)
    reader = LogReader(io.BytesIO(buf.getvalue()))
    channel = reader.info().channels[keys.scene_key()]
    assert channel.schema_name == "foxglove.SceneUpdate" and channel.count == 1
    (message,) = reader.messages()
    jsonschema.validate(message.json(), reader.schemas()[keys.scene_key()])
