"""Wire messages (docs/INTERFACES.md §1): frozen pydantic models, UTF-8 JSON on zenoh and in MCAP.

Units: positions and distances in metres (the paper's unitless lengths), angles in radians
wrapped to (-pi, pi], speeds in m/s, turn rates in rad/s, `stamp` in simulated seconds since
the world's start, `tick` the world's step counter. Every float must be finite: NaN and
infinities are rejected at validation, so nothing non-finite crosses the wire.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator

ROBOT_ID_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
"""Robot ids are key-expression chunks: no '/', '*', '$', '?', '#' or spaces."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Length = Annotated[float, Field(allow_inf_nan=False, ge=0.0)]
RobotId = Annotated[str, StringConstraints(pattern=ROBOT_ID_PATTERN)]
Tick = Annotated[int, Field(ge=0, lt=2**53)]
Stamp = Annotated[float, Field(allow_inf_nan=False, ge=0.0, description="simulated seconds")]


class _Message(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore")


class Pose2D(_Message):
    x: Finite = Field(description="m")
    y: Finite = Field(description="m")
    theta: Finite = Field(0.0, description="heading, rad, counter-clockwise from +x")


class Twist2D(_Message):
    v: Finite = Field(0.0, description="forward speed, m/s")
    w: Finite = Field(0.0, description="turn rate, rad/s")


class BodyState(_Message):
    id: str = Field(description="robot id, or 'goal'")
    pose: Pose2D
    twist: Twist2D = Twist2D()
    radius: Length = Field(0.0, description="body radius, m")


class CircleObstacle(_Message):
    kind: Literal["circle"] = "circle"
    id: str
    x: Finite = Field(description="centre x, m")
    y: Finite = Field(description="centre y, m")
    radius: Length = Field(description="m")


class PolygonObstacle(_Message):
    """A convex polygon; `x, y, radius` is its enclosing circle, the shape guidance uses."""

    kind: Literal["polygon"] = "polygon"
    id: str
    points: list[tuple[Finite, Finite]] = Field(min_length=3, description="vertices, m")
    x: Finite = Field(description="enclosing circle centre x, m")
    y: Finite = Field(description="enclosing circle centre y, m")
    radius: Length = Field(description="enclosing circle radius, m")


Obstacle = Annotated[CircleObstacle | PolygonObstacle, Field(discriminator="kind")]


class Map(_Message):
    world: str = "default"
    run_id: str | None = Field(
        None, description="the world's run: a new one each time a world starts (None: unknown)"
    )
    bounds: tuple[tuple[Finite, Finite], tuple[Finite, Finite]] | None = Field(
        None, description="[[xmin, ymin], [xmax, ymax]], m; null for an unbounded plane"
    )
    obstacles: list[Obstacle] = []
    capture_radius: Length = Field(1.0, description="m")
    sensing_range: Length = Field(15.0, description="m")
    dt: Length = Field(0.01, description="physics step, s")


class RobotInfo(BaseModel):
    """A robot's resolved spec, as the world runs it (units as in the fields)."""

    model_config = ConfigDict(frozen=True, extra="ignore")
    id: str
    law: str
    alpha: float = Field(0.0, allow_inf_nan=False, description="DPGL deviation, rad")
    speed: float = Field(allow_inf_nan=False, ge=0.0, description="m/s")
    max_turn_rate: float = Field(allow_inf_nan=False, gt=0.0, description="rad/s")
    radius: float = Field(allow_inf_nan=False, ge=0.0, description="m")


class WorldMap(Map):
    """The Map the world publishes: the fields of docs/INTERFACES.md §1 plus robot specs and
    guidance parameters.
    A reader that knows only `Map` ignores the extra fields."""

    robots: list[RobotInfo] = Field([], description="resolved robot specs")
    guidance: dict[str, float | str] = Field({}, description="GuidanceParams fields")


class WorldState(_Message):
    tick: Tick
    stamp: Stamp
    goal: BodyState
    robots: list[BodyState]
    captured_by: list[str] = []


class Observation(_Message):
    tick: Tick
    stamp: Stamp
    robot: BodyState
    goal: BodyState
    obstacles: list[CircleObstacle] = Field(
        [], description="enclosing circles of the obstacles within sensing range"
    )
    neighbors: list[BodyState] = Field([], description="other robots within sensing range")


class VelocityCommand(_Message):
    robot_id: RobotId
    tick: Tick = Field(description="the observation tick this command answers")
    stamp: Stamp
    v: Finite = Field(description="forward speed, m/s")
    w: Finite = Field(description="turn rate, rad/s")


class BodyTable(_Message):
    """Bodies as columns: row k is body `id[k]` at (`x[k]`, `y[k]`, heading `theta[k]`),
    moving at `v[k]` m/s and turning at `w[k]` rad/s, of radius `radius[k]`; each list as
    long as `id`, each id once."""

    id: list[RobotId]
    x: list[Finite] = Field(description="m")
    y: list[Finite] = Field(description="m")
    theta: list[Finite] = Field(description="heading, rad")
    v: list[Finite] = Field(description="forward speed, m/s")
    w: list[Finite] = Field(description="turn rate, rad/s")
    radius: list[Length] = Field(description="m")

    @model_validator(mode="after")
    def _columns_alike(self) -> BodyTable:
        _same_lengths(self, ("id", "x", "y", "theta", "v", "w", "radius"))
        _each_once(self.id, "body")
        return self


class CircleTable(_Message):
    """Obstacles' enclosing circles as columns: row k is obstacle `id[k]` centred at
    (`x[k]`, `y[k]`) of radius `radius[k]`; each id once."""

    id: list[str]
    x: list[Finite] = Field(description="centre x, m")
    y: list[Finite] = Field(description="centre y, m")
    radius: list[Length] = Field(description="m")

    @model_validator(mode="after")
    def _columns_alike(self) -> CircleTable:
        _same_lengths(self, ("id", "x", "y", "radius"))
        _each_once(self.id, "obstacle")
        return self


def _each_once(ids: list[str], what: str) -> None:
    if len(set(ids)) != len(ids):
        raise ValueError(f"a {what} twice in one table")


def _same_lengths(table: BaseModel, fields: tuple[str, ...]) -> None:
    lengths = {f: len(getattr(table, f)) for f in fields}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"columns of unequal lengths: {lengths}")


