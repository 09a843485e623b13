"""Wire messages (pursuit_msgs.models) <-> the core's types (sim_world, services.guidance).

The headless simulator and the networked processes build what a robot senses with the same two
functions, `observation_for` (world -> Observation) and `perception_from_observation`
(Observation -> guidance Perception), so guidance gets identical inputs on both paths: floats
survive the JSON round trip exactly (pydantic writes the shortest repr that parses back to the
same double).

What a robot observes (docs/INTERFACES.md §2): its own state; the goal's position
(`observed_goals()`,
noisy when the scenario says so) and its velocity (heading in `pose.theta`, speed in
`twist.v`); the enclosing circles of the obstacles and the robots inside its sensing range
(`World.sense`). Its size does not grow with the number of robots far away.

The Map carries, beyond the fields of docs/INTERFACES.md §1, the resolved robot specs and the
guidance
parameters (`WorldMap`), so that an agent started with nothing but `--robot ID` steers exactly
as the scenario says.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Sequence
from operator import itemgetter
from typing import TYPE_CHECKING, Any, get_args

import msgspec
import numpy as np
import numpy.typing as npt
from pydantic import BaseModel
from pydantic_core import to_json

from pursuit_msgs.codec import encode, max_bytes
from pursuit_msgs.models import (
    ROBOT_ID_PATTERN,
    AgentStatus,
    BodyState,
    CircleObstacle,
    CommandBatch,
    Event,
    EventKind,
    HostObservation,
    Observation,
    PolygonObstacle,
    RobotInfo,
    VelocityCommand,
    WorldMap,
    WorldState,
)
from pursuit_msgs.views import BodyView, CircleView, ObservationView
from services.guidance import Decision, GuidanceParams, Perception, RobotSpec
from services.guidance.errors import InvalidParameterError

ROBOT_ID = re.compile(ROBOT_ID_PATTERN)

if TYPE_CHECKING:
    from sim_world.scenario import Scenario
    from sim_world.world import World, WorldEvent

GOAL_ID = "goal"
EVENT_KINDS: frozenset[str] = frozenset(get_args(EventKind))


# -- JSON of plain data ----------------------------------------------------------------------


def _float_subclass(value: Any) -> float:
    # numpy's float64 is a float, and pydantic writes it as one; anything else goes to pydantic.
    if isinstance(value, float):
        return float(value)
    raise TypeError(type(value).__name__)


_MSGSPEC_JSON = msgspec.json.Encoder(enc_hook=_float_subclass).encode

SAME_JSON_BELOW = 1e16
"""Magnitude below which msgspec writes a float as pydantic does. At and above it (and for
non-finite floats) they differ: 5.6e19 against 5.6e+19, null against NaN."""


def _plain_json(data: Any) -> bytes:
    """`to_json(data)` of plain data whose every float is below `SAME_JSON_BELOW` in magnitude
    (the caller checks), by msgspec: the same bytes (tested, and for every string: each code
    point is escaped alike) in about half the time."""
    try:
        return _MSGSPEC_JSON(data)
    except TypeError:
        return to_json(data)


def _same_json(*arrays: npt.NDArray[np.float64]) -> bool:
    """True when every number of `arrays` is below `SAME_JSON_BELOW` in magnitude (finite)."""
    flat = np.concatenate([a.ravel() for a in arrays])
    return bool(np.abs(flat).max(initial=0.0) < SAME_JSON_BELOW)  # NaN: False


# -- world -> wire -------------------------------------------------------------------------


def _body(
    ident: str, x: float, y: float, theta: float, v: float, w: float, r: float
) -> dict[str, Any]:
    """A BodyState as the plain data it serializes to."""
    return {
        "id": ident,
        "pose": {"x": x, "y": y, "theta": theta},
        "twist": {"v": v, "w": w},
        "radius": r,
    }


def _goal_motion(world: World) -> tuple[float, float]:
    """The goal's (speed m/s, heading rad) as an Observation carries them."""
    vx, vy = (float(c) for c in world.goal_velocity())
    speed = math.hypot(vx, vy)
    heading = math.atan2(vy, vx) if speed > 0.0 else float(world.goal_pose()[2])
    return speed, heading


def _goal_body(world: World, goal_xy: Sequence[float]) -> dict[str, Any]:
    speed, heading = _goal_motion(world)
    return _body(GOAL_ID, float(goal_xy[0]), float(goal_xy[1]), heading, speed, 0.0, 0.0)


