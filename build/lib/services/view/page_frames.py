"""The JSON messages the built-in page draws from (text WebSocket messages, one object each).

Server to page:
- `hello` (on connecting, and again as `reset` when a new run begins): the world name, the
  colours (the same as the Foxglove scene's, services/log/scene.py), the map, every trail so
  far, and the trail rules, so that a viewer who joins late draws the arena at once;
- `map`: a new Map;
- `frame` (at most the frame rate): tick, sim time `stamp` (s), real-time factor, the goal and
  every robot as a row `[id, x, y, theta, radius, law, mode, alpha, range]` (m, rad; law, mode,
  alpha and range null until the robot's agent reported), the captors, every capture, the
  newest events;
- `focus`: the newest AgentStatus of the robot the page selected (for its polar diagram), or
  `status: null` when that robot has none.

Page to server: `{"select": ROBOT_ID}` or `{"select": null}`. Anything else gets an `error`
message naming the problem (web.py).
"""

from __future__ import annotations

import json
from typing import Any

from pursuit_msgs.models import AgentStatus, Map
from services.log import scene
from services.view.live import TRAIL_POINTS, TRAIL_SPACING_M, Snapshot

PAGE_TRAIL_BUDGET = 30_000
"""Trail points a page holds and draws in all: each of n trails keeps at most
min(TRAIL_POINTS, PAGE_TRAIL_BUDGET / n) (20 robots: 300; 1000 robots: 30), which bounds the
hello a late viewer gets (about 16 bytes a point) and the page's drawing time."""

FRAME_EVENTS = 20
"""Newest events carried by every frame (the page keeps what it has not seen, by number)."""


def _css(color: tuple[float, float, float, float]) -> str:
    r, g, b, a = color
    return f"rgba({round(r * 255)},{round(g * 255)},{round(b * 255)},{a:g})"


def palette() -> dict[str, Any]:
    """The scene's colours as CSS colours."""
    return {
        "laws": {law: _css(c) for law, c in scene.LAW_COLORS.items()},
        "modes": {mode: _css(c) for mode, c in scene.MODE_COLORS.items()},
        "robot": _css(scene.ROBOT_COLOR),
        "goal": _css(scene.GOAL_COLOR),
        "obstacle": _css(scene.OBSTACLE_COLOR),
        "bounds": _css(scene.BOUNDS_COLOR),
        "blocked": _css(scene.BLOCKED_COLOR),
    }


def _dumps(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def _map_json(world_map: Map | None) -> Any:
    return None if world_map is None else world_map.model_dump(mode="json")


def trail_cap(trails: int) -> int:
    """Points per trail on a page showing `trails` trails (see PAGE_TRAIL_BUDGET)."""
    return max(2, min(TRAIL_POINTS, PAGE_TRAIL_BUDGET // max(trails, 1)))


def hello(
    snap: Snapshot,
    trails: dict[str, list[tuple[float, float]]],
    world: str,
    *,
    reset: bool = False,
) -> str:
    """`trails` already cut to `trail_cap(len(trails))` points each."""
    return _dumps(
        {
            "type": "reset" if reset else "hello",
            "world": world,
            "gen": snap.gen,
            "palette": palette(),
            "map": _map_json(snap.world_map),
            "trails": trails,  # points already in mm (live.py)
            "trail_points": TRAIL_POINTS,
            "trail_budget": PAGE_TRAIL_BUDGET,
            "trail_spacing": TRAIL_SPACING_M,
        }
    )


def map_message(snap: Snapshot) -> str:
    return _dumps({"type": "map", "gen": snap.gen, "map": _map_json(snap.world_map)})


def frame(snap: Snapshot) -> str | None:
    """The frame of the snapshot's state, or None before any state."""
    state = snap.state
    if state is None:
        return None
    rows = []
    for body in state.robots:
        status = snap.statuses.get(body.id)
        p = body.pose
        row: list[Any] = [body.id, round(p.x, 3), round(p.y, 3), round(p.theta, 3), body.radius]
        if status is None:
            row += [None, None, None, None]
        else:
            row += [status.law, status.mode, round(status.alpha, 4), round(status.range, 3)]
        rows.append(row)
    goal = state.goal.pose
    events = [
        [seq, e.kind, e.robot_id, round(e.stamp, 3), e.detail[:200]]
        for seq, e in snap.events[-FRAME_EVENTS:]
    ]
    rtf = snap.rates.realtime_factor
    return _dumps(
        {
            "type": "frame",
            "gen": snap.gen,
            "tick": state.tick,
            "stamp": round(state.stamp, 4),
            "rtf": None if rtf is None else round(rtf, 3),
            "states_per_s": round(snap.rates.states_per_s, 1),
            "goal": [round(goal.x, 3), round(goal.y, 3), round(goal.theta, 3)],
            "robots": rows,
            "captured_by": list(state.captured_by),
            "captures": [[rid, round(t, 3)] for rid, t in snap.captures],
            "events": events,
        }
    )


def focus(robot_id: str, status: AgentStatus | None) -> str:
    return _dumps(
        {
            "type": "focus",
            "robot": robot_id,
            "status": None if status is None else status.model_dump(mode="json"),
        }
    )


def error(reason: str) -> str:
    return _dumps({"type": "error", "error": reason})
