"""`pursuit bench sim`: the headless engine's throughput, each figure beside a baseline
measured in the same run (the machine may be loaded: read the ratios), between two timings
of a fixed Python loop (`machine_probe`: how fast the machine ran). Times are the
process's CPU time, which a machine shared with other jobs skews far less than wall time;
on an idle machine the two agree.

- paper scenario 2 with one robot: ticks/s.
- swarms of 100, 1000 and 5000 robots (`swarm-1000`'s density of robots, its obstacles
  spread over the larger arena): robot-steps/s with the avoidance of moving neighbours and,
  as the baseline, with every robot a fixed circle; guidance and physics µs per robot; the
  growth of the per-robot cost from 1000 to 5000 robots.
- `swarm-chase` (20 robots) headless: ticks/s, against the one-robot figure; and with
  `--guidance batch`, against the scalar run.
- `swarm-chase` with its MCAP log (`pursuit sim --out`): messages/s of the log alone (the
  CPU time of its calls), `LOG_RUNS` times: a run-to-run spread of 10 to 20 % on a shared
  machine, so the median and the best are printed.
- guidance per robot on the same perceptions: scalar `Pursuer` against `BatchPursuer`.
- the compiled batch kernel's start-up: compiling it with an empty numba cache, and loading
  it from the cache, each in a fresh process (its first `BatchPursuer.step` pays one of the
  two). The swarm figures above are measured with it loaded.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from services.bench.swarms import with_avoidance
from services.convert import guidance_params, perception_for, robot_specs, robot_velocity_vectors
from services.guidance import BatchPursuer, Pursuer
from services.guidance.batch import load_kernel
from services.sim.command import simulate
from sim_world.scenario import Scenario, load_scenario
from sim_world.world import World, load_step_kernel

SIZES = (100, 1000, 5000)
LOG_RUNS = 3
"""runs of `swarm-chase` with its log"""


@dataclass(frozen=True)
class SimBenchOptions:
    """scenarios: the scenario directory; seconds: wall time per measurement; quick: a
    smoke run (few ticks, small sizes)."""

    scenarios: Path
    seconds: float
    quick: bool


def scaled_swarm(base: Scenario, n: int) -> Scenario:
    """`base` (a `swarm:` scenario with bounds) with `n` robots at the same density: the
    arena and the obstacles' positions scaled by sqrt(n / count)."""
    data = base.model_dump(by_alias=True)
    block = data["swarm"][0] if isinstance(data["swarm"], list) else data["swarm"]
    k = math.sqrt(n / block["count"])
    block["count"] = n
    data["swarm"] = [block]
    data["robots"] = []
    data["bounds"] = [[k * c for c in corner] for corner in data["bounds"]]
    for o in data["obstacles"]:
        if o["kind"] == "circle":
            o["center"] = [k * c for c in o["center"]]
        else:
            cx = sum(p[0] for p in o["points"]) / len(o["points"])
            cy = sum(p[1] for p in o["points"]) / len(o["points"])
            o["points"] = [[p[0] + (k - 1) * cx, p[1] + (k - 1) * cy] for p in o["points"]]
    data["name"] = f"{base.name}-{n}"
    return Scenario.model_validate(data)


def swarm_rate(scenario: Scenario, seconds: float, budget: int) -> tuple[float, float, float]:
    """(robot-steps/s, guidance µs/robot, physics µs/robot) of the batch loop of `pursuit
    sim` over `seconds` of wall time (at most `budget` ticks)."""
    world = World(scenario)
    batch = BatchPursuer(robot_specs(world), guidance_params(scenario))
    n = world.n
    obstacles = world.obstacle_circles()
    self_index = np.arange(n)
    radii = world.robot_radii()
    steps = 0
    t_guidance = 0.0
    t0 = time.process_time()
    while time.process_time() - t0 < seconds and not world.done and steps < budget:
        goals = world.observed_goals()
        poses = world.robot_poses()
        others = np.column_stack([poses[:, :2], radii])
        g0 = time.process_time()
        velocity = robot_velocity_vectors(world)
        out = batch.step(
            world.time, poses, goals, obstacles, others, self_index, other_velocity=velocity
        )
        t_guidance += time.process_time() - g0
        world.step(out.v, out.w)
        steps += 1
    wall = time.process_time() - t0
    per = max(1, steps * n)
    return steps * n / wall, 1e6 * t_guidance / per, 1e6 * (wall - t_guidance) / per


