"""Foxglove `foxglove.SceneUpdate` messages (JSON) of a world: the scene channel
`pursuit/{w}/scene` that Foxglove's 3D panel draws from a log.

One update per WorldState: the goal as a red sphere with its capture circle, each robot as a
sphere with an arrow along its heading and its id as a label, and, when asked, the map: circular
obstacles as cylinders, polygons as closed line strips, the bounds as a rectangle. A robot's
sphere has the colour of its law and its arrow the colour of its mode when its AgentStatus is
given (`statuses`; blue and plain otherwise, green once it has captured); a robot in avoidance
also shows its point A and the blocked sectors of its polar diagram as a fan of lines out to
the sensing range. Trails (`trails`, the goal's under the id "goal") are line strips.
Entities keep their `id` from update to update, so each one replaces the last;
the lifetime is zero (they stay until replaced). The world is the plane z = 0 of frame `world`.

The JSON Schema is the shape Foxglove publishes for SceneUpdate (deletions and entities with
timestamp, frame_id, id, lifetime, frame_locked, metadata and the primitive arrays), built here
field by field. `scene_update_schema(strict=True)` also requires every field and forbids others:
the tests check our messages against it, and against the schema Foxglove publishes in its
`@foxglove/schemas` package (which requires `colors` and `indices` of a line, even empty).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import msgspec

from pursuit_msgs.models import AgentStatus, BodyState, Map, WorldState

SCHEMA_NAME = "foxglove.SceneUpdate"

PERIOD_S = 0.1
"""At most one SceneUpdate per 0.1 s of log time (sim time in a headless log, receive time in a
recording): 10 frames/s draws a chase smoothly at a small fraction of the log's size."""

MAP_PERIOD_S = 1.0
"""The map's entities (obstacles, bounds) ride along again every second, so a viewer that opens
a log in the middle still draws them."""
FRAME_ID = "world"

Json = dict[str, Any]

GOAL_COLOR = (0.85, 0.15, 0.15, 1.0)
ROBOT_COLOR = (0.15, 0.35, 0.85, 1.0)
CAPTOR_COLOR = (0.1, 0.65, 0.2, 1.0)
OBSTACLE_COLOR = (0.45, 0.45, 0.45, 0.8)
BOUNDS_COLOR = (0.2, 0.2, 0.2, 1.0)
TRAIL_ALPHA = 0.45
BLOCKED_COLOR = (0.95, 0.45, 0.1, 0.5)
WAYPOINT_COLOR = (0.95, 0.45, 0.1, 1.0)

Rgba = tuple[float, float, float, float]

LAW_COLORS: dict[str, Rgba] = {
    "vpgl": (0.15, 0.35, 0.85, 1.0),
    "dpgl": (0.55, 0.25, 0.75, 1.0),
    "pn": (0.0, 0.6, 0.65, 1.0),
}
"""A robot's colour by its guidance law (ROBOT_COLOR for a law not listed)."""
MODE_COLORS: dict[str, Rgba] = {
    "pursuit": (0.1, 0.1, 0.1, 1.0),
    "avoidance": (0.95, 0.45, 0.1, 1.0),
    "captured": CAPTOR_COLOR,
    "waiting": (0.6, 0.6, 0.6, 1.0),
}
"""The colour of a robot's heading arrow (and of its outline in the web view) by mode."""

MIN_BODY_RADIUS = 0.3
"""m: drawn size of a body whose radius is zero (the goal is a point)."""
OBSTACLE_HEIGHT = 1.0
"""m: cylinders stand on z = 0 with this height."""
CIRCLE_SEGMENTS = 48


# ----------------------------------------------------------------------------- the schema


def _obj(properties: dict[str, Json], strict: bool, title: str | None = None) -> Json:
    schema: Json = {"type": "object", "properties": properties}
    if title:
        schema["title"] = title
    if strict:
        schema["required"] = sorted(properties)
        schema["additionalProperties"] = False
    return schema


def _number() -> Json:
    return {"type": "number"}


def _time(strict: bool, *, duration: bool = False) -> Json:
    sec: Json = {"type": "integer"} if duration else {"type": "integer", "minimum": 0}
    nsec: Json = {"type": "integer", "minimum": 0, "maximum": 999_999_999}
    return _obj({"sec": sec, "nsec": nsec}, strict, "duration" if duration else "time")


