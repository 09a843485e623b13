"""Immutable value types of the guidance core: robot spec, parameters, perception, decision.

Units: lengths m, speeds m/s, angles rad wrapped to (−π, π], turn rates rad/s, stamps sim s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from services.guidance.errors import InvalidParameterError

FloatArray = npt.NDArray[np.float64]

#: Decision modes. "inactive" only appears for rows a `BatchPursuer` was told to skip.
MODE_PURSUIT = "pursuit"
MODE_AVOIDANCE = "avoidance"
MODE_CAPTURED = "captured"
MODE_INACTIVE = "inactive"
MODES: tuple[str, ...] = (MODE_PURSUIT, MODE_AVOIDANCE, MODE_CAPTURED, MODE_INACTIVE)

#: `GuidanceParams.robot_avoidance` values.
ROBOT_AVOIDANCE: tuple[str, ...] = ("velocity", "static")

LEFT = "left"
RIGHT = "right"


class RobotSpec(NamedTuple):
    """One pursuer: `law` is 'vpgl' | 'dpgl' | 'pn'; `alpha` (rad) is the DPGL deviation α₀
    (ignored by the other laws); `speed` m/s (constant, as in the paper); `max_turn_rate`
    rad/s; `radius` d_R m."""

    id: str
    law: str
    alpha: float = 0.0
    speed: float = 1.25
    max_turn_rate: float = 3.0
    radius: float = 0.3


class GuidanceParams(NamedTuple):
    """Tuning shared by all pursuers.

    heading_gain k_θ (1/s): the heading error decays as e^(−k_θ t). 5/s gives a 0.2 s time
        constant: settled within about one robot length of travel at 1.25 m/s, far faster than
        the LOS geometry changes (r/v is seconds), while k_θ·T stays ≤ 0.5 for control periods
        T up to 0.1 s, so a 10 Hz networked agent with a tick of delay is still well damped.
    safety_margin (m): added to every obstacle's radius on top of the robot radius d_R.
    sensing_range (m): obstacles whose enlarged surface is farther are ignored (active region).
    pn_gain N: navigation constant of proportional navigation.
    capture_radius ε (m): capture when r ≤ ε.
    detour_margin (rad): how far beyond a blocked sector's edge point A is placed.
    robot_avoidance: how a moving neighbour robot enters the polar diagram. 'velocity' (beyond
        the paper): as the beam of headings whose velocity leads to a collision with it, the
        avoidance shared equally between the two robots (`velocity_obstacle`); 'static': as
        the paper's beam of a fixed circle at its current position. 'velocity' also brakes
        before contact (`braking`); 'static' keeps the paper's constant speed.
    brake_horizon (s): with 'velocity', the speed is scaled by t_c / brake_horizon when the
        time to contact t_c along the current heading is shorter. 0.6 s is about one robot
        length of travel plus the time to turn a right angle at 3 rad/s.
    """

    heading_gain: float = 5.0
    safety_margin: float = 0.2
    sensing_range: float = 15.0
    pn_gain: float = 3.0
    capture_radius: float = 1.0
    detour_margin: float = 0.1
    robot_avoidance: str = "velocity"
    brake_horizon: float = 0.6


class Perception(NamedTuple):
    """What one robot knows at `stamp` (sim s).

    pose (x, y, θ); goal (x, y); goal_velocity (vx, vy) m/s or None when not observed;
    obstacles (K, 3) and neighbors (J, 3) raw circles [x, y, radius] (static obstacles and
    other robots); guidance enlarges them and applies the active-region filter itself.
    neighbor_velocities (J, 2) [vx, vy] m/s of the neighbours, or None when not observed
    (then every neighbour counts as a fixed circle).
    """

    stamp: float
    pose: tuple[float, float, float]
    goal: tuple[float, float]
    goal_velocity: tuple[float, float] | None
    obstacles: FloatArray
    neighbors: FloatArray
    neighbor_velocities: FloatArray | None = None


class Decision(NamedTuple):
    """One guidance step's output.

    v (m/s), w (rad/s): the command. mode: 'pursuit' | 'avoidance' | 'captured'.
    theta_star: the desired heading actually tracked (the law's θ* in pursuit mode, the
        direction to point A or the escape direction in avoidance mode), rad.
    detour: committed detour side 'left' | 'right' or None. waypoint: point A (x, y) or None.
    range r (m), los λ (rad), los_rate λ̇ (rad/s) to the goal.
    blocked: the sectors of H = H1 ∪ H2 (obstacle beams nearer than the look-ahead distance,
        merged, and the escape half) as ccw (start, end) pairs, wrapped; a full circle is
        (−π, π). Empty once captured.
    """

    v: float
    w: float
    mode: str
    theta_star: float
    detour: str | None
    waypoint: tuple[float, float] | None
    range: float
    los: float
    los_rate: float
    blocked: tuple[tuple[float, float], ...]


def _require(field: str, value: float, ok: bool, requirement: str) -> None:
    if not (math.isfinite(value) and ok):
        raise InvalidParameterError(field, value, requirement)


def validate_spec(spec: RobotSpec) -> None:
    """Raise `InvalidParameterError` naming the first unusable field of `spec`."""
    _require(f"robot {spec.id!r} speed", spec.speed, spec.speed >= 0.0, "finite and >= 0")
    _require(
        f"robot {spec.id!r} max_turn_rate",
        spec.max_turn_rate,
        spec.max_turn_rate > 0.0,
        "finite and > 0",
    )
    _require(f"robot {spec.id!r} radius", spec.radius, spec.radius >= 0.0, "finite and >= 0")
    _require(f"robot {spec.id!r} alpha", spec.alpha, True, "finite")


def validate_params(params: GuidanceParams) -> None:
    """Raise `InvalidParameterError` naming the first unusable field of `params`."""
    p = params
    _require("heading_gain", p.heading_gain, p.heading_gain >= 0.0, "finite and >= 0")
    _require("safety_margin", p.safety_margin, p.safety_margin >= 0.0, "finite and >= 0")
    _require("sensing_range", p.sensing_range, p.sensing_range > 0.0, "finite and > 0")
    _require("pn_gain", p.pn_gain, True, "finite")
    _require("capture_radius", p.capture_radius, p.capture_radius >= 0.0, "finite and >= 0")
    _require(
        "detour_margin",
        p.detour_margin,
        0.0 < p.detour_margin < 0.5 * math.pi,
        "finite and in (0, pi/2)",
    )
    _require("brake_horizon", p.brake_horizon, p.brake_horizon > 0.0, "finite and > 0")
    if p.robot_avoidance not in ROBOT_AVOIDANCE:
        raise InvalidParameterError(
            "robot_avoidance", p.robot_avoidance, f"one of {', '.join(ROBOT_AVOIDANCE)}"
        )