def observed_goal_velocity(world: World) -> tuple[float, float]:
    """The goal's [vx, vy] (m/s) as a robot's guidance gets it from an Observation
    (`perception_from_observation`): the same floats, so a headless batch step and an agent
    host's see the same input."""
    speed, heading = _goal_motion(world)
    return speed * math.cos(heading), speed * math.sin(heading)


class _Bodies:
    """The robots' rows as Python floats, read from the world once."""

    def __init__(self, world: World) -> None:
        self.ids = world.robot_ids
        poses, twists, radii = world.robot_poses(), world.robot_velocities(), world.robot_radii()
        self.numbers = (poses, twists, radii)
        """The arrays the rows come from."""
        self.poses: list[list[float]] = poses.tolist()
        self.twists: list[list[float]] = twists.tolist()
        self.radii: list[float] = radii.tolist()

    def body(self, j: int) -> dict[str, Any]:
        x, y, theta = self.poses[j]
        v, w = self.twists[j]
        return _body(self.ids[j], x, y, theta, v, w, self.radii[j])

    def plain_json(self) -> list[bytes]:
        """Every body's JSON by msgspec, from Structs laid out as `_body` (no dicts built):
        for numbers below `SAME_JSON_BELOW` (the caller checks)."""
        json = _MSGSPEC_JSON
        return [
            json(_BodyJson(ident, _PoseJson(x, y, theta), _TwistJson(v, w), r))
            for ident, (x, y, theta), (v, w), r in zip(
                self.ids, self.poses, self.twists, self.radii, strict=True
            )
        ]


class _PoseJson(msgspec.Struct):
    x: Any
    y: Any
    theta: Any


class _TwistJson(msgspec.Struct):
    v: Any
    w: Any


class _BodyJson(msgspec.Struct):
    """A BodyState as `_body` lays it out."""

    id: Any
    pose: Any
    twist: Any
    radius: Any


def _obstacle(world: World, k: int) -> dict[str, Any]:
    """Obstacle `k` as an Observation lists it: its enclosing circle."""
    x, y, r = world.obstacle_circles()[k].tolist()
    return {"kind": "circle", "id": str(world.obstacles[k].id), "x": x, "y": y, "radius": r}


def _observation_data(
    world: World, i: int, goal_xy: Sequence[float], tick: int, stamp: float
) -> dict[str, Any]:
    bodies = _Bodies(world)
    obstacle_idx, neighbor_idx = world.sense(i)
    return {
        "tick": int(tick),
        "stamp": float(stamp),
        "robot": bodies.body(i),
        "goal": _goal_body(world, goal_xy),
        "obstacles": [_obstacle(world, k) for k in obstacle_idx.tolist()],
        "neighbors": [bodies.body(j) for j in neighbor_idx.tolist()],
    }


def observation_for(
    world: World, i: int, goal_xy: Sequence[float], tick: int, stamp: float
) -> Observation:
    """What robot `i` senses at `tick` (sim time `stamp`), with the goal seen at `goal_xy`
    (a row of `world.observed_goals()`, drawn once per tick)."""
    return Observation.model_validate(_observation_data(world, i, goal_xy, tick, stamp))


def observation_payload(
    world: World, i: int, goal_xy: Sequence[float], tick: int, stamp: float
) -> bytes:
    """`encode(observation_for(...))`, built straight from the world's (finite) numbers.
    Same bytes (tested); the world's loop uses `TickPayloads`, which gives them too."""
    return to_json(_observation_data(world, i, goal_xy, tick, stamp))


def _state_header(world: World) -> dict[str, Any]:
    gx, gy, gtheta = world.goal_pose().tolist()
    vx, vy = world.goal_velocity().tolist()
    return {
        "tick": world.tick,
        "stamp": world.time,
        "goal": _body(GOAL_ID, gx, gy, gtheta, math.hypot(vx, vy), 0.0, 0.0),
    }


def _state_data(world: World) -> dict[str, Any]:
    bodies = _Bodies(world)
    return {
        **_state_header(world),
        "robots": [bodies.body(j) for j in range(len(bodies.ids))],
        "captured_by": list(world.captured_by),
    }


def world_state_from(world: World) -> WorldState:
    return WorldState.model_validate(_state_data(world))


def world_state_payload(world: World) -> bytes:
    """`encode(world_state_from(world))` without building the model (tested)."""
    return to_json(_state_data(world))


