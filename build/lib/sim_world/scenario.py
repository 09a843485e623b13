"""Scenario files (docs/INTERFACES.md §3): YAML validated by frozen pydantic models.

Units: metres, seconds, radians, m/s, rad/s. Every float must be finite. `load_scenario` and
`parse_scenario` raise `ScenarioError` with one line "<file>: <field path>: <problem>".

`Scenario.robots` is the resolved list: the explicit `robots:` entries followed by the robots
that the `swarm:` block(s) generate, placed deterministically from `seed` (see `swarm.py`).
`independent_robots: true` makes the robots invisible and intangible to each other, so that
several single-robot runs (the paper's experiments, one per law) share one world and one goal;
by default robots are obstacles to each other. A robot's start heading may be left out
(None): the world then starts it on its law's initial desired heading θ* (λ + α for
vpgl/dpgl, λ for pn).
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from pursuit_msgs.errors import NO_SUCH_FILE, ConfigError
from sim_world.geometry import ObstacleGeometry, Shape, circle_shape, polygon_shape
from sim_world.swarm import Surroundings, expand_swarms

ROBOT_ID_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(allow_inf_nan=False, gt=0.0)]
NonNegative = Annotated[float, Field(allow_inf_nan=False, ge=0.0)]
Point = tuple[Finite, Finite]
RobotId = Annotated[str, Field(pattern=ROBOT_ID_PATTERN)]
Law = Literal["vpgl", "dpgl", "pn"]

HALF_PI = 0.5 * math.pi


class ScenarioError(ConfigError):
    """A scenario that cannot be used; the message is one line "<file>: <field>: <problem>"."""

    def __init__(self, source: str, field: str, problem: str) -> None:
        where = f"{source}: {field}: " if field else f"{source}: "
        super().__init__(where + problem)
        self.source = source
        self.field = field
        self.problem = problem


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# -- goal motion ----------------------------------------------------------------------------


class Straight(_Model):
    """Constant velocity; speed 0 is a fixed goal."""

    kind: Literal["straight"]
    speed: NonNegative = Field(description="m/s")
    heading: Finite = Field(0.0, description="rad")


class Circle(_Model):
    """Constant speed and turn rate: a circle of radius speed / |turn_rate|."""

    kind: Literal["circle"]
    speed: NonNegative
    heading: Finite = 0.0
    turn_rate: Finite = Field(description="rad/s, > 0 counter-clockwise")


class Zigzag(_Model):
    """Straight legs at ±φ about `heading`, sweeping `amplitude` (m) either side of the mean
    line once per `period` (s): sin φ = 4·amplitude / (speed·period), which must be ≤ 1."""

    kind: Literal["zigzag"]
    speed: NonNegative
    heading: Finite = 0.0
    amplitude: Positive = Field(description="m, lateral excursion either side")
    period: Positive = Field(description="s, one full zig and zag")

    @model_validator(mode="after")
    def _reachable(self) -> Zigzag:
        if 4.0 * self.amplitude > self.speed * self.period and self.speed > 0.0:
            raise ValueError(
                f"amplitude: 4*amplitude must be <= speed*period "
                f"(got {self.amplitude:g} with speed*period {self.speed * self.period:g})"
            )
        return self


class RandomTurns(_Model):
    """Straight legs; after exponentially distributed intervals (mean `mean_interval` s) the
    heading jumps by a uniform draw in [-max_turn, max_turn] (rad)."""

    kind: Literal["random_turns"]
    speed: NonNegative
    heading: Finite = 0.0
    mean_interval: Positive = Field(description="s")
    max_turn: Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=math.pi)] = HALF_PI


class Evasive(_Model):
    """Flees the nearest pursuer within `flee_range` (m), else cruises straight on."""

    kind: Literal["evasive"]
    speed: NonNegative
    heading: Finite = 0.0
    flee_range: Positive = Field(description="m")


class Waypoints(_Model):
    """Visits `points` in order at `speed`; `loop` starts over, else it stops at the last."""

    kind: Literal["waypoints"]
    speed: NonNegative
    points: list[Point] = Field(min_length=1)
    loop: bool = False


class External(_Model):
    """Velocity set from outside (`Maneuver.set_velocity`); starts at `speed`, `heading`."""

    kind: Literal["external"]
    speed: NonNegative = 0.0
    heading: Finite = 0.0


Motion = Annotated[
    Straight | Circle | Zigzag | RandomTurns | Evasive | Waypoints | External,
    Field(discriminator="kind"),
]


class Goal(_Model):
    start: Point = Field(description="m")
    motion: Motion = Straight(kind="straight", speed=0.0)


# -- robots, obstacles, swarm --------------------------------------------------------------


def _check_alpha(law: str | None, alpha: float) -> float:
    if law == "dpgl" and not abs(alpha) < HALF_PI:
        raise ValueError(f"|alpha| must be < pi/2 (got {alpha!r})")
    if law in ("vpgl", "pn") and alpha != 0.0:
        raise ValueError(f"alpha applies only to law dpgl (got {alpha!r} for {law})")
    return alpha


class Robot(_Model):
    """A pursuer. `start` is [x, y] or [x, y, heading]; `alpha` (rad) is the DPGL deviation α₀,
    positive turns the velocity counter-clockwise from the LOS."""

    id: RobotId
    start: tuple[Finite, ...] = Field(min_length=2, max_length=3, description="m, m[, rad]")
    speed: Positive = Field(description="m/s")
    law: Law
    alpha: Finite = Field(0.0, description="rad, DPGL only, |alpha| < pi/2")
    radius: Positive = Field(0.3, description="m")
    max_turn_rate: Positive = Field(3.0, description="rad/s")

    @field_validator("alpha")
    @classmethod
    def _alpha(cls, alpha: float, info: ValidationInfo) -> float:
        return _check_alpha(info.data.get("law"), alpha)

    @property
    def xy(self) -> tuple[float, float]:
        return (self.start[0], self.start[1])

    @property
    def heading(self) -> float | None:
        """Start heading (rad), None for "the law's initial θ*"."""
        return self.start[2] if len(self.start) == 3 else None


class CircleObstacleSpec(_Model):
    kind: Literal["circle"]
    center: Point = Field(description="m")
    radius: Positive = Field(description="m")
    id: RobotId | None = None

    def shape(self) -> Shape:
        return circle_shape(self.center[0], self.center[1], self.radius)


class PolygonObstacleSpec(_Model):
    kind: Literal["polygon"]
    points: list[Point] = Field(min_length=3, max_length=64, description="m, convex")
    id: RobotId | None = None

    @field_validator("points")
    @classmethod
    def _convex(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        polygon_shape(points)  # raises ValueError naming the problem
        return points

    def shape(self) -> Shape:
        return polygon_shape(self.points)


ObstacleSpec = Annotated[CircleObstacleSpec | PolygonObstacleSpec, Field(discriminator="kind")]


class Ring(_Model):
    kind: Literal["ring"]
    center: Point
    radius: Positive


class Box(_Model):
    kind: Literal["box"]
    min: Point
    max: Point

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        if not (self.min[0] < self.max[0] and self.min[1] < self.max[1]):
            raise ValueError("max: must be greater than min in x and y")
        return self


class RandomPlacement(_Model):
    """Uniform within the scenario's bounds."""

    kind: Literal["random"]


