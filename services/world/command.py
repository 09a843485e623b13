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
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.codec import MAX_PAYLOAD_BYTES, MAX_ROBOTS, encode
from pursuit_msgs.errors import ConfigError
from services.convert import guidance_params, map_from, world_state_payload
from services.runtime.acl_log import DenialWatch, has_access_control
from services.runtime.report import robot_table
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import (
    ZenohOptions,
    add_zenoh_arguments,
    build_config,
    open_session,
    options_from_args,
)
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
    parser.add_argument(
        "--no-access-log",
        action="store_true",
        help="with access control in the zenoh config: do not count its refusals (counting "
        "costs one zenoh log line per message routed; docs/ROBUSTNESS.md)",
    )
    add_zenoh_arguments(parser, listens=True)


@dataclass(frozen=True)
class WorldOptions:
    """What `pursuit world` was asked to do, checked."""

    scenario: Path
    world: str
    seed: int | None
    summary: Path | None
    quiet: bool
    access_log: bool
    """count the router's access-control refusals (services/runtime/acl_log.py)"""
    run: RunOptions
    zenoh: ZenohOptions


def options_from(args: argparse.Namespace) -> WorldOptions:
    timeout = args.command_timeout
    if timeout is None:
        lockstep = args.mode == "lockstep"
        timeout = LOCKSTEP_COMMAND_TIMEOUT_S if lockstep else REALTIME_COMMAND_TIMEOUT_S
    for name, value in (
        ("rate", args.rate),
        ("time-scale", args.time_scale),
        ("command-timeout", timeout),
        ("duration", args.duration),
    ):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ConfigError(f"--{name} must be a positive number, not {value}")
    if not (np.isfinite(args.wait_agents) and args.wait_agents >= 0):
        raise ConfigError(f"--wait-agents must be >= 0, not {args.wait_agents}")
    for role in args.expect:
        keys.check_chunk(role, "role")
    keys.check_chunk(args.world, "world name")
    run = RunOptions(
        mode=args.mode,
        rate=args.rate,
        time_scale=args.time_scale,
        command_timeout=timeout,
        wait_agents=args.wait_agents,
        expect_roles=tuple(args.expect),
        duration=args.duration,
        progress=not args.quiet,
    )
    return WorldOptions(
        scenario=args.scenario,
        world=args.world,
        seed=args.seed,
        summary=args.summary,
        quiet=args.quiet,
        access_log=not args.no_access_log,
        run=run,
        zenoh=options_from_args(args, mode="router"),
    )


def run(args: argparse.Namespace) -> int:
    return serve(options_from(args))


def serve(opts: WorldOptions) -> int:
    """Run the world of `opts` to its end; the exit status."""
    options = opts.run
    scenario = load_scenario(opts.scenario, seed=opts.seed)
    world = World(scenario, seed=opts.seed)
    gate = CommandGate(robot_ids=list(world.robot_ids), command_timeout=options.command_timeout)
    map_payload = encode(map_from(world, opts.world, guidance_params(scenario)))
    check_fits(map_payload, world_state_payload(world))
    started = time.perf_counter()
    config = build_config(opts.zenoh)
    with ExitStack() as stack:
        stop = stack.enter_context(stop_on_signals())
        # A router with access control: count what it refuses (zenoh only logs it).
        watch = opts.access_log and has_access_control(config)
        denials = stack.enter_context(DenialWatch()) if watch else None
        session = stack.enter_context(open_session(config))
        link = stack.enter_context(
            WorldLink(
                session,
                opts.world,
                world.robot_ids,
                drop_stale_observations=options.mode == "realtime",
            )
        )
        runner = WorldRunner(world, link, gate, options, map_payload, denials=denials)
        if not opts.quiet:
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
    if opts.summary is not None:
        opts.summary.parent.mkdir(parents=True, exist_ok=True)
        opts.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if not opts.quiet:
        print_summary(summary)
    return exit_status(stop)


def check_fits(map_payload: bytes, state_payload: bytes) -> None:
    """A world whose map or state would not fit the protocol's byte limit is refused at start
    (the state is checked at half the limit: its floats grow longer than at tick 0)."""
    for what, payload, limit in (
        ("map", map_payload, MAX_PAYLOAD_BYTES),
        ("state", state_payload, MAX_PAYLOAD_BYTES // 2),
    ):
        if len(payload) > limit:
            raise ConfigError(
                f"the scenario's {what} is {len(payload)} bytes, over the {limit} the protocol "
                f"allows (worlds of up to {MAX_ROBOTS} robots fit)"
            )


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