def _open(data: dict[str, Any]) -> bytes:
    """The JSON of `data` without its closing brace, for more fields to follow."""
    return to_json(data)[:-1]


class TickPayloads:
    """Every Observation and the WorldState of one tick as JSON, each body serialized once.

    The same bytes as `observation_payload` and `world_state_payload` (tested), built in time
    linear in the number of robots: the JSON of every robot body (and of each distinct
    observed goal) is made once per tick and the messages are joined from those pieces, the
    obstacles' JSON once per world (`obstacle_json`), and what each robot senses comes from
    `World.sense_all` (one pass for all robots). JSON objects are joined in the field order
    of the plain data above, so that one definition of each message's layout holds. With
    every number of the tick below `SAME_JSON_BELOW` (as a running world's are) the pieces are
    encoded by `_plain_json`.
    """

    def __init__(
        self,
        world: World,
        goals: npt.NDArray[np.float64],
        obstacle_json: Sequence[bytes],
    ) -> None:
        self.world = world
        bodies = _Bodies(world)
        self.n = len(bodies.ids)
        speed, heading = _goal_motion(world)
        plain = abs(speed) + abs(heading) < SAME_JSON_BELOW and _same_json(goals, *bodies.numbers)
        self._json = _plain_json if plain else to_json
        self._plain = plain
        self._rows = bodies
        self._numbers = bodies.numbers
        self._goal_array = goals
        self._goals = goals.tolist()
        self._goal_motion = speed, heading
        self._obstacle_ids = [str(o.id) for o in world.obstacles]
        self._obstacles = obstacle_json
        self._goal_json: dict[tuple[float, float], bytes] = {}
        self._head = _open({"tick": int(world.tick), "stamp": float(world.time)})

    @functools.cached_property
    def _bodies(self) -> list[bytes]:
        """Each robot's BodyState JSON, made on first use (a world of agent hosts only makes
        the hosts' column pieces, and the state's bodies from them)."""
        rows = self._rows
        return rows.plain_json() if self._plain else [to_json(rows.body(j)) for j in range(self.n)]

    def observations(self) -> list[bytes]:
        """Robot i's Observation payload at index i (made once)."""
        return self._observations

    @functools.cached_property
    def _observations(self) -> list[bytes]:
        sensed_obstacles, sensed_robots = self.world.sense_all()
        bodies, obstacles = self._bodies, self._obstacles
        head, goal = self._head, self._goal
        join = b",".join
        robot, goal_, obstacles_, neighbors, end = _OBSERVATION_PARTS
        return [
            b"".join(
                (
                    head,
                    robot,
                    bodies[i],
                    goal_,
                    goal(i),
                    obstacles_,
                    join([obstacles[k] for k in sensed_obstacles[i]]),
                    neighbors,
                    join([bodies[j] for j in sensed_robots[i]]),
                    end,
                )
            )
            for i in range(self.n)
        ]

    def host_observations(self, rows: Sequence[int]) -> list[bytes]:
        """The HostObservation payload of robots `rows` (ascending world indices), or a few
        of them, each of a part of the rows, when one would be over its byte limit: each
        robot's Observation as `observations()` has it, every body and obstacle in it once
        (`observations_in` gives them back, tested). Tables from the world's arrays and its
        sensed pairs, a few array operations for all the rows."""
        payload = self._host_observation(np.asarray(rows, dtype=np.intp))
        if len(payload) <= max_bytes(HostObservation) or len(rows) == 1:
            return [payload]  # a single robot's too large is the host's to refuse
        half = len(rows) // 2
        return self.host_observations(rows[:half]) + self.host_observations(rows[half:])

    def _host_observation(self, rows: npt.NDArray[np.intp]) -> bytes:
        world = self.world
        pairs = world.sensed_pairs()
        observed = np.zeros(self.n, dtype=bool)
        observed[rows] = True
        sensed = observed[pairs.robot_rows]
        robot_cols, robot_rows = pairs.robot_cols[sensed], pairs.robot_rows[sensed]
        sensed = observed[pairs.obstacle_rows]
        obstacle_cols, obstacle_rows = pairs.obstacle_cols[sensed], pairs.obstacle_rows[sensed]
        others = np.unique(robot_cols[~observed[robot_cols]])
        table = np.concatenate([rows, others])
        row_of = np.empty(self.n, dtype=np.intp)
        row_of[table] = np.arange(len(table))
        circles = np.unique(obstacle_cols)
        circle_of = np.empty(len(world.obstacles), dtype=np.intp)
        circle_of[circles] = np.arange(len(circles))
        bodies, obstacles = self._column_pieces
        pick, pick_circles = _picker(table.tolist()), _picker(circles.tolist())
        sensed_robots = _MSGSPEC_JSON(_per_row(rows, robot_rows, row_of[robot_cols]))
        sensed_obstacles = _MSGSPEC_JSON(_per_row(rows, obstacle_rows, circle_of[obstacle_cols]))
        mine = _picker(rows.tolist())
        return b"".join(
            [
                self._host_head,
                b',"bodies":',
                _json_columns(bodies, _BODY_COLUMNS, pick),
                b',"goal_x":[',
                b",".join(mine(bodies["goal_x"])),
                b'],"goal_y":[',
                b",".join(mine(bodies["goal_y"])),
                b"],",
                self._goal_motion_json,
                b',"obstacles":',
                _json_columns(obstacles, _CIRCLE_COLUMNS, pick_circles),
                b',"sensed_robots":',
                sensed_robots,
                b',"sensed_obstacles":',
                sensed_obstacles,
                b"}",
            ]
        )

    @functools.cached_property
    def _column_pieces(self) -> tuple[dict[str, list[bytes]], dict[str, list[bytes]]]:
        """Every robot's and obstacle's numbers as JSON, per column, each float formatted
        once a tick however many HostObservations carry it."""
        poses, twists, radii = self._numbers
        goals = self._goal_array
        circles = self.world.obstacle_circles().reshape(-1, 3)
        bodies = {
            "id": self._robot_id_json,
            "x": _json_pieces(poses[:, 0]),
            "y": _json_pieces(poses[:, 1]),
            "theta": _json_pieces(poses[:, 2]),
            "v": _json_pieces(twists[:, 0]),
            "w": _json_pieces(twists[:, 1]),
            "radius": _json_pieces(radii),
            "goal_x": _json_pieces(goals[:, 0]),
            "goal_y": _json_pieces(goals[:, 1]),
        }
        obstacles = {
            "id": [_MSGSPEC_JSON(i) for i in self._obstacle_ids],
            "x": _json_pieces(circles[:, 0]),
            "y": _json_pieces(circles[:, 1]),
            "radius": _json_pieces(circles[:, 2]),
        }
        return bodies, obstacles

    @functools.cached_property
    def _robot_id_json(self) -> list[bytes]:
        # The list's JSON splits at its commas into the ids' when no id holds a comma (as
        # none of ROBOT_ID_PATTERN does).
        ids = self.world.robot_ids
        pieces = _MSGSPEC_JSON(ids)[1:-1].split(b",") if ids else []
        return pieces if len(pieces) == len(ids) else [_MSGSPEC_JSON(i) for i in ids]

    @functools.cached_property
    def _host_head(self) -> bytes:
        return _MSGSPEC_JSON({"tick": int(self.world.tick), "stamp": float(self.world.time)})[:-1]

    @functools.cached_property
    def _goal_motion_json(self) -> bytes:
        speed, heading = self._goal_motion
        return _MSGSPEC_JSON({"goal_speed": speed, "goal_heading": heading})[1:-1]

    def _goal(self, i: int) -> bytes:
        gx, gy = self._goals[i]
        key = (gx, gy)
        found = self._goal_json.get(key)
        if found is None:
            speed, heading = self._goal_motion
            body = _body(GOAL_ID, gx, gy, heading, speed, 0.0, 0.0)
            found = self._goal_json[key] = self._json(body)
        return found

    def state(self) -> bytes:
        """The WorldState payload."""
        world = self.world
        if self._plain and "_column_pieces" in self.__dict__:
            # the numbers already formatted for the hosts' tables (the same JSON, tested)
            robots = _bodies_from_pieces(self._column_pieces[0])
        else:
            robots = b"".join([b"[", b",".join(self._bodies), b"]"])
        return b"".join(
            [
                _open(_state_header(world)),
                b',"robots":',
                robots,
                b',"captured_by":',
                to_json(list(world.captured_by)),
                b"}",
            ]
        )


