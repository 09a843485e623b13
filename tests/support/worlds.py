"""Worlds for tests: a scenario stepped with random commands."""

from __future__ import annotations

import math

import numpy as np

from sim_world.scenario import Scenario
from sim_world.world import World


def stepped(scenario: Scenario, seed: int, ticks: int) -> World:
    """A world of `scenario` (seed `seed`) after `ticks` ticks of random commands drawn from
    the same seed (fewer if the run ends first)."""
    world = World(scenario, seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(ticks):
        if world.done:
            break
        world.step(rng.uniform(0, 1.25, world.n), rng.uniform(-3, 3, world.n))
    return world


def array_move(
    pose: np.ndarray,
    v: np.ndarray,
    w: np.ndarray,
    speed: np.ndarray,
    wmax: np.ndarray,
    active: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step of exact unicycle kinematics for every robot in numpy, as the world computed
    it before its compiled pass (the reference of `step_kernel.move`): returns the new pose
    (N, 3) [x, y, θ], v and w saturated (N,), and the step lengths v dt (N,)."""
    pm = pose.copy()
    v = np.minimum(v, speed)
    np.maximum(v, 0.0, out=v)
    w = np.minimum(w, wmax)
    np.maximum(w, -wmax, out=w)
    if not active.all():
        v *= active
        w *= active
    th = pm[:, 2]
    half = (0.5 * dt) * w
    step = v * dt
    ratio = np.sin(half)
    np.divide(ratio, half, out=ratio, where=half != 0.0)
    ratio[half == 0.0] = 1.0
    chord = step * ratio
    mid = th + half
    pm[:, 0] += chord * np.cos(mid)
    pm[:, 1] += chord * np.sin(mid)
    th += 2.0 * half
    if np.abs(th).max() > math.pi:
        pm[:, 2] = math.pi - np.remainder(math.pi - th, 2.0 * math.pi)
    return pm, v, w, step