class HostObservation(_Message):
    """What an agent host's robots observe at one tick, in one put on `host/{host}/obs`
    (docs/INTERFACES.md §1): the Observations of the robots in the first rows of `bodies`,
    each body and obstacle written once however many of them sense it.

    Robot k (k < len(sensed_robots)) is row k of `bodies`; it sees the goal at
    (`goal_x[k]`, `goal_y[k]`), moving at `goal_speed` on `goal_heading`; the robots it
    senses are the rows `sensed_robots[k]` of `bodies` and the obstacles it senses the rows
    `sensed_obstacles[k]` of `obstacles`, both in the order its own Observation lists them.
    The rows of `bodies` after the observed robots are the other robots that one of them
    senses."""

    tick: Tick
    stamp: Stamp
    bodies: BodyTable
    goal_x: list[Finite] = Field(description="the goal as each observed robot sees it, m")
    goal_y: list[Finite] = Field(description="m")
    goal_speed: Finite = Field(description="m/s")
    goal_heading: Finite = Field(description="rad")
    obstacles: CircleTable
    sensed_robots: list[list[Annotated[int, Field(ge=0)]]]
    sensed_obstacles: list[list[Annotated[int, Field(ge=0)]]]

    @model_validator(mode="after")
    def _rows_exist(self) -> HostObservation:
        observed = len(self.sensed_robots)
        _same_lengths(self, ("sensed_robots", "sensed_obstacles", "goal_x", "goal_y"))
        if observed > len(self.bodies.id):
            raise ValueError(f"{observed} observed robots but {len(self.bodies.id)} bodies")
        for rows, limit, what in (
            (self.sensed_robots, len(self.bodies.id), "bodies"),
            (self.sensed_obstacles, len(self.obstacles.id), "obstacles"),
        ):
            if any(j >= limit for row in rows for j in row):
                raise ValueError(f"a sensed row past the {limit} rows of {what}")
        if any(k in row for k, row in enumerate(self.sensed_robots)):
            raise ValueError("an observed robot senses itself")
        return self

    def observations(self) -> list[Observation]:
        """Each observed robot's Observation, in row order."""
        return expand_observations(
            self,
            body=BodyState,
            pose=Pose2D,
            twist=Twist2D,
            circle=CircleObstacle,
            observation=Observation,
        )


