"""Expansion of `swarm:` blocks into robots, deterministic for a seed.

Placement rules (m): a robot's disc keeps `GAP` from every other robot's disc and from every
obstacle surface, keeps out of the goal's capture disc (plus `GAP`) and stays inside the bounds
when there are any. `ring` puts robot k at angle 2πk/count on the ring and, where that spot is
taken, jitters it by a seeded Gaussian growing with each attempt; `box` and `random` (uniform
within the bounds) draw seeded uniform positions until one is free. DPGL deviations spread
evenly over `alpha_spread` in index order. Start headings are left to the world (initial θ*).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

from sim_world.geometry import FloatArray, ObstacleGeometry

Bounds = tuple[tuple[float, float], tuple[float, float]]


class SwarmBlock(Protocol):
    """What placement reads of a scenario's `swarm:` block (sim_world.scenario.Swarm)."""

    @property
    def count(self) -> int: ...
    @property
    def speed(self) -> float: ...
    @property
    def law(self) -> str: ...
    @property
    def alpha_spread(self) -> tuple[float, float]: ...
    @property
    def radius(self) -> float: ...
    @property
    def max_turn_rate(self) -> float: ...
    @property
    def id_prefix(self) -> str | None: ...
    @property
    def placement(self) -> Any: ...  # Ring | Box | RandomPlacement, read by `kind`


class SwarmRobot(NamedTuple):
    """One generated robot: the fields of a scenario's robot entry (units as there)."""

    id: str
    start: tuple[float, float]
    speed: float
    law: str
    alpha: float
    radius: float
    max_turn_rate: float


class Surroundings(NamedTuple):
    """The rest of the scenario that placement keeps clear of (m)."""

    seed: int
    discs: Sequence[tuple[float, float, float]]
    """x, y, radius of the robots placed by hand"""
    goal: tuple[float, float]
    capture_radius: float
    bounds: Bounds | None
    geometry: ObstacleGeometry


GAP = 0.1
"""Free space kept between robot discs and around obstacles at placement, m."""

ATTEMPTS = 2000
"""Candidate positions tried per robot before the placement is declared impossible."""


class _Occupancy:
    """Placed robot discs, checked with one vectorized distance per candidate."""

    def __init__(self, capacity: int) -> None:
        self.xyr: FloatArray = np.empty((max(capacity, 1), 3))
        self.n = 0

    def add(self, x: float, y: float, r: float) -> None:
        if self.n == len(self.xyr):
            self.xyr = np.concatenate([self.xyr, np.empty_like(self.xyr)])
        self.xyr[self.n] = (x, y, r)
        self.n += 1

    def free(self, x: float, y: float, r: float) -> bool:
        if self.n == 0:
            return True
        placed = self.xyr[: self.n]
        d = np.hypot(placed[:, 0] - x, placed[:, 1] - y)
        return bool(np.all(d >= placed[:, 2] + r + GAP))


def expand_swarms(
    swarms: Sequence[SwarmBlock], around: Surroundings, *, single: bool
) -> list[SwarmRobot]:
    """The robots of every swarm block, in block then index order; `single` when the scenario
    has one block (not a list), which names errors `swarm` rather than `swarm.J`."""
    if not swarms:
        return []
    children = np.random.SeedSequence(around.seed).spawn(len(swarms))
    total = len(around.discs) + sum(s.count for s in swarms)
    occupied = _Occupancy(total)
    for x, y, r in around.discs:
        occupied.add(x, y, r)
    out: list[SwarmRobot] = []
    for j, swarm in enumerate(swarms):
        where = "swarm" if single else f"swarm.{j}"
        prefix = swarm.id_prefix if swarm.id_prefix is not None else ("s" if single else f"s{j}_")
        rng = np.random.default_rng(children[j])
        points = _place(swarm, around, occupied, rng, where)
        width = len(str(swarm.count - 1))
        lo, hi = swarm.alpha_spread
        alphas = np.linspace(lo, hi, swarm.count) if swarm.count > 1 else [0.5 * (lo + hi)]
        for k, (x, y) in enumerate(points):
            out.append(
                SwarmRobot(
                    id=f"{prefix}{k:0{width}d}",
                    start=(x, y),
                    speed=swarm.speed,
                    law=swarm.law,
                    alpha=float(alphas[k]),
                    radius=swarm.radius,
                    max_turn_rate=swarm.max_turn_rate,
                )
            )
    return out


def _place(
    swarm: SwarmBlock,
    around: Surroundings,
    occupied: _Occupancy,
    rng: np.random.Generator,
    where: str,
) -> list[tuple[float, float]]:
    bounds = around.bounds
    geometry = around.geometry
    placement = swarm.placement
    r = swarm.radius
    gx, gy = around.goal
    keep_from_goal = around.capture_radius + r + GAP

    def ok(x: float, y: float) -> bool:
        if bounds is not None and not (
            bounds[0][0] + r <= x <= bounds[1][0] - r and bounds[0][1] + r <= y <= bounds[1][1] - r
        ):
            return False
        if math.hypot(x - gx, y - gy) < keep_from_goal:
            return False
        if geometry.count and float(geometry.surface_distance(np.array([[x, y]])).min()) < r + GAP:
            return False
        return occupied.free(x, y, r)

    if placement.kind == "random":
        if bounds is None:
            raise ValueError(f"{where}.placement: random placement needs bounds")
        lo = (bounds[0][0], bounds[0][1])
        hi = (bounds[1][0], bounds[1][1])
    elif placement.kind == "box":
        lo, hi = placement.min, placement.max
    else:
        lo = hi = (0.0, 0.0)

    points: list[tuple[float, float]] = []
    for k in range(swarm.count):
        found: tuple[float, float] | None = None
        for attempt in range(ATTEMPTS):
            if placement.kind == "ring":
                angle = 2.0 * math.pi * k / swarm.count
                x = placement.center[0] + placement.radius * math.cos(angle)
                y = placement.center[1] + placement.radius * math.sin(angle)
                if attempt:
                    sigma = 0.5 * (r + GAP) * math.sqrt(attempt)
                    dx, dy = rng.normal(0.0, sigma, 2)
                    x, y = x + float(dx), y + float(dy)
            else:
                x = float(rng.uniform(lo[0], hi[0]))
                y = float(rng.uniform(lo[1], hi[1]))
            if ok(x, y):
                found = (x, y)
                break
        if found is None:
            raise ValueError(
                f"{where}.placement: cannot place robot {k} of {swarm.count} without "
                f"overlapping robots or obstacles; enlarge the area or reduce count"
            )
        occupied.add(found[0], found[1], r)
        points.append(found)
    return points