_KERNEL_START = (
    "import time\n"
    "t0 = time.process_time()\n"
    "from services.guidance.batch import load_kernel\n"
    "load_kernel()\n"
    "print(time.process_time() - t0)\n"
)


def kernel_start_times() -> tuple[float, float]:
    """(compile, cached load) CPU seconds of the batch kernel in fresh processes: the first
    with an empty numba cache directory, the second with the cache the first one wrote."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        times = []
        for _ in range(2):
            out = subprocess.run(
                [sys.executable, "-c", _KERNEL_START],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            times.append(float(out.stdout.strip().splitlines()[-1]))
    return times[0], times[1]


class TimedSink:
    """A `TickSink` that passes every call on to `inner` and adds up the CPU time it takes
    (s): the log's own cost, apart from the run's, and less skewed by a loaded machine than
    wall time."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.seconds = 0.0

    def _call(self, name: str, *args: Any) -> None:
        t0 = time.process_time()
        getattr(self.inner, name)(*args)
        self.seconds += time.process_time() - t0

    def on_start(self, world: World) -> None:
        self._call("on_start", world)

    def on_observe(self, world: World, goals: Any, decisions: Any) -> None:
        self._call("on_observe", world, goals, decisions)

    def on_events(self, world: World, events: Any) -> None:
        self._call("on_events", world, events)

    def on_end(self, world: World, summary: dict[str, Any]) -> None:
        self._call("on_end", world, summary)


PROBE_ADDITIONS = 5_000_000


def machine_probe() -> float:
    """CPU s of a fixed pure-Python loop of `PROBE_ADDITIONS` additions: the machine's speed
    at that moment. A virtual machine's speed drifts, and every figure with it: on the
    project's 2-core machine this loop took from 0.55 s to 1.08 s within one hour, while the
    bench's throughputs fell to a third. The bench prints it at its start and its end."""
    t0 = time.process_time()
    total = 0
    for i in range(PROBE_ADDITIONS):
        total += i
    return time.process_time() - t0


def _probe_line(when: str) -> str:
    return (
        f"machine, {when}: a fixed Python loop of {PROBE_ADDITIONS:,} additions took "
        f"{machine_probe():.2f} s of CPU (the figures move with it)"
    )


def _timed(scenario: Scenario, **kw: Any) -> tuple[float, dict[str, Any]]:
    t0 = time.process_time()
    summary = simulate(scenario, trace_every=10**9, **kw).summary
    return time.process_time() - t0, summary


