"""Seeded random swarm scenarios: what a new user tries with "many robots chasing one target".

`random_swarm(seed)` draws a bounded square arena, an obstacle field of circles and convex
polygons, a goal with one of every goal motion (in turn by seed), and 5 to 50 robots of mixed
laws (VPGL, DPGL with a spread of deviations, PN) that sense and avoid each other, placed at
random (seeded, no overlaps). The robots are faster than the goal (1.25 against at most
1.0 m/s), so capture is guaranteed (Props. 2, 3) and collisions are avoidable. The tests and
`pursuit bench swarms` run these.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim_world.scenario import Scenario

MOTIONS = ("straight", "circle", "zigzag", "random_turns", "evasive", "waypoints")
"""Goal motions, one per seed in turn."""

LAWS = ("vpgl", "dpgl", "pn")


def _motion(kind: str, rng: np.random.Generator, half: float) -> dict[str, Any]:
    speed = float(rng.uniform(0.4, 1.0))
    heading = float(rng.uniform(-math.pi, math.pi))
    if kind == "straight":
        return {"kind": kind, "speed": speed, "heading": heading}
    if kind == "circle":
        return {"kind": kind, "speed": speed, "heading": heading, "turn_rate": 0.2}
    if kind == "zigzag":
        period = 12.0
        return {
            "kind": kind,
            "speed": speed,
            "heading": heading,
            "amplitude": 0.2 * speed * period,
            "period": period,
        }
    if kind == "random_turns":
        return {"kind": kind, "speed": speed, "heading": heading, "mean_interval": 3.0}
    if kind == "evasive":
        return {"kind": kind, "speed": speed, "heading": heading, "flee_range": 8.0}
    points = rng.uniform(-0.7 * half, 0.7 * half, (4, 2)).round(2).tolist()
    return {"kind": "waypoints", "speed": speed, "points": points, "loop": True}


def _obstacles(rng: np.random.Generator, half: float, count: int) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for k in range(count):
        size = float(rng.uniform(0.8, 2.5))
        # Never over the goal's start: a goal that begins inside an obstacle cannot be reached.
        while True:
            cx, cy = (float(c) for c in rng.uniform(-0.8 * half, 0.8 * half, 2).round(2))
            if math.hypot(cx, cy) > size + 3.0:
                break
        if k % 4 == 3:  # a regular polygon, turned at random: convex after rounding too
            n = int(rng.integers(3, 7))
            angles = rng.uniform(0.0, 2.0 * math.pi) + 2.0 * math.pi * np.arange(n) / n
            pts = [
                [round(cx + size * math.cos(a), 2), round(cy + size * math.sin(a), 2)]
                for a in angles
            ]
            out.append({"kind": "polygon", "points": pts})
        else:
            out.append({"kind": "circle", "center": [cx, cy], "radius": round(size, 2)})
    return out


def random_swarm(
    seed: int,
    *,
    robots: int | None = None,
    max_time: float = 60.0,
    robot_avoidance: str | None = None,
    area_per_robot: float = 60.0,
    min_width: float = 40.0,
) -> Scenario:
    """Scenario number `seed`: `robots` (default 5 to 50, drawn) pursuers; `robot_avoidance`
    ('velocity' | 'static', None for the default) how they avoid each other; the arena a
    square of `area_per_robot` m² per robot, at least `min_width` m wide."""
    rng = np.random.default_rng(seed)
    n = int(robots) if robots is not None else int(rng.integers(5, 51))
    half = 0.5 * max(min_width, math.sqrt(area_per_robot * n))
    kind = MOTIONS[seed % len(MOTIONS)]
    swarms: list[dict[str, Any]] = []
    counts = np.bincount(rng.integers(0, len(LAWS), n), minlength=len(LAWS))
    for law, count in zip(LAWS, counts.tolist(), strict=True):
        if count == 0:
            continue
        block: dict[str, Any] = {
            "count": count,
            "placement": {"kind": "random"},
            "speed": 1.25,
            "law": law,
            "id_prefix": law[0],
        }
        if law == "dpgl":
            block["alpha_spread"] = [-0.5, 0.5]
        swarms.append(block)
    guidance: dict[str, Any] = {}
    if robot_avoidance is not None:
        guidance["robot_avoidance"] = robot_avoidance
    data: dict[str, Any] = {
        "name": f"random-swarm-{seed}",
        "dt": 0.02,
        "capture_radius": 1.0,
        "seed": seed,
        "end": {"on": "first_capture", "max_time": max_time},
        "bounds": [[-half, -half], [half, half]],
        "goal": {"start": [0.0, 0.0], "motion": _motion(kind, rng, half)},
        "swarm": swarms,
        "obstacles": _obstacles(rng, half, int(rng.integers(3, 4 + n // 4))),
        "sensing": {"range": 10.0, "noise_std": 0.0},
        "guidance": guidance,
    }
    return Scenario.model_validate(data)
