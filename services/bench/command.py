"""`pursuit bench sim|loop|record|sweep`: benchmarks that print their figures (not tests).

Each prints its measurements beside a baseline measured in the same run, so the ratios mean
something on a loaded or slow machine.
"""

from __future__ import annotations

import argparse
import importlib
import time
from pathlib import Path
from typing import Any

import numpy as np

SUITES = {
    "sim": "services.bench.command",
    "loop": "services.bench.loop",
    "record": "services.bench.record",
    "sweep": "services.bench.sweep",
}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("suite", choices=sorted(SUITES), help="what to measure")
    parser.add_argument("--scenarios", type=Path, default=Path("scenarios"))
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    parser.add_argument(
        "--long-seconds",
        type=float,
        default=10.0,
        metavar="S",
        help="loop: wall s of the 1000-robot real-time point (default 10; its target is 30)",
    )
    parser.add_argument(
        "--points",
        metavar="P,P",
        help="loop: which points to run, of one,ten,dense100,procs100,scale,dense1000 "
        "(default all; the baselines always run)",
    )


def run(args: argparse.Namespace) -> int:
    if args.suite == "sim":
        return bench_sim(args)
    module: Any = importlib.import_module(SUITES[args.suite])
    return int(module.bench(args))


def bench_sim(args: argparse.Namespace) -> int:
    from services.convert import guidance_params, perception_for, robot_specs
    from services.guidance import BatchPursuer, Pursuer
    from services.sim.command import simulate
    from sim_world.scenario import Scenario, load_scenario
    from sim_world.world import World

    s2 = load_scenario(args.scenarios / "paper-s2.yaml")
    data = s2.model_dump(by_alias=True)
    data["robots"] = data["robots"][:1]
    one = Scenario.model_validate(data)
    t0 = time.perf_counter()
    result = simulate(one, trace_every=10**9)
    wall = time.perf_counter() - t0
    ticks = result.summary["ticks"]
    print(
        f"paper-s2, 1 robot ({one.robots[0].law}): {ticks} ticks in {wall:.3f} s "
        f"= {ticks / wall:,.0f} ticks/s (target 50,000)"
    )

    big = load_scenario(args.scenarios / "swarm-1000.yaml")
    world = World(big)
    specs = robot_specs(world)
    params = guidance_params(big)
    batch = BatchPursuer(specs, params)
    n = len(specs)
    steps = 0
    obstacles = world.obstacle_circles()
    self_index = np.arange(n)
    t_guidance = 0.0
    t0 = time.perf_counter()
    budget = 20 if args.quick else 10**9
    while time.perf_counter() - t0 < args.seconds and not world.done and steps < budget:
        goals = world.observed_goals()
        poses = world.robot_poses()
        others = np.column_stack([poses[:, :2], world.robot_radii()])
        g0 = time.perf_counter()
        out = batch.step(world.time, poses, goals, obstacles, others, self_index)
        t_guidance += time.perf_counter() - g0
        world.step(out.v, out.w)
        steps += 1
    wall = time.perf_counter() - t0
    print(
        f"swarm-1000 ({n} robots, {len(obstacles)} obstacles): {steps} ticks in {wall:.3f} s "
        f"= {steps * n / wall:,.0f} robot-steps/s (target 1,000,000); "
        f"guidance {1e6 * t_guidance / max(1, steps * n):.2f} µs/robot, "
        f"physics {1e6 * (wall - t_guidance) / max(1, steps * n):.2f} µs/robot"
    )

    # The same perceptions through the scalar Pursuer, for the batch/scalar ratio.
    world = World(big)
    scalar = [Pursuer(spec, params) for spec in specs]
    goals = world.observed_goals()
    perceptions = [perception_for(world, i, goals[i]) for i in range(n)]
    t0 = time.perf_counter()
    rounds = 0
    while time.perf_counter() - t0 < min(args.seconds, 1.0) or rounds == 0:
        for pursuer, p in zip(scalar, perceptions, strict=True):
            pursuer.step(p)
        rounds += 1
    per_scalar = (time.perf_counter() - t0) / (rounds * n)
    poses = world.robot_poses()
    others = np.column_stack([poses[:, :2], world.robot_radii()])
    t0 = time.perf_counter()
    rounds = 0
    while time.perf_counter() - t0 < min(args.seconds, 1.0) or rounds == 0:
        batch.step(world.time, poses, goals, obstacles, others, self_index)
        rounds += 1
    per_batch = (time.perf_counter() - t0) / (rounds * n)
    print(
        f"guidance per robot: scalar Pursuer {1e6 * per_scalar:.2f} µs, "
        f"BatchPursuer {1e6 * per_batch:.2f} µs (x{per_scalar / per_batch:.1f})"
    )
    return 0