def bench(args: argparse.Namespace) -> int:
    options = SimBenchOptions(args.scenarios, args.seconds, args.quick)
    print(_probe_line("at the start"), flush=True)
    s2 = load_scenario(options.scenarios / "paper-s2.yaml")
    data = s2.model_dump(by_alias=True)
    data["robots"] = data["robots"][:1]
    one = Scenario.model_validate(data)
    wall, summary = _timed(one)
    one_rate = summary["ticks"] / wall
    print(
        f"paper-s2, 1 robot ({one.robots[0].law}): {summary['ticks']} ticks in {wall:.3f} s "
        f"= {one_rate:,.0f} ticks/s (target 50,000)"
    )

    load_kernel()  # its compilation or cache load is reported apart, at the end
    load_step_kernel()  # the world's, loaded before the swarms are timed
    big = load_scenario(options.scenarios / "swarm-1000.yaml")
    budget = 5 if options.quick else 10**9
    per_robot: dict[int, float] = {}
    for n in SIZES[:2] if options.quick else SIZES:
        scenario = scaled_swarm(big, n)
        rate, guidance, physics = swarm_rate(scenario, options.seconds, budget)
        base, _, _ = swarm_rate(with_avoidance(scenario, "static"), options.seconds, budget)
        per_robot[n] = 1.0 / rate
        print(
            f"{n} robots, {len(scenario.obstacles)} obstacles: {rate:,.0f} robot-steps/s "
            f"(guidance {guidance:.2f} µs, physics {physics:.2f} µs per robot; "
            f"x{rate / base:.2f} of the run with robots as fixed circles, {base:,.0f})"
            + (" (target 1,000,000)" if n == 1000 else "")
        )
    if 5000 in per_robot:
        print(
            f"per-robot cost, 5000 against 1000 robots: x{per_robot[5000] / per_robot[1000]:.2f} "
            "(target <= 1.3)"
        )

    chase = load_scenario(options.scenarios / "swarm-chase.yaml")
    if options.quick:
        data = chase.model_dump(by_alias=True)
        data["end"]["max_time"] = 2.0
        chase = Scenario.model_validate(data)
    wall, summary = _timed(chase)
    rate = summary["ticks"] / wall
    print(
        f"swarm-chase ({len(chase.robots)} robots) headless: {summary['ticks']} ticks in "
        f"{wall:.2f} s = {rate:,.0f} ticks/s (target 5,000; x{rate / one_rate:.3f} of one robot)"
    )
    batch_wall, batch_summary = _timed(chase, guidance="batch")
    batch_rate = batch_summary["ticks"] / batch_wall
    print(
        f"swarm-chase headless, --guidance batch: {batch_summary['ticks']} ticks in "
        f"{batch_wall:.2f} s = {batch_rate:,.0f} ticks/s (target 5,000; x{batch_rate / rate:.2f} "
        "of the scalar run)"
    )
    from services.sim.log_sink import SimLogSink

    rates = []
    for run in range(LOG_RUNS):
        with tempfile.TemporaryDirectory() as tmp:
            sink = TimedSink(SimLogSink(Path(tmp) / "chase.mcap", chase))
            try:
                logged, _ = _timed(chase, sink=sink)
            finally:
                sink.inner.close()
            count = sink.inner.writer.message_count
        rates.append(count / sink.seconds)
        print(
            f"swarm-chase with its log, run {run + 1} of {LOG_RUNS}: {logged:.2f} s against "
            f"{wall:.2f} s, {count} messages, {sink.seconds:.2f} s CPU of it writing the log: "
            f"{rates[-1]:,.0f} messages/s"
        )
    print(
        f"swarm-chase log: median {statistics.median(rates):,.0f} messages/s, best "
        f"{max(rates):,.0f} (target 150,000)"
    )

    world = World(big)
    specs = robot_specs(world)
    params = guidance_params(big)
    n = len(specs)
    scalar = [Pursuer(spec, params) for spec in specs]
    batch = BatchPursuer(specs, params)
    goals = world.observed_goals()
    perceptions = [perception_for(world, i, goals[i]) for i in range(n)]
    t0 = time.process_time()
    rounds = 0
    while time.process_time() - t0 < min(options.seconds, 1.0) or rounds == 0:
        for pursuer, p in zip(scalar, perceptions, strict=True):
            pursuer.step(p)
        rounds += 1
    per_scalar = (time.process_time() - t0) / (rounds * n)
    poses = world.robot_poses()
    others = np.column_stack([poses[:, :2], world.robot_radii()])
    obstacles = world.obstacle_circles()
    velocity = robot_velocity_vectors(world)
    t0 = time.process_time()
    rounds = 0
    while time.process_time() - t0 < min(options.seconds, 1.0) or rounds == 0:
        batch.step(world.time, poses, goals, obstacles, others, np.arange(n), None, None, velocity)
        rounds += 1
    per_batch = (time.process_time() - t0) / (rounds * n)
    print(
        f"guidance per robot: scalar Pursuer {1e6 * per_scalar:.2f} µs, "
        f"BatchPursuer {1e6 * per_batch:.2f} µs (x{per_scalar / per_batch:.1f})"
    )
    compiled, cached = kernel_start_times()
    print(
        f"batch kernel start-up, CPU: {compiled:.2f} s compiling (empty cache), "
        f"{cached:.2f} s loading it from the cache"
    )
    print(_probe_line("at the end"))
    return 0
