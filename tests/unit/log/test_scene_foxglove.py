"""Every SceneUpdate we build validates against the schema Foxglove itself publishes for
foxglove.SceneUpdate (the @foxglove/schemas npm package, read through node), not only
against our own copy of it."""

from __future__ import annotations

import math

import jsonschema
import pytest

from pursuit_msgs.models import AgentStatus, BodyState, Pose2D
from services.log import scene
from tests.support.js_clients import foxglove_schema
from tests.unit.log.test_scene import world


def status(robot_id: str, mode: str, law: str = "dpgl") -> AgentStatus:
    return AgentStatus(
        robot_id=robot_id, tick=120, stamp=1.2, mode=mode, law=law, alpha=0.2,  # type: ignore[arg-type]
        detour="left" if mode == "avoidance" else None,
        waypoint=(3.0, 4.0) if mode == "avoidance" else None,
        range=5.0, los=0.5, los_rate=-0.01, theta_star=0.7,
        blocked=[(0.2, 0.9), (2.0, -2.5)] if mode == "avoidance" else [],
    )  # fmt: skip


def test_every_kind_of_update_validates_against_foxglove_schema() -> None:
    schema = foxglove_schema("SceneUpdate")
    state, world_map = world()
    statuses = {"r0": status("r0", "avoidance"), "r1": status("r1", "pursuit", "vpgl")}
    trails = {"r0": [(0.0, 0.0), (1.0, 1.0), (2.0, 1.5)], "goal": [(0.0, 0.0), (0.0, 1.2)]}
    updates = [
        scene.scene_update(state, world_map),
        scene.scene_update(state, world_map, include_map=False),
        scene.scene_update(state),
        scene.scene_update(state, world_map, statuses=statuses, trails=trails),
    ]
    for update in updates:
        jsonschema.validate(update, schema)
        jsonschema.validate(update, scene.scene_update_schema(strict=True))
    drawn = {e["id"]: e for e in updates[-1]["entities"]}
    assert {"trail/r0", "trail/goal"} <= set(drawn)
    # r0 is in avoidance: a fan of rays over its blocked sectors and a segment to point A
    rays, to_a = drawn["robot/r0"]["lines"]
    assert rays["type"] == scene.LINE_LIST and len(rays["points"]) % 2 == 0
    assert to_a["points"][-1] == {"x": 3.0, "y": 4.0, "z": 0.0}
    assert drawn["robot/r0"]["arrows"][0]["color"]["r"] == pytest.approx(0.95)  # avoidance
    assert drawn["robot/r1"]["lines"] == []


def test_foxglove_schema_rejects_a_line_without_colors() -> None:
    """The check can fail: the line primitive of Foxglove's schema needs `colors`."""
    state, world_map = world()
    update = scene.scene_update(state, world_map)
    bounds = next(e for e in update["entities"] if e["id"] == "bounds")
    del bounds["lines"][0]["colors"]
    with pytest.raises(jsonschema.ValidationError, match="colors"):
        jsonschema.validate(update, foxglove_schema("SceneUpdate"))


def test_rays_cover_a_sector_that_crosses_pi() -> None:
    body = BodyState(id="r0", pose=Pose2D(x=0.0, y=0.0, theta=0.0), radius=0.3)
    sector = status("r0", "avoidance")
    update = scene.scene_update(
        world()[0].model_copy(update={"robots": [body]}), statuses={"r0": sector}
    )
    rays = update["entities"][1]["lines"][0]["points"]
    angles = [math.atan2(p["y"], p["x"]) for p in rays[1::2]]
    # the sector (2.0, -2.5) runs ccw through ±π; no ray falls in the free gap (-2.5, 0.2)
    assert all(not (-2.5 + 1e-6 < a < 0.2 - 1e-6) for a in angles)
    assert any(abs(abs(a) - math.pi) < 0.1 for a in angles)
