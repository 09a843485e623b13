"""Closed-loop harness for the guidance tests: exact unicycle steps, simple goal kinematics.

The tests integrate the robot themselves (no physics engine), so that guidance is checked
against the paper's analytic results alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pytest

from services.guidance import Decision, GuidanceParams, Perception, Pursuer, RobotSpec
from services.guidance.geometry import FloatArray, wrap_angle

DT = 0.01
NO_CIRCLES: FloatArray = np.zeros((0, 3), dtype=np.float64)

# A goal's state at time t: (x, y, vx, vy).
GoalMotion = Callable[[float], tuple[float, float, float, float]]


def unicycle_step(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact unicycle motion over dt with constant (v, w): an arc, or a segment when w ≈ 0."""
    if abs(w) < 1e-12:
        return x + v * math.cos(theta) * dt, y + v * math.sin(theta) * dt, theta
    th1 = theta + w * dt
    return (
        x + v / w * (math.sin(th1) - math.sin(theta)),
        y - v / w * (math.cos(th1) - math.cos(theta)),
        wrap_angle(th1),
    )


def fixed_goal(gx: float, gy: float) -> GoalMotion:
    return lambda t: (gx, gy, 0.0, 0.0)


def straight_goal(x0: float, y0: float, speed: float, heading: float) -> GoalMotion:
    vx = speed * math.cos(heading)
    vy = speed * math.sin(heading)
    return lambda t: (x0 + vx * t, y0 + vy * t, vx, vy)


class Run(NamedTuple):
    capture_time: float | None
    path: FloatArray  # (T, 3) robot poses, one per decision
    goals: FloatArray  # (T, 2)
    decisions: list[Decision]


def simulate(
    pursuer: Pursuer,
    start: tuple[float, float, float],
    goal: GoalMotion,
    t_max: float,
    obstacles: FloatArray = NO_CIRCLES,
    observe_velocity: bool = False,
    dt: float = DT,
    keep_decisions: bool = False,
) -> Run:
    """Close the loop until capture or t_max; the capture time is the stamp of the first
    'captured' decision."""
    x, y, th = start
    poses: list[tuple[float, float, float]] = []
    goals: list[tuple[float, float]] = []
    decisions: list[Decision] = []
    steps = round(t_max / dt)
    for k in range(steps + 1):
        t = k * dt
        gx, gy, vx, vy = goal(t)
        p = Perception(
            t, (x, y, th), (gx, gy), (vx, vy) if observe_velocity else None, obstacles, NO_CIRCLES
        )
        d = pursuer.step(p)
        poses.append((x, y, th))
        goals.append((gx, gy))
        if keep_decisions:
            decisions.append(d)
        if d.mode == "captured":
            return Run(t, np.array(poses), np.array(goals), decisions)
        x, y, th = unicycle_step(x, y, th, d.v, d.w, dt)
    return Run(None, np.array(poses), np.array(goals), decisions)


def make_pursuer(law: str, alpha: float = 0.0, speed: float = 1.25, **params: float) -> Pursuer:
    return Pursuer(RobotSpec("r0", law, alpha=alpha, speed=speed), GuidanceParams(**params))


def test_unicycle_step_is_exact_on_a_circle() -> None:
    # 100 steps at w = π/2 rad/s, v = 1: a quarter... of a circle of radius 2/π per second.
    x, y, th = 0.0, 0.0, 0.0
    v, w = 1.0, math.pi / 2
    for _ in range(100):
        x, y, th = unicycle_step(x, y, th, v, w, 0.01)
    radius = v / w
    assert (x, y) == pytest.approx((radius, radius), abs=1e-12)
    assert th == pytest.approx(math.pi / 2, abs=1e-12)


def test_unicycle_step_straight() -> None:
    assert unicycle_step(1.0, 2.0, math.pi / 2, 2.0, 0.0, 0.5) == pytest.approx(
        (1.0, 3.0, math.pi / 2)
    )


def batch_command_digest(n: int, steps: int, seed: int) -> str:
    """SHA-256 of every command (v, w bytes) of `steps` closed-loop `BatchPursuer` steps of
    n robots (mixed laws, velocity obstacles and braking, 30 obstacles) moved by exact
    unicycle steps: equal digests mean bit-identical runs."""
    import hashlib

    from services.guidance import BatchPursuer

    rng = np.random.default_rng(seed)
    laws = ("vpgl", "dpgl", "pn")
    specs = [RobotSpec(f"r{i}", laws[i % 3], alpha=float(rng.uniform(-0.5, 0.5))) for i in range(n)]
    batch = BatchPursuer(specs, GuidanceParams(robot_avoidance="velocity"))
    side = 3.0 * math.sqrt(n)
    poses = np.column_stack([rng.uniform(-side, side, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    obstacles = np.column_stack([rng.uniform(-side, side, (30, 2)), rng.uniform(0.3, 2.0, 30)])
    velocity = np.zeros((n, 2))
    digest = hashlib.sha256()
    for k in range(steps):
        goals = np.tile([0.0, 0.5 * k * DT], (n, 1))
        others = np.column_stack([poses[:, :2], np.full(n, 0.3)])
        out = batch.step(
            k * DT, poses, goals, obstacles, others, np.arange(n), other_velocity=velocity
        )
        digest.update(out.v.tobytes())
        digest.update(out.w.tobytes())
        for i in range(n):
            x, y, th = unicycle_step(*poses[i], float(out.v[i]), float(out.w[i]), DT)
            poses[i] = (x, y, th)
        velocity = np.column_stack([out.v * np.cos(poses[:, 2]), out.v * np.sin(poses[:, 2])])
    return digest.hexdigest()
