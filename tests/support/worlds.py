"""Worlds for tests: a scenario stepped with random commands."""

from __future__ import annotations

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