def _xyz(strict: bool, title: str) -> Json:
    return _obj({k: _number() for k in ("x", "y", "z")}, strict, title)


def _pose(strict: bool) -> Json:
    quaternion = _obj({k: _number() for k in ("x", "y", "z", "w")}, strict, "foxglove.Quaternion")
    return _obj(
        {"position": _xyz(strict, "foxglove.Vector3"), "orientation": quaternion},
        strict,
        "foxglove.Pose",
    )


def _color(strict: bool) -> Json:
    return _obj({k: _number() for k in ("r", "g", "b", "a")}, strict, "foxglove.Color")


def _array(items: Json) -> Json:
    return {"type": "array", "items": items}


def _enum(title: str, names: tuple[str, ...]) -> Json:
    return {"title": title, "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


def _primitives(strict: bool) -> dict[str, Json]:
    """The primitive arrays of an entity. In strict mode only the fields we write are
    required; Foxglove's optional ones (`colors`, `indices`) stay optional."""
    pose, color = _pose(strict), _color(strict)
    vector = _xyz(strict, "foxglove.Vector3")
    point = _xyz(strict, "foxglove.Point3")

    def prim(title: str, fields: dict[str, Json], optional: dict[str, Json] | None = None) -> Json:
        schema = _obj(fields, strict, title)
        schema["properties"].update(optional or {})
        return _array(schema)

    per_point = {"colors": _array(color), "indices": _array({"type": "integer", "minimum": 0})}
    # Foxglove's published schema requires `colors` and `indices` of a line; we always write
    # them, so strict mode requires them too.
    line_fields = {
        "type": _enum("foxglove.LineType", ("LINE_STRIP", "LINE_LOOP", "LINE_LIST")),
        "pose": pose,
        "thickness": _number(),
        "scale_invariant": {"type": "boolean"},
        "points": _array(point),
        "color": color,
        **per_point,
    }
    return {
        "arrows": prim(
            "foxglove.ArrowPrimitive",
            {
                "pose": pose,
                "shaft_length": _number(),
                "shaft_diameter": _number(),
                "head_length": _number(),
                "head_diameter": _number(),
                "color": color,
            },
        ),
        "cubes": prim("foxglove.CubePrimitive", {"pose": pose, "size": vector, "color": color}),
        "spheres": prim("foxglove.SpherePrimitive", {"pose": pose, "size": vector, "color": color}),
        "cylinders": prim(
            "foxglove.CylinderPrimitive",
            {
                "pose": pose,
                "size": vector,
                "bottom_scale": _number(),
                "top_scale": _number(),
                "color": color,
            },
        ),
        "lines": prim("foxglove.LinePrimitive", line_fields),
        "triangles": prim(
            "foxglove.TriangleListPrimitive",
            {"pose": pose, "points": _array(point), "color": color},
            per_point,
        ),
        "texts": prim(
            "foxglove.TextPrimitive",
            {
                "pose": pose,
                "billboard": {"type": "boolean"},
                "font_size": _number(),
                "scale_invariant": {"type": "boolean"},
                "color": color,
                "text": {"type": "string"},
            },
        ),
        "models": prim(
            "foxglove.ModelPrimitive",
            {
                "pose": pose,
                "scale": vector,
                "color": color,
                "override_color": {"type": "boolean"},
                "url": {"type": "string"},
                "media_type": {"type": "string"},
                "data": {"type": "string", "contentEncoding": "base64"},
            },
        ),
    }


def scene_update_schema(*, strict: bool = False) -> Json:
    """JSON Schema of foxglove.SceneUpdate (see the module docstring for `strict`)."""
    key_value = _obj({"key": {"type": "string"}, "value": {"type": "string"}}, strict)
    key_value["title"] = "foxglove.KeyValuePair"
    entity = _obj(
        {
            "timestamp": _time(strict),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": _time(strict, duration=True),
            "frame_locked": {"type": "boolean"},
            "metadata": _array(key_value),
            **_primitives(strict),
        },
        strict,
        "foxglove.SceneEntity",
    )
    deletion = _obj(
        {
            "timestamp": _time(strict),
            "type": _enum("foxglove.SceneEntityDeletionType", ("MATCHING_ID", "ALL")),
            "id": {"type": "string"},
        },
        strict,
        "foxglove.SceneEntityDeletion",
    )
    schema = _obj({"deletions": _array(deletion), "entities": _array(entity)}, strict)
    schema["title"] = SCHEMA_NAME
    schema["description"] = "An update to the entities displayed in a 3D scene"
    return schema


def schema_bytes() -> bytes:
    """The (published, non-strict) schema as the bytes of an MCAP schema record."""
    return json.dumps(scene_update_schema(), sort_keys=True).encode()


# ---------------------------------------------------------------------------- the messages


def _stamp(stamp_s: float) -> Json:
    ns = max(0, round(stamp_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


_COLORS: dict[tuple[float, float, float, float], Json] = {}
MAX_COLORS = 256
"""colors kept in `_COLORS` (the module's palette has a dozen)"""


def _rgba(color: tuple[float, float, float, float]) -> Json:
    """The Color of `color`: one dict per color, shared by every primitive drawn in it (an
    update is encoded, never changed in place)."""
    found = _COLORS.get(color)
    if found is None:
        found = dict(zip("rgba", color, strict=True))
        if len(_COLORS) < MAX_COLORS:
            _COLORS[color] = found
    return found


def _pose_of(x: float, y: float, z: float = 0.0, theta: float = 0.0) -> Json:
    # A rotation by theta about +z.
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)},
    }