def expand_observations(
    host: Any, *, body: Any, pose: Any, twist: Any, circle: Any, observation: Any
) -> list[Any]:
    """The Observations of `host` (a HostObservation, or anything with its fields), each
    part made by the given type (the models, or `pursuit_msgs.views`' structs: the same
    field names)."""
    t, o = host.bodies, host.obstacles
    bodies = [
        body(id=i, pose=pose(x=x, y=y, theta=th), twist=twist(v=v, w=w), radius=r)
        for i, x, y, th, v, w, r in zip(t.id, t.x, t.y, t.theta, t.v, t.w, t.radius, strict=True)
    ]
    circles = [
        circle(id=i, x=x, y=y, radius=r)
        for i, x, y, r in zip(o.id, o.x, o.y, o.radius, strict=True)
    ]
    motion = twist(v=host.goal_speed, w=0.0)
    heading = host.goal_heading
    rows = zip(host.goal_x, host.goal_y, host.sensed_robots, host.sensed_obstacles, strict=True)
    return [
        observation(
            tick=host.tick,
            stamp=host.stamp,
            robot=bodies[k],
            goal=body(id="goal", pose=pose(x=gx, y=gy, theta=heading), twist=motion),
            obstacles=[circles[j] for j in sensed_o],
            neighbors=[bodies[j] for j in sensed_r],
        )
        for k, (gx, gy, sensed_r, sensed_o) in enumerate(rows)
    ]


class CommandBatch(_Message):
    """The commands of one agent host's round in one put (`host/{host}/cmd`): at most one per
    robot, each answering the tick it names."""

    commands: list[VelocityCommand]


class AgentStatus(_Message):
    robot_id: RobotId
    tick: Tick
    stamp: Stamp
    mode: Literal["pursuit", "avoidance", "captured", "waiting"]
    law: str
    alpha: Finite = Field(0.0, description="deviation angle alpha_0, rad")
    detour: Literal["left", "right"] | None = None
    waypoint: tuple[Finite, Finite] | None = Field(None, description="point A, m")
    range: Length = Field(description="distance robot-goal r, m")
    los: Finite = Field(description="line-of-sight angle lambda, rad")
    los_rate: Finite = Field(description="d lambda / dt, rad/s")
    theta_star: Finite = Field(0.0, description="desired heading, rad")
    blocked: list[tuple[Finite, Finite]] = Field(
        [], description="blocked sectors [start, end] of H, rad, counter-clockwise"
    )


EventKind = Literal[
    "started",
    "captured",
    "collision",
    "agent_joined",
    "agent_lost",
    "agent_refused",
    "agent_unresponsive",
    "agent_responsive",
    "agent_quarantined",
    "agent_readmitted",
    "robot_stopped",
    "robot_resumed",
    "command_rejected",
    "observation_rejected",
    "recorder_dropped",
    "recorder_unheard",
    "access_denied",
    "end",
]


class Event(_Message):
    tick: Tick
    stamp: Stamp
    kind: EventKind
    robot_id: str | None = None
    detail: str = ""
