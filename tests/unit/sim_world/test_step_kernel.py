"""The compiled world step: the same floats as the array code, the same collisions as a
pymunk step on every tick, every close robot pair listed."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_world import step_kernel
from sim_world.random_swarm import random_swarm
from sim_world.scenario import Scenario
from sim_world.world import World
from tests.support.worlds import array_move


def _commands(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Commands beyond the limits both ways, exact zeros of both signs, straight lines."""
    v = rng.uniform(-1.0, 4.0, n)
    w = rng.uniform(-8.0, 8.0, n)
    special = rng.integers(0, 6, n)
    v[special == 0] = 0.0
    v[special == 1] = -0.0
    w[special == 2] = 0.0
    w[special == 3] = -0.0
    return v, w


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_move_gives_the_array_codes_floats(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    pose = np.column_stack(
        [rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(-math.pi, math.pi, n)]
    )
    pose[: n // 4, 2] = math.pi - rng.uniform(0.0, 1e-3, n // 4)  # about to wrap
    speed = rng.uniform(0.5, 2.0, n)
    wmax = rng.uniform(0.5, 6.0, n)
    active = np.ones(n, dtype=bool)
    dt = float(rng.choice([0.01, 0.05, 0.2]))
    path = rng.uniform(0, 10, n)
    travel = np.zeros(n)
    rows = rng.permutation(n + 1)[:n]
    bodies = np.zeros((n + 1, 2))
    vw = np.zeros((n, 2))
    want_path = path.copy()
    want_travel = travel.copy()
    for tick in range(60):
        if tick == 30:
            active[rng.integers(0, n, 3)] = False  # captured robots stop
        v, w = _commands(rng, n)
        want, want_v, want_w, want_step = array_move(pose, v, w, speed, wmax, active, dt)
        step_kernel.move(
            v, w, speed, wmax, active, bool(active.all()), dt, pose, vw, path, travel, rows, bodies
        )
        assert pose.tobytes() == want.tobytes()
        assert vw[:, 0].tobytes() == want_v.tobytes()
        assert vw[:, 1].tobytes() == want_w.tobytes()  # signed zeros included
        assert bodies[rows].tobytes() == pose[:, :2].tobytes()
        want_path += want_step
        want_travel += want_step
        assert path.tobytes() == want_path.tobytes()
        assert travel.tobytes() == want_travel.tobytes()


def test_a_non_finite_command_is_found_before_anything_moves() -> None:
    v = np.array([1.0, 1.0, math.nan, math.inf])
    w = np.array([0.0, math.inf, 0.0, 0.0])
    assert step_kernel.first_non_finite(v, w) == 1
    assert step_kernel.first_non_finite(v[:1], w[:1]) == -1


def _crowded(seed: int) -> Scenario:
    """A random swarm packed tight: robots and obstacles touch often under random commands;
    every third seed takes steps of several robot radii (it may jump into a polygon)."""
    scenario = random_swarm(seed, max_time=6.0, area_per_robot=4.0 + 4.0 * (seed % 4))
    if seed % 3:
        return scenario
    data = scenario.model_dump(by_alias=True)
    data["dt"] = 0.25
    for block in data["swarm"]:
        block["speed"] = 8.0
    data["independent_robots"] = seed % 2 == 0
    return Scenario.model_validate(data)


def _run(scenario: Scenario, seed: int) -> tuple[list[Any], list[bytes], dict[str, Any]]:
    world = World(scenario, seed=seed)
    geometry = scenario.obstacle_geometry()
    rng = np.random.default_rng(seed)
    events: list[Any] = []
    states: list[bytes] = []
    while not world.done:
        for e in world.step(rng.uniform(0, 10, world.n), rng.uniform(-3, 3, world.n)):
            events.append((world.tick, tuple(e)))
        clearance = world.clearance()
        # Exact every tick: the candidates' nearest primitive is the nearest of them all.
        exact = np.maximum(geometry.surface_distance(world.robot_poses()[:, :2]).min(axis=1), 0)
        assert clearance.tobytes() == exact.tobytes()
        states.append(clearance.tobytes() + world.min_clearance.tobytes())
    return events, states, world.summary(0.0)


def test_skipping_idle_physics_changes_no_collision(monkeypatch: pytest.MonkeyPatch) -> None:
    runs = [(seed, _crowded(seed)) for seed in range(18)]
    skipping = [_run(scenario, seed) for seed, scenario in runs]
    monkeypatch.setattr(World, "_needs_physics", lambda self, clear: True)
    stepping = [_run(scenario, seed) for seed, scenario in runs]
    assert skipping == stepping
    collisions = [sum(r["collisions"] for r in summary["robots"]) for _, _, summary in stepping]
    assert sum(c > 0 for c in collisions) >= 6  # the comparison saw collisions


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 200),
    spread=st.sampled_from([1.0, 20.0, 1e6]),
    reach=st.floats(0.0, 3.0),
    seed=st.integers(0, 2**32 - 1),
    room=st.sampled_from([1, 400]),
)
def test_close_pairs_finds_every_close_pair_once(
    n: int, spread: float, reach: float, seed: int, room: int
) -> None:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-spread, spread, n)
    y = rng.uniform(-spread, spread, n)
    x[: n // 5] = x[0]  # coincident robots
    y[: n // 5] = y[0]
    radius = rng.uniform(0.1, 0.6, n)
    i, j = np.triu_indices(n, 1)
    close = np.hypot(x[j] - x[i], y[j] - y[i]) < radius[i] + radius[j] + reach - 1e-9
    maybe = np.hypot(x[j] - x[i], y[j] - y[i]) < radius[i] + radius[j] + reach + 1e-9
    pairs = np.zeros((room, 2), dtype=np.intp)
    found = step_kernel.close_pairs(x, y, radius, reach, pairs)
    if found > room:
        pairs = np.zeros((found, 2), dtype=np.intp)
        assert step_kernel.close_pairs(x, y, radius, reach, pairs) == found
    got = {tuple(p) for p in pairs[:found].tolist()}
    assert len(got) == found
    assert {(a, b) for a, b in zip(i[close].tolist(), j[close].tolist(), strict=True)} <= got
    assert got <= {(a, b) for a, b in zip(i[maybe].tolist(), j[maybe].tolist(), strict=True)}


def test_the_nearest_pursuer_is_numpys_argmin_of_squared_distances() -> None:
    rng = np.random.default_rng(5)
    for n in (2, 3, 20, 500):
        poses = rng.integers(-3, 4, (n, 3)).astype(float)  # many ties
        poses[:, :2] += rng.choice([0.0, 0.1], (n, 2))
        for xy in (poses[:, :2], np.ascontiguousarray(poses[:, :2])):  # a view, a copy
            gx, gy = (float(c) for c in rng.uniform(-3, 3, 2))
            d2 = (xy[:, 0] - gx) ** 2 + (xy[:, 1] - gy) ** 2
            k, got = step_kernel.nearest(xy, gx, gy)
            assert (k, got) == (int(d2.argmin()), float(d2.min()))


_LOADED_KERNELS = """
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
from sim_world import step_kernel
from sim_world.scenario import load_scenario
from sim_world.world import World, load_step_kernel

def loaded():
    return {name: len(f.signatures) for name, f in vars(step_kernel).items()
            if isinstance(f, CPUDispatcher)}

scenario = load_scenario(sys.argv[1])
load_step_kernel(scenario)
before = loaded()
world = World(scenario)
rng = np.random.default_rng(0)
for _ in range(30):
    world.step(rng.uniform(0, 2, world.n), rng.uniform(-1, 1, world.n))
print(json.dumps([before, loaded()]))
"""


@pytest.mark.parametrize("name", ["dense-100", "paper-s2"])
def test_loading_the_kernel_for_a_scenario_leaves_its_steps_nothing_to_load(name: str) -> None:
    """A fresh process: after `load_step_kernel(scenario)`, the scenario's world steps with
    the kernels already loaded (no first-step load inside a real-time world's clock)."""
    scenario = Path(__file__).parents[3] / "scenarios" / f"{name}.yaml"
    out = subprocess.run(
        [sys.executable, "-c", _LOADED_KERNELS, str(scenario)],
        capture_output=True, text=True, check=True, timeout=120,
    )  # fmt: skip
    before, after = json.loads(out.stdout)
    assert any(before.values())
    assert after == before