def _point(x: float, y: float, z: float = 0.0) -> Json:
    return {"x": x, "y": y, "z": z}


LINE_STRIP, LINE_LIST = 0, 2


def _line(points: list[Json], color: Rgba, width: float, kind: int = LINE_STRIP) -> Json:
    # Closed shapes repeat their first point. Foxglove's schema requires `colors` and
    # `indices` even when empty (empty: one colour, every point in order).
    return {
        "type": kind,
        "pose": _pose_of(0.0, 0.0),
        "thickness": width,
        "scale_invariant": False,
        "points": points,
        "color": _rgba(color),
        "colors": [],
        "indices": [],
    }


def _circle_points(x: float, y: float, radius: float) -> list[Json]:
    step = 2 * math.pi / CIRCLE_SEGMENTS
    return [
        _point(x + radius * math.cos(i * step), y + radius * math.sin(i * step))
        for i in range(CIRCLE_SEGMENTS + 1)
    ]


def _entity(
    ident: str,
    stamp: Json,
    frame_id: str,
    *,
    arrows: list[Json] | None = None,
    spheres: list[Json] | None = None,
    cylinders: list[Json] | None = None,
    lines: list[Json] | None = None,
    texts: list[Json] | None = None,
) -> Json:
    return {
        "timestamp": stamp,
        "frame_id": frame_id,
        "id": ident,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
        "arrows": arrows or [],
        "cubes": [],
        "spheres": spheres or [],
        "cylinders": cylinders or [],
        "lines": lines or [],
        "triangles": [],
        "texts": texts or [],
        "models": [],
    }


def _body_sphere(
    body: BodyState, color: tuple[float, float, float, float], pose: Json | None = None
) -> Json:
    """The body as a sphere (at `pose`, the body's own pose as `_pose_of` gives it, if the
    caller has it already: an update is encoded, never changed, so primitives share it)."""
    diameter = 2 * max(body.radius, MIN_BODY_RADIUS)
    return {
        "pose": pose or _pose_of(body.pose.x, body.pose.y, 0.0, body.pose.theta),
        "size": {"x": diameter, "y": diameter, "z": diameter},
        "color": _rgba(color),
    }


