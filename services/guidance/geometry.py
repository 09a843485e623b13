"""Plane geometry of the pursuit problem: angles, range, line of sight, relative rates.

Angles are radians, wrapped to (−π, π]; distances in the scenario's length unit (m);
rates per sim second. Scalar functions use the `math` module on Python floats because the
scalar pursuer runs them on its hot path; `wrap_angle` also accepts numpy arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import overload

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi


@overload
def wrap_angle(a: float) -> float: ...
@overload
def wrap_angle(a: FloatArray) -> FloatArray: ...
def wrap_angle(a: float | FloatArray) -> float | FloatArray:
    """Angle `a` (rad) wrapped to (−π, π]; works elementwise on arrays."""
    # Angles already in range come back unchanged, bit for bit.
    if isinstance(a, np.ndarray):
        inside = (a > -PI) & (a <= PI)
        if inside.all():  # the common case, without the modulo (a third of the cost)
            return a.copy()
        m = PI - np.mod(PI - a, TWO_PI)
        # The modulo can round up to exactly 2π, which would give −π.
        m = np.where(m <= -PI, m + TWO_PI, m)
        return np.where(inside, a, m)
    if -PI < a <= PI:
        return a
    r = PI - (PI - a) % TWO_PI
    return r + TWO_PI if r <= -PI else r


def angle_in_arc(angle: float, start: float, width: float) -> bool:
    """Whether direction `angle` lies in the ccw arc from `start` spanning `width` (rad)."""
    return (angle - start) % TWO_PI <= width


def los_angle(robot: Sequence[float], goal: Sequence[float]) -> float:
    """Line-of-sight angle λ from robot (x, y) to goal (x, y), rad (docs/METHOD.md §1)."""
    return math.atan2(goal[1] - robot[1], goal[0] - robot[0])


def range_and_los(robot: Sequence[float], goal: Sequence[float]) -> tuple[float, float]:
    """Range r = |P_G − P_R| and LOS angle λ (docs/METHOD.md §1)."""
    dx = goal[0] - robot[0]
    dy = goal[1] - robot[1]
    return math.hypot(dx, dy), math.atan2(dy, dx)


def speed_and_heading(velocity: Sequence[float]) -> tuple[float, float]:
    """Speed |v| and heading atan2(vy, vx) of a planar velocity (vx, vy)."""
    return math.hypot(velocity[0], velocity[1]), math.atan2(velocity[1], velocity[0])


def relative_rates(
    r: float,
    los: float,
    robot_speed: float,
    robot_heading: float,
    goal_speed: float,
    goal_heading: float,
) -> tuple[float, float]:
    """Range rate ṙ and LOS rate λ̇ of the relative kinematics (paper eq. 11).

    ṙ = v_G cos α_G − v_R cos α_R and r λ̇ = v_G sin α_G − v_R sin α_R with the lead angles
    α_G = θ_G − λ, α_R = θ_R − λ. At r = 0 the LOS is undefined and λ̇ is returned as 0.
    """
    a_g = goal_heading - los
    a_r = robot_heading - los
    r_dot = goal_speed * math.cos(a_g) - robot_speed * math.cos(a_r)
    if r <= 0.0:
        return r_dot, 0.0
    return r_dot, (goal_speed * math.sin(a_g) - robot_speed * math.sin(a_r)) / r


def fixed_point_los_rate(r: float, los: float, speed: float, heading: float) -> float:
    """λ̇ towards a fixed point at range r, direction los: eq. 11 with v_G = 0."""
    if r <= 0.0:
        return 0.0
    return -speed * math.sin(heading - los) / r
