"""The parameters a sweep can vary, and how each one changes a scenario.

A case is a mapping {parameter name: value}. `apply_parameters` turns a scenario document (the
plain dict of a scenario file, as `sim_world.scenario` validates it) into the case's scenario by
applying the parameters in the order of `PARAMETERS`: the goal's motion before its speed, the
goal's speed before the speed ratio, the law before α₀, and the time limit last because it
depends on the speeds and the start. The generator's parameters (`robots`, `start_distance`,
`arena`, `obstacle_density`, `obstacle_radius`) shape the generated scenario itself and are read
by `generator.py`.

Units: metres, seconds, radians, m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter

Document = dict[str, Any]
"""A scenario file's content as plain data (lists, dicts, numbers, strings)."""

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(allow_inf_nan=False, gt=0.0)]
NonNegative = Annotated[float, Field(allow_inf_nan=False, ge=0.0)]
MotionKind = Literal["straight", "circle", "zigzag", "random_turns", "evasive"]

MOTION_DEFAULTS: dict[str, dict[str, float]] = {
    "straight": {},
    "circle": {"turn_rate": 0.2},
    "zigzag": {"amplitude": 3.0, "period": 20.0},
    "random_turns": {"mean_interval": 5.0, "max_turn": 0.5 * math.pi},
    "evasive": {"flee_range": 15.0},
}
"""The parameters a goal motion named only by its kind gets (rad/s, m, s, rad, m)."""


class ParameterError(ValueError):
    """A parameter that cannot apply to the scenario; the message starts with its name."""


@dataclass(frozen=True)
class Parameter:
    name: str
    doc: str
    values: TypeAdapter[Any]
    apply: Callable[[Document, Any], None] | None
    """None for the generator's parameters, which `generator.py` reads itself."""


def _robots(doc: Document) -> list[dict[str, Any]]:
    return list(doc.get("robots") or [])


def _swarms(doc: Document) -> list[dict[str, Any]]:
    swarm = doc.get("swarm")
    if swarm is None:
        return []
    return list(swarm) if isinstance(swarm, list) else [swarm]


def _motion(doc: Document) -> dict[str, Any]:
    goal = doc.setdefault("goal", {})
    motion: dict[str, Any] = goal.setdefault("motion", {"kind": "straight", "speed": 0.0})
    return motion


def goal_speed(doc: Document) -> float:
    """The goal's speed (m/s) in a scenario document."""
    return float(_motion(doc).get("speed", 0.0))


def _set_top(key: str) -> Callable[[Document, Any], None]:
    def apply(doc: Document, value: Any) -> None:
        doc[key] = value

    return apply


def _set_in(block: str, key: str) -> Callable[[Document, Any], None]:
    def apply(doc: Document, value: Any) -> None:
        doc.setdefault(block, {})[key] = value

    return apply


def _goal_motion(doc: Document, value: Any) -> None:
    old = _motion(doc)
    given = {"kind": value} if isinstance(value, str) else dict(value)
    kind = given.get("kind")
    if kind not in MOTION_DEFAULTS and kind != "waypoints":
        raise ParameterError(f"goal_motion: unknown kind {kind!r}")
    motion = {"kind": kind, "speed": old.get("speed", 0.0), **MOTION_DEFAULTS.get(kind, {})}
    if kind != "waypoints":
        motion["heading"] = old.get("heading", 0.0)
    motion.update(given)
    doc["goal"]["motion"] = motion


def _goal_speed(doc: Document, value: float) -> None:
    _motion(doc)["speed"] = value


def _goal_heading(doc: Document, value: float) -> None:
    motion = _motion(doc)
    if motion.get("kind") == "waypoints":
        raise ParameterError("goal_heading: a waypoints goal has no heading")
    motion["heading"] = value


def _law(doc: Document, value: str) -> None:
    for robot in _robots(doc):
        robot["law"] = value
        if value != "dpgl":
            robot["alpha"] = 0.0
    for swarm in _swarms(doc):
        swarm["law"] = value
        if value != "dpgl":
            swarm["alpha_spread"] = [0.0, 0.0]


def _alpha(doc: Document, value: float) -> None:
    for robot in _robots(doc):
        robot["alpha"] = value
    for swarm in _swarms(doc):
        swarm["alpha_spread"] = [value, value]


def _robot_speed(doc: Document, value: float) -> None:
    for item in (*_robots(doc), *_swarms(doc)):
        item["speed"] = value


def _speed_ratio(doc: Document, value: float) -> None:
    v_goal = goal_speed(doc)
    if v_goal <= 0.0:
        raise ParameterError("speed_ratio: the goal is fixed (speed 0): set goal_speed")
    _robot_speed(doc, value * v_goal)


