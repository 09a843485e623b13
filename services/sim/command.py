"""`pursuit sim`: a scenario run headless in one process, through the same guidance code as the
networked agents.

Each tick: the world says what every robot senses, guidance turns that into (v, w), the world
steps with exact unicycle kinematics. Few robots go through the scalar `Pursuer` (the one a
networked agent runs, so `pursuit up --mode lockstep` reproduces this run); many go through
`BatchPursuer` (numpy over all robots, as in an agent host).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from services.convert import (
    guidance_params,
    observed_goal_velocity,
    perceptions_for,
    robot_specs,
    robot_velocity_vectors,
)
from services.guidance import BatchPursuer, Decision, Pursuer
from services.guidance.engine import BATCH_FROM, CHOICES, uses_batch
from services.runtime.output_file import check_writable
from services.runtime.progress import RunProgress
from services.runtime.report import run_report
from services.runtime.signals import stop_on_signals
from sim_world.scenario import Scenario, load_scenario
from sim_world.world import World, WorldEvent


class TickSink(Protocol):
    """Receives every tick of a run (the MCAP writer of `--out` is one)."""

    def on_start(self, world: World) -> None: ...

    def on_observe(
        self, world: World, goals: np.ndarray, decisions: Sequence[Decision] | None
    ) -> None:
        """Tick k, before the step: what the robots sensed (`goals`) and decided."""

    def on_events(self, world: World, events: Sequence[WorldEvent]) -> None:
        """After the step to tick k + 1: what happened during it."""

    def on_end(self, world: World, summary: dict[str, Any]) -> None: ...


@dataclass
class PoseHistory:
    """Poses every `every` ticks: times (T,), robots (T, N, 3), goal (T, 3)."""

    every: int
    times: list[float] = field(default_factory=list)
    robots: list[np.ndarray] = field(default_factory=list)
    goal: list[np.ndarray] = field(default_factory=list)
    modes: list[list[str]] = field(default_factory=list)

    def add(self, world: World, modes: list[str]) -> None:
        self.times.append(world.time)
        self.robots.append(world.robot_poses())
        self.goal.append(world.goal_pose())
        self.modes.append(modes)


@dataclass
class SimResult:
    summary: dict[str, Any]
    trace: PoseHistory
    decisions_at: dict[float, list[Decision]]
    """Full decisions (polar diagrams) at the requested snapshot times."""
    world: World
    """The world as the run left it (obstacles, bounds, capture times)."""


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    guidance: str = "auto",
    sink: TickSink | None = None,
    trace_every: int = 10,
    snapshots: tuple[float, ...] = (),
    progress: Callable[[World], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> SimResult:
    """Run `scenario` to its end condition and return its summary (docs/INTERFACES.md §4)."""
    started = time.perf_counter()
    world = World(scenario, seed=seed)
    specs = robot_specs(world)
    params = guidance_params(scenario)
    batch = uses_batch(guidance, len(specs))
    scalar = [Pursuer(spec, params) for spec in specs] if not batch else []
    group = BatchPursuer(specs, params) if batch else None
    trace = PoseHistory(every=max(1, trace_every))
    pending = sorted(snapshots)
    decisions_at: dict[float, list[Decision]] = {}
    if sink is not None:
        sink.on_start(world)
    obstacles = world.obstacle_circles()
    self_index = np.arange(len(specs))
    modes: list[str] = ["pursuit"] * len(specs)
    next_progress = time.monotonic() + 1.0
    while not world.done and not should_stop():
        goals = world.observed_goals()
        decisions: list[Decision] | None = None
        if group is None:
            decisions = [
                pursuer.step(perception)
                for pursuer, perception in zip(scalar, perceptions_for(world, goals), strict=True)
            ]
            v = np.fromiter((d.v for d in decisions), float, len(decisions))
            w = np.fromiter((d.w for d in decisions), float, len(decisions))
            modes = [d.mode for d in decisions]
        else:
            poses = world.robot_poses()
            velocity = None
            if world.independent_robots:
                others, self_index = np.empty((0, 3)), np.full(len(specs), -1)
            else:
                others = np.column_stack([poses[:, :2], world.robot_radii()])
                velocity = robot_velocity_vectors(world)
            out = group.step(
                world.time,
                poses,
                goals,
                obstacles,
                others,
                self_index,
                goal_velocity=np.tile(observed_goal_velocity(world), (len(specs), 1)),
                other_velocity=velocity,
            )
            v, w = out.v, out.w
            if sink is not None:
                decisions = out.decisions(range(len(specs)))
            if world.tick % trace.every == 0:
                modes = [str(m) for m in out.mode]
        if pending and world.time >= pending[0] - 1e-9:
            decisions_at[pending.pop(0)] = (
                decisions if decisions is not None else out.decisions(range(len(specs)))
            )
        if world.tick % trace.every == 0:
            trace.add(world, modes)
        if sink is not None:
            sink.on_observe(world, goals, decisions)
        events = world.step(v, w)
        if sink is not None:
            sink.on_events(world, events)
        if progress is not None and time.monotonic() >= next_progress:
            next_progress += 1.0
            progress(world)
    trace.add(world, modes)
    summary = world.summary(wall_time=time.perf_counter() - started)
    if sink is not None:
        sink.on_end(world, summary)
    return SimResult(summary=summary, trace=trace, decisions_at=decisions_at, world=world)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--out", type=Path, help="write every message of the run to this MCAP file")
    parser.add_argument("--summary", type=Path, help="write the summary JSON here")
    parser.add_argument("--plot", type=Path, help="draw the trajectories to this PNG")
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument(
        "--guidance",
        choices=CHOICES,
        default="auto",
        help=f"scalar Pursuer per robot, or BatchPursuer (auto: batch from {BATCH_FROM})",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress or table")


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario, seed=args.seed)
    check_writable(args.out, args.summary, args.plot)
    sink = None
    if args.out is not None:
        from services.sim.log_sink import SimLogSink

        sink = SimLogSink(args.out, scenario, command_line=sys.argv)

    bar = RunProgress(scenario.end.max_time, desc=scenario.name, enabled=not args.quiet)

    def show(world: World) -> None:
        bar.update(world.time, world.tick)

    with stop_on_signals() as stopped, bar:
        try:
            result = simulate(
                scenario,
                seed=args.seed,
                guidance=args.guidance,
                sink=sink,
                progress=show,
                should_stop=stopped.is_set,
            )
        except BaseException:
            if sink is not None:  # a run that fails still leaves a finished log of its ticks
                sink.close()
            raise
        show(result.world)
    summary = result.summary
    world = result.world
    summary["end"] = (
        "interrupted" if stopped.is_set() else f"{world.end_reason} (t = {world.time:.2f} s)"
    )
    if args.summary is not None:
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if args.plot is not None:
        from services.plot.command import draw_trace

        draw_trace(result.trace, result.world, scenario.name, args.plot)
    if not args.quiet:
        print_table(summary)
    if stopped.is_set():
        print("pursuit sim: interrupted; summary and log cover the run so far", file=sys.stderr)
        return 130
    return 0


def print_table(summary: dict[str, Any]) -> None:
    print("\n".join(run_report(summary)), flush=True)