Placement = Annotated[Ring | Box | RandomPlacement, Field(discriminator="kind")]


class Swarm(_Model):
    """`count` robots placed by `placement`; DPGL deviations spread evenly over
    `alpha_spread` (rad) in robot order; ids `id_prefix` + zero-padded index."""

    count: Annotated[int, Field(ge=1, le=100_000)]
    placement: Placement
    speed: Positive
    law: Law
    alpha_spread: tuple[Finite, Finite] = (0.0, 0.0)
    id_prefix: Annotated[str, Field(pattern=r"^[A-Za-z0-9_\-]{1,48}$")] | None = None
    radius: Positive = 0.3
    max_turn_rate: Positive = 3.0

    @field_validator("alpha_spread")
    @classmethod
    def _spread(cls, spread: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
        if spread[0] > spread[1]:
            raise ValueError(f"min must be <= max (got {list(spread)})")
        for a in spread:
            _check_alpha(info.data.get("law"), a)
        return spread


# -- the scenario ---------------------------------------------------------------------------


class End(_Model):
    on: Literal["first_capture", "all_captured"] = "first_capture"
    max_time: Positive = Field(600.0, description="sim s")


class Sensing(_Model):
    range: Positive = Field(15.0, description="m")
    noise_std: NonNegative = Field(0.0, description="m, Gaussian noise on the sensed goal")


class GuidanceOverrides(_Model):
    """Optional guidance tuning; None keeps the guidance core's default."""

    heading_gain: NonNegative | None = None
    safety_margin: NonNegative | None = None
    pn_gain: Finite | None = None
    robot_avoidance: Literal["velocity", "static"] | None = Field(
        None,
        description="how robots avoid each other: velocity-obstacle beams shared between the "
        "two robots, or the paper's beam of a static circle",
    )


Bounds = tuple[Point, Point]


class Scenario(_Model):
    """One scenario. `robots` (YAML key `robots`) is the resolved list, swarm expanded."""

    name: Annotated[str, Field(min_length=1, max_length=128)]
    dt: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1.0)] = Field(
        0.01, description="physics step, s"
    )
    capture_radius: Positive = Field(1.0, description="m")
    end: End = End()
    seed: int | None = None
    goal: Goal
    explicit_robots: list[Robot] = Field(default_factory=list, alias="robots")
    swarm: Swarm | list[Swarm] | None = None
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    sensing: Sensing = Sensing()
    bounds: Bounds | None = Field(None, description="[[xmin, ymin], [xmax, ymax]], m")
    guidance: GuidanceOverrides = GuidanceOverrides()
    independent_robots: bool = Field(
        False,
        description="robots neither sense nor touch each other: side-by-side single-robot "
        "runs (the paper's experiments) in one world",
    )

    _resolved: tuple[Robot, ...] = PrivateAttr(default=())

    @field_validator("bounds")
    @classmethod
    def _bounds(cls, bounds: Bounds | None) -> Bounds | None:
        if bounds is not None and not (bounds[0][0] < bounds[1][0] and bounds[0][1] < bounds[1][1]):
            raise ValueError("need xmin < xmax and ymin < ymax")
        return bounds

    @model_validator(mode="after")
    def _resolve(self) -> Scenario:
        self._check_obstacle_ids()
        if self.bounds is not None:
            if not _inside(self.goal.start, self.bounds):
                raise ValueError("goal.start: outside bounds")
            for k, r in enumerate(self.explicit_robots):
                if not _inside(r.xy, self.bounds):
                    raise ValueError(f"robots.{k}.start: outside bounds")
        geometry = self.obstacle_geometry()
        for k, r in enumerate(self.explicit_robots):
            if geometry.count:
                d = geometry.surface_distance(np.array([r.xy]))[0]
                j = int(d.argmin())
                if d[j] < 0.0:
                    raise ValueError(f"robots.{k}.start: inside obstacle {self.obstacle_ids()[j]}")
        around = Surroundings(
            seed=self.seed if self.seed is not None else 0,
            discs=[(r.start[0], r.start[1], r.radius) for r in self.explicit_robots],
            goal=(self.goal.start[0], self.goal.start[1]),
            capture_radius=self.capture_radius,
            bounds=self.bounds,
            geometry=geometry,
        )
        single = not isinstance(self.swarm, list)
        swarm_robots = [
            Robot(**r._asdict()) for r in expand_swarms(self.swarms(), around, single=single)
        ]
        seen: dict[str, str] = {}
        resolved = [*self.explicit_robots, *swarm_robots]
        for k, r in enumerate(resolved):
            where = f"robots.{k}.id" if k < len(self.explicit_robots) else "swarm.id_prefix"
            if r.id in seen:
                raise ValueError(f"{where}: duplicate robot id {r.id!r}")
            seen[r.id] = where
        if not resolved:
            raise ValueError("robots: no robots (give robots: or swarm:)")
        self._resolved = tuple(resolved)
        return self

    def _check_obstacle_ids(self) -> None:
        seen: set[str] = set()
        for k, ident in enumerate(self.obstacle_ids()):
            if ident in seen:
                raise ValueError(f"obstacles.{k}.id: duplicate obstacle id {ident!r}")
            seen.add(ident)

    @property
    def robots(self) -> tuple[Robot, ...]:
        """Every robot: explicit entries, then the swarm's, in a fixed order."""
        return self._resolved

    def all_robots(self) -> tuple[Robot, ...]:
        return self._resolved

    def swarms(self) -> tuple[Swarm, ...]:
        if self.swarm is None:
            return ()
        return tuple(self.swarm) if isinstance(self.swarm, list) else (self.swarm,)

    def obstacle_ids(self) -> list[str]:
        """Obstacle ids; an obstacle without one is "o<index>"."""
        return [o.id if o.id is not None else f"o{k}" for k, o in enumerate(self.obstacles)]

    def obstacle_geometry(self) -> ObstacleGeometry:
        return ObstacleGeometry([o.shape() for o in self.obstacles])

    def with_seed(self, seed: int) -> Scenario:
        """The same scenario re-validated with another seed (the swarm placed anew)."""
        data = self.model_dump(by_alias=True, exclude={"seed"})
        data["robots"] = [r.model_dump() for r in self.explicit_robots]
        return Scenario.model_validate({**data, "seed": seed})