_BODY_COLUMNS = ("id", "x", "y", "theta", "v", "w", "radius")
_CIRCLE_COLUMNS = ("id", "x", "y", "radius")


def _json_pieces(column: npt.NDArray[np.float64]) -> list[bytes]:
    """Each number of `column` as JSON (msgspec's shortest repr, as in a list of them)."""
    if not len(column):
        return []
    return _MSGSPEC_JSON(column.tolist())[1:-1].split(b",")


def _bodies_from_pieces(pieces: dict[str, list[bytes]]) -> bytes:
    """The JSON array of every robot's BodyState (as `_Bodies.plain_json` lays each out)
    from its numbers' JSON."""
    columns = [pieces[name] for name in _BODY_COLUMNS]
    bodies = [
        b"".join(
            (
                b'{"id":', i, b',"pose":{"x":', x, b',"y":', y, b',"theta":', theta,
                b'},"twist":{"v":', v, b',"w":', w, b'},"radius":', r, b"}",
            )
        )
        for i, x, y, theta, v, w, r in zip(*columns, strict=True)
    ]  # fmt: skip
    return b"".join([b"[", b",".join(bodies), b"]"])


Pick = Callable[[list[bytes]], Sequence[bytes]]
"""Gives some items of a list, in order"""


def _picker(rows: list[int]) -> Pick:
    """The `Pick` of items `rows`."""
    if len(rows) == 1:
        return lambda items: (items[rows[0]],)
    return itemgetter(*rows) if rows else lambda items: ()