def _robot_entity(
    body: BodyState,
    captor: bool,
    stamp: Json,
    frame_id: str,
    status: AgentStatus | None = None,
    sensing_range: float = 0.0,
) -> Json:
    if captor:
        color = arrow_color = CAPTOR_COLOR
    elif status is None:
        color = arrow_color = ROBOT_COLOR
    else:
        color = LAW_COLORS.get(status.law, ROBOT_COLOR)
        arrow_color = MODE_COLORS.get(status.mode, color)
    radius = max(body.radius, MIN_BODY_RADIUS)
    pose = _pose_of(body.pose.x, body.pose.y, 0.0, body.pose.theta)
    arrow = {
        "pose": pose,
        "shaft_length": 3 * radius,
        "shaft_diameter": 0.4 * radius,
        "head_length": 1.2 * radius,
        "head_diameter": 1.0 * radius,
        "color": _rgba(arrow_color),
    }
    label = {
        "pose": _pose_of(body.pose.x, body.pose.y + 2.5 * radius, 0.0),
        "billboard": True,
        "font_size": 14.0,
        "scale_invariant": True,
        "color": _rgba(color),
        "text": body.id,
    }
    lines = []
    if status is not None and status.mode == "avoidance":
        lines = _avoidance_lines(body, status, max(sensing_range, 4 * radius))
    entity = _entity(
        f"robot/{body.id}",
        stamp,
        frame_id,
        spheres=[_body_sphere(body, color, pose)],
        arrows=[arrow],
        texts=[label],
        lines=lines,
    )
    entity["metadata"] = [
        {"key": "v", "value": f"{body.twist.v:.3f}"},
        {"key": "w", "value": f"{body.twist.w:.3f}"},
    ]
    if status is not None:
        entity["metadata"] += [
            {"key": "law", "value": status.law},
            {"key": "mode", "value": status.mode},
            {"key": "range", "value": f"{status.range:.3f}"},
        ]
    return entity


SECTOR_STEP = math.radians(10.0)
"""Angular spacing of the rays that fill a blocked sector, rad."""


def _avoidance_lines(body: BodyState, status: AgentStatus, reach: float) -> list[Json]:
    """Point A (a segment from the robot to it) and the blocked sectors of H as rays out to
    `reach` m (the sensing range), every SECTOR_STEP rad and on both edges."""
    x, y = body.pose.x, body.pose.y
    rays: list[Json] = []
    for start, end in status.blocked:
        width = (end - start) % (2 * math.pi) or 2 * math.pi
        n = max(1, math.ceil(width / SECTOR_STEP))
        for i in range(n + 1):
            angle = start + width * i / n
            rays += [_point(x, y), _point(x + reach * math.cos(angle), y + reach * math.sin(angle))]
    lines = [_line(rays, BLOCKED_COLOR, 0.03, LINE_LIST)] if rays else []
    if status.waypoint is not None:
        ax, ay = status.waypoint
        lines.append(_line([_point(x, y), _point(ax, ay)], WAYPOINT_COLOR, 0.08))
    return lines


def trail_entity(
    ident: str,
    points: Sequence[tuple[float, float]],
    color: Rgba,
    stamp_s: float,
    frame_id: str = FRAME_ID,
) -> Json:
    """A trail (x, y in m, oldest first) as a line strip with the id `trail/{ident}`."""
    faded = (color[0], color[1], color[2], TRAIL_ALPHA)
    # Millimetres are plenty for a trail and keep the message short.
    line = _line([_point(round(px, 3), round(py, 3)) for px, py in points], faded, 0.05)
    return _entity(f"trail/{ident}", _stamp(stamp_s), frame_id, lines=[line])


def map_entities(world_map: Map, stamp_s: float = 0.0, frame_id: str = FRAME_ID) -> list[Json]:
    """The static part of the scene: obstacles and bounds."""
    stamp = _stamp(stamp_s)
    entities: list[Json] = []
    for obstacle in world_map.obstacles:
        if obstacle.kind == "circle":
            cylinder = {
                "pose": _pose_of(obstacle.x, obstacle.y, OBSTACLE_HEIGHT / 2),
                "size": {"x": 2 * obstacle.radius, "y": 2 * obstacle.radius, "z": OBSTACLE_HEIGHT},
                "bottom_scale": 1.0,
                "top_scale": 1.0,
                "color": _rgba(OBSTACLE_COLOR),
            }
            entities.append(
                _entity(f"obstacle/{obstacle.id}", stamp, frame_id, cylinders=[cylinder])
            )
        else:
            points = [_point(x, y) for x, y in obstacle.points]
            points.append(points[0])
            entities.append(
                _entity(
                    f"obstacle/{obstacle.id}",
                    stamp,
                    frame_id,
                    lines=[_line(points, OBSTACLE_COLOR, 0.1)],
                )
            )
    if world_map.bounds is not None:
        (x0, y0), (x1, y1) = world_map.bounds
        corners = [_point(x0, y0), _point(x1, y0), _point(x1, y1), _point(x0, y1), _point(x0, y0)]
        entities.append(
            _entity("bounds", stamp, frame_id, lines=[_line(corners, BOUNDS_COLOR, 0.05)])
        )
    return entities