def _inside(p: tuple[float, float], bounds: Bounds) -> bool:
    return bounds[0][0] <= p[0] <= bounds[1][0] and bounds[0][1] <= p[1] <= bounds[1][1]


# -- loading ----------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """YAML 1.2 booleans: only true/false. YAML 1.1 (PyYAML's default) also reads on/off and
    yes/no as booleans, which would turn the `on:` key of `end:` into True."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool",
    re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


_UNION_MEMBERS = frozenset({"Swarm", "list[Swarm]"})
"""Names pydantic puts in an error's location for the members of a plain union."""


def _field_names() -> set[str]:
    """Every field name of the scenario's models (the words a scenario file may use)."""
    names: set[str] = set()
    todo: list[type[BaseModel]] = [_Model]
    while todo:
        model = todo.pop()
        names.update(model.model_fields)
        todo.extend(model.__subclasses__())
    return names


def _did_you_mean(word: str) -> str:
    """`; did you mean X?` for the field name closest to a misspelt `word`, or ``."""
    close = difflib.get_close_matches(word, sorted(_field_names()), n=1, cutoff=0.7)
    return f"; did you mean {close[0]}?" if close else ""


def _field_path(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(part) for part in loc if part not in _UNION_MEMBERS)


def _format_error(error: Any) -> tuple[str, str]:
    """(field path, problem) for one pydantic error dict."""
    loc = tuple(error.get("loc", ()))
    msg = str(error.get("msg", "invalid"))
    ctx_error = (error.get("ctx") or {}).get("error")
    if ctx_error is not None:
        msg = str(ctx_error)
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    path = _field_path(loc)
    if error.get("type") == "extra_forbidden":
        return path or "(top level)", "unknown field" + _did_you_mean(str(loc[-1]) if loc else "")
    # Model-level checks name their own sub-field as "field.path: problem".
    head, sep, rest = msg.partition(": ")
    if sep and head and " " not in head and "|" not in head:
        path = f"{path}.{head}" if path else head
        msg = rest
    if error.get("type") not in ("missing", "extra_forbidden") and "input" in error:
        value = error["input"]
        if isinstance(value, str | int | float | bool) and "got" not in msg:
            msg = f"{msg} (got {value!r})"
    return path or "(top level)", msg


