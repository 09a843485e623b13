"""`pursuit world SCENARIO`: the physics world as a zenoh process (docs/INTERFACES.md §1, §2).

It opens a router session (listening on tcp/127.0.0.1:7447 unless told otherwise), publishes
the map, the state and one observation per robot each tick, takes the agents' commands, and
ends on the scenario's end condition with an `end` Event and the summary (docs/INTERFACES.md §4).
The loop and its timing rules are in services/world/runner.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.codec import encode
from pursuit_msgs.errors import ConfigError
from services.convert import guidance_params, map_from
from services.runtime.report import robot_table
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import add_zenoh_arguments, config_from_args, open_session
from services.world.command_gate import CommandGate
from services.world.link import WorldLink
from services.world.runner import RunOptions, WorldRunner
from sim_world.scenario import load_scenario
from sim_world.world import World

REALTIME_COMMAND_TIMEOUT_S = 0.5
LOCKSTEP_COMMAND_TIMEOUT_S = 5.0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument(
        "--mode",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="lockstep: each tick waits for every live agent's command (deterministic); "
        "realtime: wall-clock ticks at rate x time-scale Hz, each round(1 / (rate dt)) physics "
        "steps, with the newest commands (default lockstep)",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=50.0,
        help="realtime: control rate, Hz of sim time (default 50)",
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        help="realtime: sim seconds per wall second (default 1)",
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=None,
        metavar="S",
        help="wall s: a robot whose newest command is older stops (realtime, default "
        f"{REALTIME_COMMAND_TIMEOUT_S}); lockstep: the longest wait for a live agent's answer "
        f"to a tick (default {LOCKSTEP_COMMAND_TIMEOUT_S}: a loaded machine must not break "
        "determinism; a killed agent is seen lost at once through its liveliness token)",
    )
    parser.add_argument(
        "--wait-agents",
        type=float,
        default=10.0,
        metavar="S",
        help="wall s to wait at start for every robot's agent",
    )
    parser.add_argument(
        "--expect",
        action="append",
        default=[],
        metavar="ROLE",
        help="also wait at start for a process of this role (e.g. recorder)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="end after S wall seconds of stepping (benchmarks, demos)",
    )
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument("--summary", type=Path, help="write the summary JSON here")
    parser.add_argument("--quiet", action="store_true", help="no progress or table")
    add_zenoh_arguments(parser, listens=True)


def options_from(args: argparse.Namespace) -> RunOptions:
    if args.command_timeout is None:
        lockstep = args.mode == "lockstep"
        args.command_timeout = (
            LOCKSTEP_COMMAND_TIMEOUT_S if lockstep else REALTIME_COMMAND_TIMEOUT_S
        )
    for name in ("rate", "time_scale", "command_timeout", "duration"):
        value = getattr(args, name)
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ConfigError(f"--{name.replace('_', '-')} must be a positive number, not {value}")
    if not (np.isfinite(args.wait_agents) and args.wait_agents >= 0):
        raise ConfigError(f"--wait-agents must be >= 0, not {args.wait_agents}")
    for role in args.expect:
        keys.check_chunk(role, "role")
    return RunOptions(
        mode=args.mode,
        rate=args.rate,
        time_scale=args.time_scale,
        command_timeout=args.command_timeout,
        wait_agents=args.wait_agents,
        expect_roles=tuple(args.expect),
        duration=args.duration,
        progress=not args.quiet,
    )


def run(args: argparse.Namespace) -> int:
    options = options_from(args)
    keys.check_chunk(args.world, "world name")
    scenario = load_scenario(args.scenario, seed=args.seed)
    world = World(scenario, seed=args.seed)
    specs = world.specs
    gate = CommandGate(
        robot_ids=list(world.robot_ids),
        speed=np.array([s.speed for s in specs], dtype=float),
        max_turn_rate=np.array([s.max_turn_rate for s in specs], dtype=float),
        command_timeout=options.command_timeout,
    )
    map_payload = encode(map_from(world, args.world, guidance_params(scenario)))
    started = time.perf_counter()
    config = config_from_args(args, mode="router")
    with stop_on_signals() as stop, open_session(config) as session:
        capacity = max(1024, 64 * len(world.robot_ids))
        with WorldLink(
            session,
            args.world,
            world.robot_ids,
            inbox_capacity=capacity,
            drop_stale_observations=options.mode == "realtime",
        ) as link:
            runner = WorldRunner(world, link, gate, options, map_payload)
            if not args.quiet:
                print(
                    f"pursuit world: {scenario.name}, {len(world.robot_ids)} robots, "
                    f"{options.mode}; zenoh {session.zid()}",
                    file=sys.stderr,
                    flush=True,
                )
            reason = runner.run(stop)
            runner.event("end", None, reason)
            time.sleep(0.2)  # let the end Event leave before the session closes
    summary: dict[str, Any] = world.summary(wall_time=time.perf_counter() - started)
    summary["end"] = reason
    summary["final_poses"] = dict(zip(world.robot_ids, world.robot_poses().tolist(), strict=True))
    summary["network"] = runner.network_summary()
    if args.summary is not None:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if not args.quiet:
        print_summary(summary)
    return exit_status(stop)


def print_summary(summary: dict[str, Any]) -> None:
    """The summary as a short table on stdout."""
    ct = summary["capture_time"]
    print(
        f"{summary['scenario']}: {summary['end']}; captured by "
        f"{', '.join(summary['captured_by']) or 'nobody'}"
        f"{'' if ct is None else f' at {ct:.2f} s'}; {summary['ticks']} ticks, "
        f"wall {summary['wall_time']:.2f} s"
    )
    print("\n".join(robot_table(summary)))
    net = summary["network"]
    latency = net["loop_latency_ms"]
    print(
        f"  network: {net['commands_accepted']} commands taken, rejected "
        f"{net['commands_rejected'] or 'none'}; agents lost {net['agents_lost'] or 'none'}; "
        f"obs->cmd p50 {latency['p50']} ms, p99 {latency['p99']} ms"
    )
