"""Guidance alone (no physics): µs per `Pursuer.step` and robot-steps/s of `BatchPursuer`.

    .venv/bin/python -m services.bench.guidance [--quick]

Robots move by exact unicycle steps between guidance calls (outside the timed part), so the
share of rows in avoidance is that of a real chase. Each figure is the best of a few rounds,
which keeps it meaningful on a shared machine.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from services.guidance import BatchPursuer, GuidanceParams, Perception, Pursuer, RobotSpec
from services.guidance.batch import load_kernel
from services.guidance.geometry import FloatArray, wrap_angle

DT = 0.01


def scalar_case(obstacles: FloatArray, steps: int) -> float:
    """µs per step of one VPGL robot chasing a goal along +x, with the given obstacles."""
    p = Pursuer(RobotSpec("r0", "vpgl"), GuidanceParams())
    none = np.zeros((0, 3))
    perceptions = [
        Perception(k * DT, (0.0, 0.0, 0.0), (30.0, 0.0), None, obstacles, none)
        for k in range(steps)
    ]
    step = p.step
    t0 = time.perf_counter()
    for q in perceptions:
        step(q)
    return (time.perf_counter() - t0) / steps * 1e6


def move(poses: FloatArray, v: FloatArray, w: FloatArray) -> None:
    th = poses[:, 2]
    straight = np.abs(w) < 1e-12
    ws = np.where(straight, 1.0, w)
    poses[:, 0] += np.where(
        straight, v * np.cos(th) * DT, v / ws * (np.sin(th + w * DT) - np.sin(th))
    )
    poses[:, 1] += np.where(
        straight, v * np.sin(th) * DT, -v / ws * (np.cos(th + w * DT) - np.cos(th))
    )
    poses[:, 2] = wrap_angle(th + w * DT)


def batch_case(n: int, m: int, neighbours: bool, steps: int) -> tuple[float, float]:
    """(robot-steps/s, share of rows in avoidance) for n robots and m obstacles in a
    300 m × 300 m arena, chasing a goal that moves along +y."""
    rng = np.random.default_rng(7)
    specs = [RobotSpec(f"s{i}", "dpgl", alpha=float(rng.uniform(-0.6, 0.6))) for i in range(n)]
    batch = BatchPursuer(specs, GuidanceParams())
    obstacles = np.column_stack(
        [rng.uniform(-150, 150, m), rng.uniform(-150, 150, m), rng.uniform(1.0, 4.0, m)]
    )
    poses = np.column_stack(
        [rng.uniform(-150, 150, n), rng.uniform(-150, 150, n), rng.uniform(-math.pi, math.pi, n)]
    )
    none = np.zeros((0, 3))
    self_index = np.arange(n) if neighbours else np.full(n, -1)
    spent = 0.0
    avoiding = 0
    for k in range(steps):
        goals = np.tile([0.0, 1.0 * k * DT], (n, 1))
        others = np.column_stack([poses[:, :2], np.full(n, 0.3)]) if neighbours else none
        t0 = time.perf_counter()
        out = batch.step(k * DT, poses, goals, obstacles, others, self_index)
        spent += time.perf_counter() - t0
        avoiding += int(np.count_nonzero(out.mode_code == 1))
        move(poses, out.v, out.w)
    return n * steps / spent, avoiding / (n * steps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps, for a smoke run")
    args = ap.parse_args()
    steps = 2000 if args.quick else 20000
    rounds = 3 if args.quick else 5
    # Listed (a world lists what lies within the sensing range) but beyond the look-ahead.
    far = np.array([[10.0, 14.0, 1.0], [20.0, -14.0, 2.0], [-12.0, 13.0, 0.5]])
    near = np.array([[6.0, 3.0, 1.0]])  # within the look-ahead, not blocking
    blocking = np.array([[6.0, 0.2, 1.0]])
    for name, obs in [
        ("no obstacles", np.zeros((0, 3))),
        ("3 obstacles listed, none within the look-ahead", far),
        ("1 obstacle near, not blocking", near),
        ("1 obstacle blocking (avoidance)", blocking),
    ]:
        us = min(scalar_case(obs, steps) for _ in range(rounds))
        print(f"Pursuer.step, {name}: {us:.2f} µs")
    ticks = 20 if args.quick else 100
    load_kernel()  # compiled or loaded once, outside the timed steps
    for neighbours in (False, True):
        rate, share = 0.0, 0.0
        for _ in range(rounds):
            r, s = batch_case(1000, 50, neighbours, ticks)
            if r > rate:
                rate, share = r, s
        label = "with" if neighbours else "without"
        print(
            f"BatchPursuer N=1000, M=50, {label} robots as obstacles: "
            f"{rate:,.0f} robot-steps/s ({100 * share:.1f} % of rows in avoidance)"
        )


if __name__ == "__main__":
    main()