def _first_error(errors: Sequence[Any]) -> Any:
    """The error to report: a misspelt field makes two (the unknown name, the required one
    missing beside it); the unknown name says what went wrong."""
    missing = {tuple(e.get("loc", ()))[:-1] for e in errors if e.get("type") == "missing"}
    for error in errors:
        if error.get("type") == "extra_forbidden" and tuple(error.get("loc", ()))[:-1] in missing:
            return error
    return errors[0]


def validation_problem(exc: ValidationError) -> tuple[str, str]:
    """(field path, problem) of a pydantic error's first problem, named as scenario errors are
    (other YAML files validated by pydantic use it too)."""
    return _format_error(_first_error(exc.errors()))


def parse_scenario(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate a parsed YAML document; `source` names it in error messages."""
    if data is None:
        raise ScenarioError(source, "", "empty scenario file")
    if not isinstance(data, dict):
        raise ScenarioError(source, "", f"top level must be a mapping (got {type(data).__name__})")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        path, problem = validation_problem(exc)
        raise ScenarioError(source, path, problem) from None


def load_scenario(path: str | Path, seed: int | None = None) -> Scenario:
    """Read and validate a YAML scenario; `seed` replaces the file's `seed`."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(source, "", NO_SUCH_FILE) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(source, "", f"cannot read: {exc}") from None
    return scenario_from_yaml(text, source, seed)


def read_yaml(text: str, source: str) -> Any:
    """Parse YAML text with this module's loader (YAML 1.2 booleans, safe); syntax errors raise
    `ScenarioError` naming `source`, the line and the column."""
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = " ".join(str(exc.problem or exc).split())
        raise ScenarioError(source, where, f"YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(source, "", f"YAML error: {' '.join(str(exc).split())}") from None


def scenario_from_yaml(text: str, source: str = "<scenario>", seed: int | None = None) -> Scenario:
    """What `load_scenario` does once the file is read: the same parse and validation."""
    data = read_yaml(text, source)
    if seed is not None and isinstance(data, dict):
        data = {**data, "seed": int(seed)}
    return parse_scenario(data, source)
