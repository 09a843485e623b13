"""Wire messages (docs/INTERFACES.md §1): frozen pydantic models, UTF-8 JSON on zenoh and in MCAP.

Units: positions and distances in metres (the paper's unitless lengths), angles in radians
wrapped to (-pi, pi], speeds in m/s, turn rates in rad/s, `stamp` in simulated seconds since
the world's start, `tick` the world's step counter. Every float must be finite: NaN and
infinities are rejected at validation, so nothing non-finite crosses the wire.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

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


class ObservationBatch(_Message):
    """The observations an agent host's robots get in one put (`host/{host}/obs`): one tick's,
    at most one per robot."""

    observations: list[Observation]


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
