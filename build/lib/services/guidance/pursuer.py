"""The scalar pursuer: one robot's guidance step, the reference the batch version matches.

The obstacle-free path uses only `math` on Python floats (it runs at every physics tick);
the polar diagram is built only when some enlarged obstacle is nearer than the look-ahead.
"""

from __future__ import annotations

import math

import numpy as np

from services.guidance.avoidance import Circle, assess, plan_turn_rate, turn_room
from services.guidance.braking import brake_factor
from services.guidance.errors import InvalidPerceptionError
from services.guidance.geometry import FloatArray, relative_rates, speed_and_heading, wrap_angle
from services.guidance.laws import make_law, saturate
from services.guidance.polar_diagram import escape_sector
from services.guidance.types import (
    MODE_AVOIDANCE,
    MODE_CAPTURED,
    MODE_PURSUIT,
    Decision,
    GuidanceParams,
    Perception,
    RobotSpec,
    validate_params,
    validate_spec,
)

# Relative slack of the cheap "is it near" pre-filter: it must never drop a circle the exact
# test in `assess` keeps, so it errs towards keeping.
NEAR_SLACK = 1e-9


def first_los_rate(
    r: float,
    los: float,
    speed: float,
    heading: float,
    goal_velocity: tuple[float, float] | None,
) -> float:
    """λ̇ without a previous LOS sample: eq. 11 if the goal velocity is observed, else 0."""
    if goal_velocity is None:
        return 0.0
    goal_speed, goal_heading = speed_and_heading(goal_velocity)
    return relative_rates(r, los, speed, heading, goal_speed, goal_heading)[1]


def near_circles(
    x: float,
    y: float,
    look_ahead: float,
    raw: FloatArray,
    enlarge: float,
    out: list[Circle],
    velocities: FloatArray | None = None,
) -> None:
    """Append the circles of `raw` (K, 3) [x, y, radius], enlarged by `enlarge` (m), whose
    enlarged surface may be nearer than `look_ahead` (a superset of l_i < L). With
    `velocities` (K, 2) m/s, a moving circle is appended with its velocity (x, y, d, vx, vy)."""
    if raw.ndim != 2 or raw.shape[1] != 3:
        raise InvalidPerceptionError("circles", f"expected shape (K, 3), got {raw.shape}")
    moving: list[list[float]] | None = None
    if velocities is not None:
        if velocities.shape != (len(raw), 2):
            raise InvalidPerceptionError(
                "velocities", f"expected shape ({len(raw)}, 2), got {velocities.shape}"
            )
        if not np.isfinite(velocities).all():
            raise InvalidPerceptionError("velocities", "non-finite velocity")
        moving = velocities.tolist()
    for k, (cx, cy, rad) in enumerate(raw.tolist()):
        if not math.isfinite(cx + cy + rad):
            raise InvalidPerceptionError("circles", f"non-finite circle {(cx, cy, rad)}")
        d = rad + enlarge
        dx = cx - x
        dy = cy - y
        reach = look_ahead + d
        if dx * dx + dy * dy <= reach * reach * (1.0 + NEAR_SLACK):
            if moving is None:
                out.append((cx, cy, d))
                continue
            vx, vy = moving[k]
            # A neighbour at rest is a fixed circle (the paper's beam).
            out.append((cx, cy, d, vx, vy) if vx != 0.0 or vy != 0.0 else (cx, cy, d))


