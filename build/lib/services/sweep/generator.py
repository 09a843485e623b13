"""Scenarios made from a few numbers: a goal at the origin, robots on a circle around it,
random circular obstacles in a square arena.

The layout is drawn from the case's `seed` (its own random stream, apart from the world's,
which drives the maneuvers and the noise), so a case is the same scenario every time. Units:
metres, seconds, radians, m/s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from services.sweep.parameters import Document, ParameterError

ROBOT_SPACING = 1.0
"""m: the least distance between two robots' starts (their radii are 0.3 m)."""
OBSTACLE_CLEARANCE = 2.0
"""m: the least gap between an obstacle's surface and a start (goal or robot)."""
LAYOUT_STREAM = 0x5EE9
"""Mixed into the seed so the layout's draws are not the world's."""
PLACEMENT_TRIES = 200


class GenerateSpec(BaseModel):
    """The `generate:` block: defaults of the generator's parameters."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    robots: int = Field(1, ge=1, le=10_000)
    start_distance: float = Field(20.0, gt=0.0, allow_inf_nan=False, description="m")
    arena: float | None = Field(
        None, gt=0.0, allow_inf_nan=False, description="m; None: unbounded, no obstacles"
    )
    obstacle_density: float = Field(0.0, ge=0.0, allow_inf_nan=False, description="per 1000 m²")
    obstacle_radius: float = Field(2.0, gt=0.0, allow_inf_nan=False, description="m")
    robot_speed: float = Field(1.25, gt=0.0, allow_inf_nan=False, description="m/s")
    goal_speed: float = Field(1.0, ge=0.0, allow_inf_nan=False, description="m/s")
    max_time: float = Field(600.0, gt=0.0, allow_inf_nan=False, description="s")


def generate(spec: GenerateSpec, values: dict[str, Any], name: str) -> Document:
    """The scenario document for one case: `values` override the spec's fields of the same
    name. Raises `ParameterError` when the layout cannot be drawn."""
    knobs = {
        **spec.model_dump(),
        **{k: v for k, v in values.items() if k in GenerateSpec.model_fields},
    }
    seed = int(values.get("seed", 0))
    rng = np.random.default_rng([seed, LAYOUT_STREAM])
    n = int(knobs["robots"])
    distance = float(knobs["start_distance"])
    arena = knobs["arena"]
    if arena is not None and distance > 0.5 * float(arena):
        raise ParameterError(
            f"start_distance: {distance:g} m does not fit in an arena of {arena:g} m"
        )
    if n > 1 and 2.0 * math.pi * distance < n * ROBOT_SPACING:
        raise ParameterError(f"robots: {n} robots do not fit on a circle of {distance:g} m")
    starts = _robot_starts(rng, n, distance)
    doc: Document = {
        "name": name,
        "seed": seed,
        "end": {"on": "first_capture", "max_time": float(knobs["max_time"])},
        "goal": {
            "start": [0.0, 0.0],
            "motion": {
                "kind": "straight",
                "speed": float(knobs["goal_speed"]),
                "heading": float(rng.uniform(-math.pi, math.pi)),
            },
        },
        "robots": [
            {
                "id": f"r{k}",
                "start": [float(x), float(y)],
                "speed": float(knobs["robot_speed"]),
                "law": "vpgl",
            }
            for k, (x, y) in enumerate(starts)
        ],
    }
    if arena is not None:
        half = 0.5 * float(arena)
        doc["bounds"] = [[-half, -half], [half, half]]
        doc["obstacles"] = _obstacles(
            rng,
            half,
            float(knobs["obstacle_density"]),
            float(knobs["obstacle_radius"]),
            [(0.0, 0.0), *starts],
        )
    elif float(knobs["obstacle_density"]) > 0.0:
        raise ParameterError("obstacle_density: needs an arena")
    return doc


def _robot_starts(rng: np.random.Generator, n: int, distance: float) -> list[tuple[float, float]]:
    starts: list[tuple[float, float]] = []
    for _ in range(n * PLACEMENT_TRIES):
        if len(starts) == n:
            break
        bearing = rng.uniform(-math.pi, math.pi)
        p = (distance * math.cos(bearing), distance * math.sin(bearing))
        if all(math.dist(p, q) >= ROBOT_SPACING for q in starts):
            starts.append(p)
    if len(starts) < n:
        raise ParameterError(f"robots: could not place {n} robots {ROBOT_SPACING:g} m apart")
    return starts


def _obstacles(
    rng: np.random.Generator,
    half: float,
    density: float,
    largest: float,
    keep_clear: list[tuple[float, float]],
) -> list[dict[str, Any]]:
    """Round(density · area / 1000) circles, radii uniform in [largest / 2, largest], clear of
    the starts and of each other; fewer only if the arena is too crowded."""
    count = round(density * (2.0 * half) ** 2 / 1000.0)
    placed: list[tuple[float, float, float]] = []
    for _ in range(count * PLACEMENT_TRIES):
        if len(placed) == count:
            break
        radius = rng.uniform(0.5 * largest, largest)
        x, y = rng.uniform(-half + radius, half - radius, size=2)
        if all(math.dist((x, y), p) >= radius + OBSTACLE_CLEARANCE for p in keep_clear) and all(
            math.dist((x, y), (ox, oy)) >= radius + r for ox, oy, r in placed
        ):
            placed.append((float(x), float(y), float(radius)))
    if len(placed) < count:
        raise ParameterError(
            f"obstacle_density: could place only {len(placed)} of {count} obstacles"
        )
    return [{"kind": "circle", "center": [x, y], "radius": r} for x, y, r in placed]