def _time_limit_factor(doc: Document, value: float) -> None:
    """end.max_time = factor · (r₀ − ε) / (v_R − v_G): VPGL's worst-case capture time, since
    ṙ = v_G cos α_G − v_R ≤ v_G − v_R under VPGL (eq. 11 with α_R = 0), whatever the goal does."""
    v_goal = goal_speed(doc)
    robots = _robots(doc)
    if _swarms(doc) or not robots:
        raise ParameterError("time_limit_factor: needs explicit robots (no swarm: block)")
    slowest = min(float(r["speed"]) for r in robots)
    if slowest <= v_goal:
        raise ParameterError(
            f"time_limit_factor: needs every robot faster than the goal "
            f"(robot {slowest:g} m/s, goal {v_goal:g} m/s)"
        )
    gx, gy = doc["goal"]["start"][:2]
    r0 = max(math.hypot(r["start"][0] - gx, r["start"][1] - gy) for r in robots)
    epsilon = float(doc.get("capture_radius", 1.0))
    bound = max(r0 - epsilon, 0.0) / (slowest - v_goal)
    doc.setdefault("end", {})["max_time"] = max(value * bound, 1.0)


PARAMETERS: tuple[Parameter, ...] = (
    Parameter(
        "robots",
        "number of robots (generator)",
        TypeAdapter(Annotated[int, Field(ge=1, le=10_000)]),
        None,
    ),
    Parameter(
        "start_distance",
        "m, robot start distance from the goal (generator)",
        TypeAdapter(Positive),
        None,
    ),
    Parameter(
        "arena",
        "m, side of the square arena, centred on the goal (generator)",
        TypeAdapter(Positive),
        None,
    ),
    Parameter(
        "obstacle_density",
        "circular obstacles per 1000 m² of arena (generator)",
        TypeAdapter(NonNegative),
        None,
    ),
    Parameter(
        "obstacle_radius",
        "m, the largest obstacle radius; radii uniform from half of it (generator)",
        TypeAdapter(Positive),
        None,
    ),
    Parameter(
        "seed",
        "the scenario's seed: maneuvers, noise, generated layout",
        TypeAdapter(Annotated[int, Field(ge=0)]),
        _set_top("seed"),
    ),
    Parameter(
        "dt",
        "s, physics step",
        TypeAdapter(Annotated[float, Field(gt=0.0, le=1.0)]),
        _set_top("dt"),
    ),
    Parameter(
        "capture_radius",
        "m",
        TypeAdapter(Positive),
        _set_top("capture_radius"),
    ),
    Parameter(
        "max_time",
        "s, sim time limit",
        TypeAdapter(Positive),
        _set_in("end", "max_time"),
    ),
    Parameter(
        "goal_motion",
        "goal motion kind, or a mapping {kind, ...parameters}",
        TypeAdapter(MotionKind | dict[str, Any]),
        _goal_motion,
    ),
    Parameter(
        "goal_speed",
        "m/s",
        TypeAdapter(NonNegative),
        _goal_speed,
    ),
    Parameter(
        "goal_heading",
        "rad, the goal's initial heading",
        TypeAdapter(Finite),
        _goal_heading,
    ),
    Parameter(
        "law",
        "vpgl | dpgl | pn, for every robot",
        TypeAdapter(Literal["vpgl", "dpgl", "pn"]),
        _law,
    ),
    Parameter(
        "alpha",
        "rad, DPGL deviation α₀ of every robot",
        TypeAdapter(Finite),
        _alpha,
    ),
    Parameter(
        "robot_speed",
        "m/s, every robot",
        TypeAdapter(Positive),
        _robot_speed,
    ),
    Parameter(
        "speed_ratio",
        "v_R / v_G: every robot's speed as a multiple of the goal's",
        TypeAdapter(Positive),
        _speed_ratio,
    ),
    Parameter(
        "sensing_range",
        "m",
        TypeAdapter(Positive),
        _set_in("sensing", "range"),
    ),
    Parameter(
        "noise_std",
        "m, Gaussian noise on the sensed goal",
        TypeAdapter(NonNegative),
        _set_in("sensing", "noise_std"),
    ),
    Parameter(
        "time_limit_factor",
        "end.max_time over VPGL's worst-case capture time (r₀ − ε)/(v_R − v_G)",
        TypeAdapter(Positive),
        _time_limit_factor,
    ),
)

BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}
GENERATOR_PARAMETERS = frozenset(p.name for p in PARAMETERS if p.apply is None)


def apply_parameters(doc: Document, values: dict[str, Any]) -> None:
    """Apply `values` to the scenario document `doc` in place, in `PARAMETERS` order; raises
    `ParameterError` (message "name: problem") when one cannot apply."""
    for parameter in PARAMETERS:
        if parameter.name in values and parameter.apply is not None:
            parameter.apply(doc, values[parameter.name])