def _json_columns(pieces: dict[str, list[bytes]], columns: Sequence[str], pick: Pick) -> bytes:
    """A table's JSON object: each column's pieces that `pick` picks, in order."""
    parts = [b"{"]
    for k, name in enumerate(columns):
        parts += [b',"' if k else b'"', name.encode(), b'":[', b",".join(pick(pieces[name])), b"]"]
    parts.append(b"}")
    return b"".join(parts)


def _per_row(
    rows: npt.NDArray[np.intp], owners: npt.NDArray[np.intp], values: npt.NDArray[np.intp]
) -> list[list[int]]:
    """`values` as one list per robot of `rows` (ascending; `owners` ascending too: the
    robot each value belongs to)."""
    starts = np.searchsorted(owners, rows).tolist()
    ends = np.searchsorted(owners, rows, side="right").tolist()
    flat = values.tolist()
    return [flat[a:b] for a, b in zip(starts, ends, strict=True)]


_OBSERVATION_PARTS = (b',"robot":', b',"goal":', b',"obstacles":[', b'],"neighbors":[', b"]}")
"""An Observation after its tick and stamp, around its robot, goal, obstacles and
neighbours (JSON)."""


def obstacle_json(world: World) -> list[bytes]:
    """Each obstacle's JSON as an Observation lists it (the obstacles do not move)."""
    return [to_json(_obstacle(world, k)) for k in range(len(world.obstacles))]


def map_from(world: World, name: str, params: GuidanceParams) -> WorldMap:
    """The world's static map, robot specs and guidance parameters."""
    obstacles: list[CircleObstacle | PolygonObstacle] = []
    for record in world.obstacles:
        if record.points is not None and len(record.points) >= 3:
            obstacles.append(
                PolygonObstacle(
                    id=str(record.id),
                    points=[(float(x), float(y)) for x, y in record.points],
                    x=float(record.x),
                    y=float(record.y),
                    radius=float(record.radius),
                )
            )
        else:
            obstacles.append(
                CircleObstacle(
                    id=str(record.id),
                    x=float(record.x),
                    y=float(record.y),
                    radius=float(record.radius),
                )
            )
    bounds = world.bounds
    return WorldMap(
        world=name,
        bounds=None
        if bounds is None
        else (
            (float(bounds[0][0]), float(bounds[0][1])),
            (float(bounds[1][0]), float(bounds[1][1])),
        ),
        obstacles=obstacles,
        capture_radius=float(world.capture_radius),
        sensing_range=float(world.sensing_range),
        dt=float(world.dt),
        robots=[robot_info(spec) for spec in world.specs],
        guidance={k: v if isinstance(v, str) else float(v) for k, v in params._asdict().items()},
    )


def robot_info(spec: Any) -> RobotInfo:
    """From anything with RobotSpec's fields (a RobotSpec, a scenario robot)."""
    return RobotInfo(
        id=str(spec.id),
        law=str(spec.law),
        alpha=float(spec.alpha or 0.0),
        speed=float(spec.speed),
        max_turn_rate=float(spec.max_turn_rate),
        radius=float(spec.radius),
    )


