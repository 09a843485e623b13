"""Swarms that do not collide: seeded random swarms, overlapping and trapped starts, and the
paper's runs unchanged by the avoidance of moving neighbours."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.sim.command import simulate
from sim_world.random_swarm import MOTIONS, random_swarm
from sim_world.scenario import Scenario, load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"

# 240 seeded swarms (5 to 50 robots of mixed laws, every goal motion in turn, obstacle
# fields) in small arenas with a short time limit, in chunks so that a failure names its seed.
CHUNKS = 8
PER_CHUNK = 30


def _collisions(summary: dict[str, Any]) -> int:
    return sum(int(r["collisions"]) for r in summary["robots"])


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(CHUNKS))
def test_random_swarms_capture_without_collisions(chunk: int) -> None:
    failures = []
    for seed in range(chunk * PER_CHUNK, (chunk + 1) * PER_CHUNK):
        scenario = random_swarm(seed, max_time=30.0, area_per_robot=25.0, min_width=24.0)
        summary = simulate(scenario, guidance="batch", trace_every=10**9).summary
        if _collisions(summary) or not summary["captured"]:
            failures.append((seed, len(scenario.robots), _collisions(summary), summary["captured"]))
    assert failures == []


def test_random_swarms_cover_sizes_laws_and_motions() -> None:
    scenarios = [random_swarm(seed) for seed in range(12)]
    assert {s.goal.motion.kind for s in scenarios} == set(MOTIONS)
    sizes = [len(s.robots) for s in scenarios]
    assert min(sizes) >= 5 and max(sizes) <= 50
    assert {r.law for s in scenarios for r in s.robots} == {"vpgl", "dpgl", "pn"}
    assert all(s.obstacles for s in scenarios)


def test_the_scalar_and_batch_engines_run_a_random_swarm_alike() -> None:
    scenario = random_swarm(1, max_time=30.0)
    a = simulate(scenario, guidance="scalar", trace_every=10**9).summary
    b = simulate(scenario, guidance="batch", trace_every=10**9).summary
    assert (a["capture_time"], a["captured_by"]) == (b["capture_time"], b["captured_by"])
    for ra, rb in zip(a["robots"], b["robots"], strict=True):
        # Closed loop: rounding differences of the two engines may grow, but stay small.
        assert ra["path_length"] == pytest.approx(rb["path_length"], abs=1e-3)


def _with(scenario: Scenario, **changes: Any) -> Scenario:
    data = scenario.model_dump(by_alias=True)
    data.update(changes)
    return Scenario.model_validate(data)


def test_the_velocity_avoidance_removes_the_collisions_of_the_static_one() -> None:
    # Seeds whose swarms collide when robots are fixed circles to each other.
    static = [random_swarm(s, robot_avoidance="static") for s in (0, 4, 5, 15)]
    moving = [random_swarm(s) for s in (0, 4, 5, 15)]
    assert sum(_collisions(simulate(s, trace_every=10**9).summary) for s in static) > 0
    assert sum(_collisions(simulate(s, trace_every=10**9).summary) for s in moving) == 0


@pytest.mark.parametrize("guidance", ["scalar", "batch"])
def test_robots_starting_overlapping_or_inside_an_obstacle_separate(guidance: str) -> None:
    robots = [
        {"id": "a", "start": [-10.0, 0.0, 0.0], "speed": 1.25, "law": "vpgl"},
        {"id": "b", "start": [-10.2, 0.1, 0.0], "speed": 1.25, "law": "vpgl"},  # overlaps a
        {"id": "c", "start": [-9.9, -0.3, 3.0], "speed": 1.25, "law": "dpgl", "alpha": 0.3},
        # d overlaps o0 (its centre 0.1 m off the surface: the scenario refuses one inside).
        {"id": "d", "start": [0.0, 9.6, -1.5], "speed": 1.25, "law": "pn"},
    ]
    scenario = Scenario.model_validate(
        {
            "name": "overlap",
            "goal": {"start": [12.0, 0.0], "motion": {"kind": "straight", "speed": 0.5}},
            "end": {"on": "all_captured", "max_time": 60.0},
            "robots": robots,
            "obstacles": [{"kind": "circle", "center": [0.0, 8.0], "radius": 1.5}],
        }
    )
    result = simulate(scenario, guidance=guidance, trace_every=5)
    poses = np.array(result.trace.robots)
    assert np.isfinite(poses).all()
    # Within 3 s every pair is clear of each other and d is out of the obstacle.
    late = poses[np.array(result.trace.times) >= 3.0]
    xy = late[:, :, :2]
    gaps = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    gaps[:, np.arange(4), np.arange(4)] = np.inf
    assert gaps.min() > 0.6
    assert np.linalg.norm(late[:, 3, :2] - [0.0, 8.0], axis=1).min() > 1.8
    summary = result.summary
    assert summary["captured_by"] and _collisions(summary) == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    ["fig3-g1", "fig3-g2", "fig4", "paper-s1", "paper-s2", "paper-s2-ne", "paper-s3", "paper-s4"],
)
def test_the_papers_runs_are_unchanged_by_the_swarm_avoidance(name: str) -> None:
    # One robot against static obstacles (or side by side, independent): the velocity
    # obstacles and the braking never act, so the runs equal the paper's method bit for bit.
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    guidance = scenario.guidance.model_dump()
    ours = _with(scenario, guidance={**guidance, "robot_avoidance": "velocity"})
    paper = _with(scenario, guidance={**guidance, "robot_avoidance": "static"})
    a = simulate(ours, trace_every=1)
    b = simulate(paper, trace_every=1)
    assert a.summary["capture_time"] == b.summary["capture_time"]
    assert np.array_equal(np.array(a.trace.robots), np.array(b.trace.robots))
    for ra, rb in zip(a.summary["robots"], b.summary["robots"], strict=True):
        assert ra == rb
    assert not math.isnan(a.summary["sim_time"])
