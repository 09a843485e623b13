"""Goal motion models: how the goal moves, unknown to the pursuers (docs/METHOD.md §1,
docs/INTERFACES.md §3).

Every model is a `Maneuver`: `step(t, dt, goal_pose, pursuer_xy)` takes the sim time at the
start of the step (s), the step (s), the goal's pose (x, y, θ) and the pursuers' positions
`(N, 2)` (only `evasive` looks at them) and returns the goal's new pose. `speed` (m/s),
`heading` (rad) and `velocity` (vx, vy) m/s describe the motion in effect after the last step.
A speed of 0 is a fixed goal.

Workspace bounds: when the scenario has bounds, a model that would leave them is reflected off
the wall (position mirrored, heading mirrored: a billiard bounce); `evasive` steers along the
wall instead of into it, and `external` is clamped. Everything random draws from the
`numpy.random.Generator` given to `make_maneuver`, so a seed fixes the path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt

from services.guidance.geometry import wrap_angle
from sim_world.scenario import (
    Bounds,
    Circle,
    Evasive,
    External,
    Motion,
    RandomTurns,
    Straight,
    Waypoints,
    Zigzag,
)

Pose = tuple[float, float, float]
TWO_PI = 2.0 * math.pi


class Maneuver:
    """Base: straight motion at `speed` along `heading`, reflected off the bounds."""

    def __init__(self, speed: float, heading: float, bounds: Bounds | None) -> None:
        self.speed = float(speed)
        self.heading = wrap_angle(float(heading))
        self.bounds = bounds
        self._update_velocity()

    @property
    def velocity(self) -> tuple[float, float]:
        """(vx, vy) m/s."""
        return (self.vx, self.vy)

    def _update_velocity(self) -> None:
        self.vx = self.speed * math.cos(self.heading)
        self.vy = self.speed * math.sin(self.heading)

    def step(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> Pose:
        """Advance `dt` seconds from `goal_pose`; returns the new (x, y, θ)."""
        self._steer(t, dt, goal_pose, pursuer_xy)
        x = goal_pose[0] + self.vx * dt
        y = goal_pose[1] + self.vy * dt
        return self._bounded(x, y)

    def _steer(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> None:
        """Set heading/speed for the coming step (straight motion: nothing to do)."""

    def _bounded(self, x: float, y: float) -> Pose:
        b = self.bounds
        if b is not None:
            (xmin, ymin), (xmax, ymax) = b
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                x, y = self._reflect(x, y, xmin, ymin, xmax, ymax)
        return (x, y, self.heading)

    def _reflect(
        self, x: float, y: float, xmin: float, ymin: float, xmax: float, ymax: float
    ) -> tuple[float, float]:
        h = self.heading
        if x < xmin or x > xmax:
            x = 2.0 * (xmin if x < xmin else xmax) - x
            h = math.pi - h
            self._mirrored()
        if y < ymin or y > ymax:
            y = 2.0 * (ymin if y < ymin else ymax) - y
            h = -h
            self._mirrored()
        self.heading = wrap_angle(h)
        self._update_velocity()
        # A step longer than the box is wide could still land outside: clamp as a last resort.
        return (min(max(x, xmin), xmax), min(max(y, ymin), ymax))

    def _mirrored(self) -> None:
        """Hook for models whose internal state must follow a wall reflection."""


class StraightManeuver(Maneuver):
    pass


class CircleManeuver(Maneuver):
    """Constant turn rate (rad/s), integrated exactly along the arc."""

    def __init__(self, cfg: Circle, bounds: Bounds | None) -> None:
        super().__init__(cfg.speed, cfg.heading, bounds)
        self.turn_rate = float(cfg.turn_rate)

    def step(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> Pose:
        dth = self.turn_rate * dt
        half = 0.5 * dth
        chord = self.speed * dt * (math.sin(half) / half if abs(half) > 1e-12 else 1.0)
        mid = self.heading + half
        x = goal_pose[0] + chord * math.cos(mid)
        y = goal_pose[1] + chord * math.sin(mid)
        self.heading = wrap_angle(self.heading + dth)
        self._update_velocity()
        return self._bounded(x, y)


class ZigzagManeuver(Maneuver):
    """Legs at `mean heading ± φ`, sin φ = 4·amplitude / (speed·period); the lateral offset
    is a triangle wave starting on the mean line, rising first."""

    def __init__(self, cfg: Zigzag, bounds: Bounds | None) -> None:
        super().__init__(cfg.speed, cfg.heading, bounds)
        self.mean_heading = self.heading
        self.period = float(cfg.period)
        ratio = 4.0 * cfg.amplitude / (cfg.speed * cfg.period) if cfg.speed > 0.0 else 0.0
        self.leg_angle = math.asin(min(1.0, ratio))
        self._sign = 1.0  # flips at each wall reflection (a mirror reverses the zig)
        self._set_leg(0.0)

    def _set_leg(self, t: float) -> None:
        phase = (t / self.period) % 1.0
        up = 1.0 if (phase < 0.25 or phase >= 0.75) else -1.0
        self.heading = wrap_angle(self.mean_heading + self._sign * up * self.leg_angle)
        self._update_velocity()

    def _steer(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> None:
        self._set_leg(t)

    def _reflect(
        self, x: float, y: float, xmin: float, ymin: float, xmax: float, ymax: float
    ) -> tuple[float, float]:
        mean = self.mean_heading
        if x < xmin or x > xmax:
            mean = math.pi - mean
        if y < ymin or y > ymax:
            mean = -mean
        self.mean_heading = wrap_angle(mean)
        return super()._reflect(x, y, xmin, ymin, xmax, ymax)

    def _mirrored(self) -> None:
        self._sign = -self._sign


class RandomTurnsManeuver(Maneuver):
    """Heading jumps by U(−max_turn, max_turn) after Exp(mean_interval) intervals."""

    def __init__(self, cfg: RandomTurns, rng: np.random.Generator, bounds: Bounds | None) -> None:
        super().__init__(cfg.speed, cfg.heading, bounds)
        self.rng = rng
        self.mean_interval = float(cfg.mean_interval)
        self.max_turn = float(cfg.max_turn)
        self.next_turn = float(rng.exponential(self.mean_interval))

    def _steer(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> None:
        while t >= self.next_turn:
            turn = float(self.rng.uniform(-self.max_turn, self.max_turn))
            self.heading = wrap_angle(self.heading + turn)
            self.next_turn += float(self.rng.exponential(self.mean_interval))
            self._update_velocity()


class EvasiveManeuver(Maneuver):
    """Runs straight away from the nearest pursuer closer than `flee_range` (m); otherwise
    keeps its heading. Near a wall the outward part of the flight direction is removed (it
    slides along the wall); cornered, it breaks out along the wall away from the pursuer."""

    WALL_MARGIN = 0.5
    """Distance from a wall (m) at which the outward component is removed."""

    def __init__(self, cfg: Evasive, bounds: Bounds | None) -> None:
        super().__init__(cfg.speed, cfg.heading, bounds)
        self.flee_range = float(cfg.flee_range)
        self.fleeing = False
        self._nearest: Callable[[npt.NDArray[np.float64], float, float], tuple[int, float]] | None
        self._nearest = None

    def _steer(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> None:
        gx, gy = goal_pose[0], goal_pose[1]
        self.fleeing = False
        if self.speed == 0.0 or len(pursuer_xy) == 0:
            return
        if len(pursuer_xy) == 1:
            px, py = float(pursuer_xy[0, 0]), float(pursuer_xy[0, 1])
            d = math.hypot(gx - px, gy - py)
        else:
            if self._nearest is None:
                # Compiled: only worlds of several robots get here, and they load it anyway.
                from sim_world.step_kernel import nearest

                self._nearest = nearest
            k, d2 = self._nearest(pursuer_xy, float(gx), float(gy))
            px, py = float(pursuer_xy[k, 0]), float(pursuer_xy[k, 1])
            d = math.sqrt(d2)
        if d > self.flee_range:
            return
        self.fleeing = True
        ux, uy = (gx - px, gy - py) if d > 0.0 else (math.cos(self.heading), math.sin(self.heading))
        if self.bounds is not None:
            ux, uy = _along_walls(self.bounds, self.WALL_MARGIN, gx, gy, ux, uy, px, py)
        self.heading = math.atan2(uy, ux)
        self._update_velocity()


def _along_walls(
    bounds: Bounds, m: float, gx: float, gy: float, ux: float, uy: float, px: float, py: float
) -> tuple[float, float]:
    """Flight direction (ux, uy) with its outward part removed within `m` (m) of a wall."""
    (xmin, ymin), (xmax, ymax) = bounds
    if (gx <= xmin + m and ux < 0.0) or (gx >= xmax - m and ux > 0.0):
        ux = 0.0
    if (gy <= ymin + m and uy < 0.0) or (gy >= ymax - m and uy > 0.0):
        uy = 0.0
    if ux == 0.0 and uy == 0.0:
        # Cornered: break out along the wall whose direction points least at the pursuer.
        cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
        dot_x = (cx - gx) * (px - gx)
        dot_y = (cy - gy) * (py - gy)
        ux, uy = (cx - gx, 0.0) if dot_x <= dot_y else (0.0, cy - gy)
        if ux == 0.0 and uy == 0.0:
            ux, uy = cx - gx, cy - gy
    return ux, uy


class WaypointsManeuver(Maneuver):
    """Straight legs through `points` at `speed`; with `loop` it starts over at the first
    point, else it stops at the last (speed 0 from then on)."""

    def __init__(self, cfg: Waypoints, start: Sequence[float], bounds: Bounds | None) -> None:
        self.points = [(float(x), float(y)) for x, y in cfg.points]
        self.loop = cfg.loop
        self.cruise = float(cfg.speed)
        self.index = 0
        first = self.points[0]
        heading = math.atan2(first[1] - start[1], first[0] - start[0])
        super().__init__(cfg.speed, heading, bounds)

    def step(
        self, t: float, dt: float, goal_pose: Sequence[float], pursuer_xy: npt.NDArray[np.float64]
    ) -> Pose:
        x, y = float(goal_pose[0]), float(goal_pose[1])
        budget = self.cruise * dt
        n = len(self.points)
        for _ in range(2 * n + 2):  # bounded: a loop of coincident points must not spin
            if budget <= 0.0 or self.index >= n:
                break
            tx, ty = self.points[self.index]
            dist = math.hypot(tx - x, ty - y)
            if dist > 0.0:
                self.heading = math.atan2(ty - y, tx - x)
            if dist > budget:
                x += budget * math.cos(self.heading)
                y += budget * math.sin(self.heading)
                break
            x, y = tx, ty
            budget -= dist
            self.index += 1
            if self.index == n and self.loop:
                self.index = 0
        self.speed = self.cruise if self.index < n else 0.0
        self._update_velocity()
        return self._bounded(x, y)


class ExternalManeuver(Maneuver):
    """Velocity set from outside with `set_velocity(vx, vy)`; clamped to the bounds."""

    def __init__(self, cfg: External, bounds: Bounds | None) -> None:
        super().__init__(cfg.speed, cfg.heading, bounds)

    def set_velocity(self, vx: float, vy: float) -> None:
        """Command (vx, vy) m/s from the next step on; ValueError if not finite."""
        if not (math.isfinite(vx) and math.isfinite(vy)):
            raise ValueError(f"goal velocity must be finite (got {vx!r}, {vy!r})")
        self.speed = math.hypot(vx, vy)
        if self.speed > 0.0:
            self.heading = math.atan2(vy, vx)
        self.vx, self.vy = float(vx), float(vy)

    def _bounded(self, x: float, y: float) -> Pose:
        b = self.bounds
        if b is not None:
            x = min(max(x, b[0][0]), b[1][0])
            y = min(max(y, b[0][1]), b[1][1])
        return (x, y, self.heading)


def make_maneuver(
    motion: Motion,
    rng: np.random.Generator,
    bounds: Bounds | None,
    start: Sequence[float] = (0.0, 0.0),
) -> Maneuver:
    """The maneuver for a scenario's `goal.motion`; `start` is the goal's start (x, y)."""
    if isinstance(motion, Straight):
        return StraightManeuver(motion.speed, motion.heading, bounds)
    if isinstance(motion, Circle):
        return CircleManeuver(motion, bounds)
    if isinstance(motion, Zigzag):
        return ZigzagManeuver(motion, bounds)
    if isinstance(motion, RandomTurns):
        return RandomTurnsManeuver(motion, rng, bounds)
    if isinstance(motion, Evasive):
        return EvasiveManeuver(motion, bounds)
    if isinstance(motion, Waypoints):
        return WaypointsManeuver(motion, start, bounds)
    return ExternalManeuver(motion, bounds)