def event_from(event: WorldEvent, tick: int, stamp: float) -> Event | None:
    """The wire Event of a world event; None for a kind the wire does not know."""
    if event.kind not in EVENT_KINDS:
        return None
    return Event(
        tick=tick, stamp=stamp, kind=event.kind, robot_id=event.robot_id, detail=event.detail
    )


def robot_specs(world: World) -> list[RobotSpec]:
    """The guidance specs of the world's robots, in robot order."""
    return list(world.specs)


def guidance_params(scenario: Scenario) -> GuidanceParams:
    """The scenario's guidance parameters: its sensing range and capture radius, its
    `guidance:` overrides, the guidance core's defaults for the rest."""
    overrides = {k: v for k, v in scenario.guidance.model_dump().items() if v is not None}
    return GuidanceParams(
        **{
            **overrides,
            "sensing_range": float(scenario.sensing.range),
            "capture_radius": float(scenario.capture_radius),
        }
    )


def perception_for(world: World, i: int, goal_xy: Sequence[float]) -> Perception:
    """`perception_from_observation(observation_for(world, i, goal_xy, ...))` without building
    the message: the headless simulator's fast path. Same floats, same order (tested)."""
    poses = world.robot_poses()
    obstacle_idx, neighbor_idx = world.sense(i)
    if len(neighbor_idx):
        radii = world.robot_radii()
        neighbors = np.column_stack([poses[neighbor_idx, :2], radii[neighbor_idx]])
        speeds = world.robot_velocities()[neighbor_idx, 0]
        velocities = velocity_vectors(speeds, poses[neighbor_idx, 2])
    else:
        neighbors = np.zeros((0, 3))
        velocities = np.zeros((0, 2))
    return Perception(
        stamp=world.time,
        pose=(float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2])),
        goal=(float(goal_xy[0]), float(goal_xy[1])),
        goal_velocity=observed_goal_velocity(world),
        obstacles=world.obstacle_circles()[obstacle_idx] if len(obstacle_idx) else np.zeros((0, 3)),
        neighbors=neighbors,
        neighbor_velocities=velocities,
    )


EACH_UP_TO = 1
EACH_INDEPENDENT_UP_TO = 4
"""`perceptions_for` senses robot by robot up to this many robots (more when they do not sense
each other, which makes each robot's perception cheap): measured crossovers 2 and 4-5."""


def perceptions_for(world: World, goals: npt.NDArray[np.float64]) -> list[Perception]:
    """`[perception_for(world, i, goals[i]) for i in range(world.n)]` from one
    `World.sensed_pairs()` pass and whole-array rows: the same floats (tested), in a few array
    operations for all robots. The arrays are views of shared ones: guidance only reads them."""
    n = world.n
    if n <= EACH_UP_TO or (world.independent_robots and n <= EACH_INDEPENDENT_UP_TO):
        return [perception_for(world, i, goals[i]) for i in range(n)]
    poses = world.robot_poses()
    pairs = world.sensed_pairs()
    bodies = np.column_stack([poses[:, :2], world.robot_radii()])
    velocities = velocity_vectors(world.robot_velocities()[:, 0], poses[:, 2])
    # Every pair's rows at once, sorted by robot: each robot's are a slice (a read-only view).
    sensed_obstacles = world.obstacle_circles()[pairs.obstacle_cols]
    sensed_bodies = bodies[pairs.robot_cols]
    sensed_velocities = velocities[pairs.robot_cols]
    for shared in (sensed_obstacles, sensed_bodies, sensed_velocities):
        shared.flags.writeable = False
    rows = np.arange(n + 1)
    o_cut = np.searchsorted(pairs.obstacle_rows, rows).tolist()
    r_cut = np.searchsorted(pairs.robot_rows, rows).tolist()
    stamp = world.time
    goal_velocity = observed_goal_velocity(world)
    out = []
    for i, (pose, goal) in enumerate(zip(poses.tolist(), goals.tolist(), strict=True)):
        a, b = o_cut[i], o_cut[i + 1]
        c, d = r_cut[i], r_cut[i + 1]
        out.append(
            Perception(
                stamp=stamp,
                pose=(pose[0], pose[1], pose[2]),
                goal=(goal[0], goal[1]),
                goal_velocity=goal_velocity,
                obstacles=sensed_obstacles[a:b],
                neighbors=sensed_bodies[c:d],
                neighbor_velocities=sensed_velocities[c:d],
            )
        )
    return out