class Pursuer:
    """Guidance of one robot: `step(perception) -> Decision`, `reset()`.

    State: the previous LOS sample (for λ̇) and the committed detour side (hysteresis).
    """

    def __init__(self, spec: RobotSpec, params: GuidanceParams) -> None:
        validate_spec(spec)
        validate_params(params)
        self.spec = spec
        self.params = params
        self.law = make_law(spec.law, alpha=spec.alpha, pn_gain=params.pn_gain)
        self._enlarge = spec.radius + params.safety_margin
        self._turn_room = turn_room(spec.speed, spec.max_turn_rate)
        self._moving_neighbors = params.robot_avoidance == "velocity"
        self._prev_los = 0.0
        self._prev_stamp: float | None = None
        self._side: str | None = None

    @property
    def detour(self) -> str | None:
        """The committed detour side, or None."""
        return self._side

    def reset(self) -> None:
        """Forget the LOS history and any detour commitment."""
        self._prev_stamp = None
        self._prev_los = 0.0
        self._side = None
        self.law.reset()

    def step(self, p: Perception) -> Decision:
        """One guidance step at `p.stamp` (docs/METHOD.md §2, §3)."""
        x, y, heading = p.pose
        gx, gy = p.goal
        stamp = p.stamp
        # One sum catches any NaN or infinity among the inputs.
        if not math.isfinite(x + y + heading + gx + gy + stamp):
            raise InvalidPerceptionError("pose/goal/stamp", "non-finite value")
        spec = self.spec
        params = self.params
        dx = gx - x
        dy = gy - y
        r = math.hypot(dx, dy)
        los = math.atan2(dy, dx)
        # λ̇ by differencing successive LOS samples; eq. 11 (or 0) when there is no usable one.
        prev = self._prev_stamp
        if prev is not None and stamp > prev:
            los_rate = wrap_angle(los - self._prev_los) / (stamp - prev)
        else:
            los_rate = first_los_rate(r, los, spec.speed, heading, p.goal_velocity)
        self._prev_los = los
        self._prev_stamp = stamp

        theta_star, w = self.law.compute(los, los_rate, heading, params.heading_gain)
        if r <= params.capture_radius:
            self._side = None
            return Decision(0.0, 0.0, MODE_CAPTURED, theta_star, None, None, r, los, los_rate, ())

        look_ahead = min(r, params.sensing_range)
        circles: list[Circle] = []
        if len(p.obstacles):
            near_circles(x, y, look_ahead, p.obstacles, self._enlarge, circles)
        if len(p.neighbors):
            velocities = p.neighbor_velocities if self._moving_neighbors else None
            near_circles(x, y, look_ahead, p.neighbors, self._enlarge, circles, velocities)
        if not circles and self._side is None:
            w = saturate(w, spec.max_turn_rate)
            return Decision(
                spec.speed,
                w,
                MODE_PURSUIT,
                theta_star,
                None,
                None,
                r,
                los,
                los_rate,
                (escape_sector(los),),
            )

        a = assess(
            x,
            y,
            heading,
            spec.speed,
            los,
            los_rate,
            theta_star,
            look_ahead,
            circles,
            self._side,
            params.detour_margin,
            self._turn_room,
        )
        blocked = a.diagram.blocked()
        plan = a.plan
        if plan is None:
            self._side = None
            w = saturate(w, spec.max_turn_rate)
            v = self._braked(x, y, heading, circles)
            return Decision(v, w, MODE_PURSUIT, theta_star, None, None, r, los, los_rate, blocked)
        self._side = plan.side
        w = plan_turn_rate(plan, heading, params.heading_gain, spec.max_turn_rate)
        return Decision(
            self._braked(x, y, heading, circles),
            w,
            MODE_AVOIDANCE,
            plan.heading,
            plan.side,
            plan.waypoint,
            r,
            los,
            los_rate,
            blocked,
        )

    def _braked(self, x: float, y: float, heading: float, circles: list[Circle]) -> float:
        """The speed (m/s): full, or braked before contact (`braking`) with 'velocity'."""
        speed = self.spec.speed
        if not self._moving_neighbors:
            return speed
        p = self.params
        factor = brake_factor(x, y, heading, speed, circles, 0.5 * p.safety_margin, p.brake_horizon)
        return speed * factor


def empty_circles() -> FloatArray:
    """A (0, 3) circle array, for perceptions without obstacles or neighbours."""
    return np.zeros((0, 3), dtype=np.float64)
