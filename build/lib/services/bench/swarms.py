"""`pursuit bench swarms`: collisions and captures of swarms, with the avoidance of moving
neighbours (velocity obstacles and braking) and without it (every robot a fixed circle).

Prints, for the shipped swarm scenarios (`swarm-20`, `swarm-chase`), the capture time and
the collisions of both; then runs `--runs` seeded random swarms (`sim_world.random_swarm`)
both ways and prints the share of runs with a collision, the share captured, and the mean
capture time. The runs without the new avoidance are the baseline, measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from services.sim.command import simulate
from sim_world.random_swarm import random_swarm
from sim_world.scenario import Scenario, load_scenario

MODES = ("velocity", "static")
SHIPPED = ("swarm-20", "swarm-chase")
"""The shipped swarm scenarios (`swarm-1000` measures throughput: `pursuit bench sim`)."""


@dataclass(frozen=True)
class SwarmBenchOptions:
    """runs: random swarms per mode; quick: a few runs."""

    scenarios: Any  # Path of the scenario directory
    runs: int
    quick: bool


@dataclass
class Tally:
    runs: int = 0
    collided: int = 0
    collisions: int = 0
    captured: int = 0
    capture_time: float = 0.0

    def add(self, summary: dict[str, Any]) -> None:
        hits = sum(int(r["collisions"]) for r in summary["robots"])
        self.runs += 1
        self.collided += hits > 0
        self.collisions += hits
        if summary["captured"]:
            self.captured += 1
            self.capture_time += float(summary["capture_time"])

    def line(self, mode: str) -> str:
        mean = self.capture_time / self.captured if self.captured else float("nan")
        return (
            f"  {mode:8s}: runs with a collision {self.collided}/{self.runs} "
            f"({100.0 * self.collided / max(1, self.runs):.2f} %), collisions {self.collisions}, "
            f"captured {self.captured}/{self.runs} "
            f"({100.0 * self.captured / max(1, self.runs):.2f} %), mean capture time {mean:.2f} s"
        )


def with_avoidance(scenario: Scenario, mode: str) -> Scenario:
    """`scenario` with `guidance.robot_avoidance` set to `mode`."""
    data = scenario.model_dump(by_alias=True)
    data["guidance"] = {**data.get("guidance", {}), "robot_avoidance": mode}
    return Scenario.model_validate(data)


def shipped(options: SwarmBenchOptions) -> Iterable[str]:
    for name in SHIPPED:
        base = load_scenario(options.scenarios / f"{name}.yaml")
        for mode in MODES:
            t0 = time.perf_counter()
            summary = simulate(with_avoidance(base, mode), trace_every=10**9).summary
            hits = sum(int(r["collisions"]) for r in summary["robots"])
            yield (
                f"{name} ({len(base.robots)} robots), {mode}: capture time "
                f"{summary['capture_time']}, collisions {hits} "
                f"(wall {time.perf_counter() - t0:.1f} s)"
            )


def random_runs(options: SwarmBenchOptions) -> dict[str, Tally]:
    tallies = {mode: Tally() for mode in MODES}
    t0 = time.monotonic()
    for seed in range(options.runs):
        for mode in MODES:
            scenario = random_swarm(seed, robot_avoidance=mode)
            tallies[mode].add(simulate(scenario, trace_every=10**9).summary)
        if time.monotonic() - t0 > 10.0:
            t0 = time.monotonic()
            print(f"  {seed + 1}/{options.runs} swarms", file=sys.stderr)
    return tallies


def bench(args: argparse.Namespace) -> int:
    options = SwarmBenchOptions(
        scenarios=args.scenarios, runs=5 if args.quick else args.runs, quick=args.quick
    )
    for line in shipped(options):
        print(line)
    tallies = random_runs(options)
    print(f"random swarms (5-50 robots, mixed laws, every goal motion, obstacles), {options.runs}:")
    for mode in MODES:
        print(tallies[mode].line(mode))
    return 0