def scene_update(
    state: WorldState,
    world_map: Map | None = None,
    *,
    include_map: bool = True,
    frame_id: str = FRAME_ID,
    statuses: Mapping[str, AgentStatus] | None = None,
    trails: Mapping[str, Sequence[tuple[float, float]]] | None = None,
) -> Json:
    """The SceneUpdate of one WorldState (plus the map's entities when `include_map`), with
    each robot drawn by its newest AgentStatus in `statuses` (robot id -> status) and the
    trails of `trails` (robot id or "goal" -> points, m, oldest first)."""
    stamp = _stamp(state.stamp)
    capture_radius = world_map.capture_radius if world_map is not None else 0.0
    goal_lines = []
    if capture_radius > 0:
        ring = _circle_points(state.goal.pose.x, state.goal.pose.y, capture_radius)
        goal_lines.append(_line(ring, GOAL_COLOR, 0.03))
    entities = [
        _entity(
            "goal",
            stamp,
            frame_id,
            spheres=[_body_sphere(state.goal, GOAL_COLOR)],
            lines=goal_lines,
        )
    ]
    captors = set(state.captured_by)
    statuses = statuses or {}
    sensing = world_map.sensing_range if world_map is not None else 0.0
    entities.extend(
        _robot_entity(robot, robot.id in captors, stamp, frame_id, statuses.get(robot.id), sensing)
        for robot in state.robots
    )
    for ident, points in (trails or {}).items():
        if len(points) < 2:
            continue
        status = statuses.get(ident)
        if ident == "goal":
            color = GOAL_COLOR
        else:
            color = ROBOT_COLOR if status is None else LAW_COLORS.get(status.law, ROBOT_COLOR)
        entities.append(trail_entity(ident, points, color, state.stamp, frame_id))
    if include_map and world_map is not None:
        entities.extend(map_entities(world_map, state.stamp, frame_id))
    for entity in entities:
        entity["metadata"].append({"key": "tick", "value": str(state.tick)})
    return {"deletions": [], "entities": entities}


_ENCODER = msgspec.json.Encoder()


def encode(update: Json) -> bytes:
    """Compact UTF-8 JSON of an update (msgspec: about 15x faster than the json module on an
    update of 20 robots)."""
    return _ENCODER.encode(update)


class Cadence:
    """When a log gets its next SceneUpdate (`PERIOD_S`) and whether it carries the map's
    entities (`MAP_PERIOD_S`, and at once after a new map). Times are int ns of log time."""

    _SLACK_NS = 1_000  # sim stamps are sums of float steps: 0.1 s may come out 1 ns short

    def __init__(self, period_s: float = PERIOD_S) -> None:
        self._period_ns = round(period_s * 1e9)
        self._map_period_ns = round(MAP_PERIOD_S * 1e9)
        self._last_ns: int | None = None
        self._last_map_ns: int | None = None

    def due(self, t_ns: int) -> bool:
        """True when a SceneUpdate should be written at `t_ns`."""
        return self._last_ns is None or t_ns - self._last_ns >= self._period_ns - self._SLACK_NS

    def sent(self, t_ns: int, *, with_map: bool) -> None:
        self._last_ns = t_ns
        if with_map:
            self._last_map_ns = t_ns

    def map_due(self, t_ns: int) -> bool:
        """True when the SceneUpdate at `t_ns` should carry the map's entities."""
        return (
            self._last_map_ns is None
            or t_ns - self._last_map_ns >= self._map_period_ns - self._SLACK_NS
        )

    def new_map(self) -> None:
        """A new map arrived: draw it with the next SceneUpdate."""
        self._last_map_ns = None