def robot_velocity_vectors(world: World) -> np.ndarray:
    """(N, 2) [vx, vy] (m/s) of every robot: its speed over the last step along its heading,
    what an observation's neighbour carries (`perception_from_observation`)."""
    return velocity_vectors(world.robot_velocities()[:, 0], world.robot_poses()[:, 2])


def velocity_vectors(speed: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(J, 2) [vx, vy] (m/s) of bodies moving at `speed` (m/s) on `heading` (rad): one rule
    for the headless run, the observations' neighbours and an agent host's own robots."""
    return np.column_stack([speed * np.cos(heading), speed * np.sin(heading)])


# -- wire -> guidance ------------------------------------------------------------------------


def _circles(
    bodies: Sequence[CircleObstacle | CircleView] | Sequence[BodyState | BodyView],
) -> np.ndarray:
    rows = [
        (b.pose.x, b.pose.y, b.radius)
        if isinstance(b, BodyState | BodyView)
        else (b.x, b.y, b.radius)
        for b in bodies
    ]
    return np.array(rows, dtype=float).reshape(len(rows), 3)


def goal_velocity_of(obs: Observation | ObservationView) -> tuple[float, float]:
    """The goal's [vx, vy] (m/s) as guidance gets it from an Observation."""
    goal = obs.goal
    speed = goal.twist.v
    return speed * math.cos(goal.pose.theta), speed * math.sin(goal.pose.theta)


def perception_from_observation(obs: Observation | ObservationView) -> Perception:
    """What guidance gets from an Observation (the model or its fast view: same floats)."""
    goal = obs.goal
    return Perception(
        stamp=obs.stamp,
        pose=(obs.robot.pose.x, obs.robot.pose.y, obs.robot.pose.theta),
        goal=(goal.pose.x, goal.pose.y),
        goal_velocity=goal_velocity_of(obs),
        obstacles=_circles(obs.obstacles),
        neighbors=_circles(obs.neighbors),
        neighbor_velocities=velocity_vectors(
            np.array([b.twist.v for b in obs.neighbors], dtype=float),
            np.array([b.pose.theta for b in obs.neighbors], dtype=float),
        ),
    )


def spec_from_info(
    info: RobotInfo, *, law: str | None = None, alpha: float | None = None
) -> RobotSpec:
    return RobotSpec(
        id=info.id,
        law=law or info.law,
        alpha=info.alpha if alpha is None else alpha,
        speed=info.speed,
        max_turn_rate=info.max_turn_rate,
        radius=info.radius,
    )


def params_from_map(world_map: WorldMap) -> GuidanceParams:
    """The map's guidance parameters; fields it lacks take GuidanceParams' defaults, and the
    sensing range and capture radius always follow the map's own."""
    defaults = GuidanceParams()._asdict()
    known: dict[str, Any] = {}
    for k, v in world_map.guidance.items():
        if k in defaults:
            # Each field keeps its own type (a name stays a string, a number a float).
            known[k] = str(v) if isinstance(defaults[k], str) else _number(k, v)
    known["sensing_range"] = world_map.sensing_range
    known["capture_radius"] = world_map.capture_radius
    return GuidanceParams(**known)


def _number(field: str, value: float | str) -> float:
    try:
        return float(value)
    except ValueError:
        raise InvalidParameterError(field, value, "a number") from None


# -- guidance -> wire ------------------------------------------------------------------------


# -- an agent host's batches ---------------------------------------------------------------


def command_batches(commands: Sequence[bytes]) -> list[bytes]:
    """CommandBatch payloads holding `commands` (VelocityCommand payloads), in order, as few
    as keep each within its byte limit: the bytes of `encode(CommandBatch(...))` (tested)."""
    return _batches(b'{"commands":[', commands, max_bytes(CommandBatch))


def _batches(head: bytes, items: Sequence[bytes], limit: int) -> list[bytes]:
    # An item too large for any batch goes alone: the receiver refuses it as oversized.
    out: list[bytes] = []
    chunk: list[bytes] = []
    size = len(head) + 2  # the head and `]}`
    for item in items:
        if chunk and size + len(item) + 1 > limit:
            out.append(b"".join([head, b",".join(chunk), b"]}"]))
            chunk, size = [], len(head) + 2
        chunk.append(item)
        size += len(item) + 1
    if chunk:
        out.append(b"".join([head, b",".join(chunk), b"]}"]))
    return out


def decision_to_command(robot_id: str, tick: int, stamp: float, d: Decision) -> VelocityCommand:
    """The command answering observation `tick`."""
    return VelocityCommand(robot_id=robot_id, tick=tick, stamp=stamp, v=d.v, w=d.w)


class _CommandJson(msgspec.Struct):
    """A VelocityCommand's fields in its order: msgspec writes a Struct like the dict of its
    fields, without building one (half the time of a dict of them)."""

    robot_id: Any
    tick: Any
    stamp: Any
    v: Any
    w: Any


class _StatusJson(msgspec.Struct):
    """An AgentStatus's fields in its order, as `_CommandJson`."""

    robot_id: Any
    tick: Any
    stamp: Any
    mode: Any
    law: Any
    alpha: Any
    detour: Any
    waypoint: Any
    range: Any
    los: Any
    los_rate: Any
    theta_star: Any
    blocked: Any


def command_payload(robot_id: str, tick: int, stamp: float, d: Decision) -> bytes:
    """`encode(decision_to_command(...))` without building the model when the numbers are
    finite (guidance's always are): the headless log's hot path. Same bytes (tested)."""
    return command_json(robot_id, tick, stamp, d.v, d.w)


def command_json(robot_id: str, tick: int, stamp: float, v: float, w: float) -> bytes:
    """`command_payload` of a decision of command (`v`, `w`)."""
    fields = _CommandJson(robot_id, tick, stamp, v, w)
    size = abs(stamp) + abs(v) + abs(w)
    if size < SAME_JSON_BELOW:
        return _plain_json(fields)
    return _slow_json(
        fields, size, lambda: VelocityCommand(robot_id=robot_id, tick=tick, stamp=stamp, v=v, w=w)
    )


_MODES = frozenset(("pursuit", "avoidance", "captured"))
_DETOURS = frozenset(("left", "right"))


def status_payload(spec: RobotSpec, tick: int, stamp: float, d: Decision) -> bytes:
    """`encode(decision_to_status(...))` without building the model when the numbers are
    finite and the robot id a valid one, as `command_payload`. Same bytes (tested)."""
    _, _, mode, theta_star, detour, waypoint, range_, los, los_rate, blocked = d  # no lookups
    size = abs(stamp) + abs(spec.alpha) + abs(range_) + abs(los) + abs(los_rate)
    size += abs(theta_star)
    if waypoint is not None:
        size += abs(waypoint[0]) + abs(waypoint[1])
    for start, end in blocked:
        size += abs(start) + abs(end)
    if not _valid_id(spec.id):
        return encode(decision_to_status(spec, tick, stamp, d))
    fields = _StatusJson(
        spec.id,
        tick,
        stamp,
        mode if mode in _MODES else "waiting",
        spec.law,
        spec.alpha,
        detour if detour in _DETOURS else None,
        waypoint,
        max(0.0, range_),
        los,
        los_rate,
        theta_star,
        blocked,
    )
    if size < SAME_JSON_BELOW:
        return _plain_json(fields)
    return _slow_json(fields, size, lambda: decision_to_status(spec, tick, stamp, d))


def _slow_json(fields: msgspec.Struct, size: float, model: Callable[[], BaseModel]) -> bytes:
    """The JSON of a model's plain `fields` whose floats' magnitudes sum to `size`, at or
    above `SAME_JSON_BELOW` (below it, `_plain_json` writes them): a finite sum goes to
    pydantic (as the dict of the fields); a non-finite one to the model, which says what is
    wrong (one that only overflows the sum gives the same bytes there)."""
    if math.isfinite(size):
        return to_json(msgspec.structs.asdict(fields))
    return encode(model())


@functools.lru_cache(maxsize=4096)
def _valid_id(robot_id: str) -> bool:
    return ROBOT_ID.fullmatch(robot_id) is not None


def decision_to_status(spec: RobotSpec, tick: int, stamp: float, d: Decision) -> AgentStatus:
    mode = d.mode if d.mode in ("pursuit", "avoidance", "captured") else "waiting"
    return AgentStatus(
        robot_id=spec.id,
        tick=tick,
        stamp=stamp,
        mode=mode,
        law=spec.law,
        alpha=spec.alpha,
        detour=d.detour if d.detour in ("left", "right") else None,
        waypoint=d.waypoint,
        range=max(0.0, d.range),
        los=d.los,
        los_rate=d.los_rate,
        theta_star=d.theta_star,
        blocked=list(d.blocked),
    )
