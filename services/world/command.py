"""`pursuit world SCENARIO`: the physics world as a zenoh process (docs/INTERFACES.md §1, §2).

It opens a router session (listening on tcp/127.0.0.1:7447 unless told otherwise), publishes
the map, the state and one observation per robot each tick, takes the agents' commands, and
ends on the scenario's end condition with an `end` Event and the summary (docs/INTERFACES.md §4).
The loop and its timing rules are in services/world/runner.py; the run flags it shares with
`pursuit up` in services/world/options.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.codec import MAX_PAYLOAD_BYTES, MAX_ROBOTS, encode
from pursuit_msgs.errors import ConfigError
from services.convert import guidance_params, map_from, world_state_payload
from services.runtime.acl_log import DenialWatch, behind_access_control, has_access_control
from services.runtime.output_file import check_writable
from services.runtime.report import run_report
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
from services.world.options import WorldOptions, add_world_flags, new_run_id, world_options
from services.world.quarantine import PER_OBSERVATION
from services.world.runner import RunOptions, WorldRunner
from sim_world.scenario import load_scenario
from sim_world.world import World


@dataclass(frozen=True)
class WorldCommand:
    """`pursuit world`'s flags, checked."""

    run: WorldOptions
    expect_roles: tuple[str, ...] = ()
    duration: float | None = None
    """wall s of stepping after which the run ends (None: the scenario's end only)"""
    quiet: bool = False
    access_log: bool = True
    """count the router's access-control refusals (services/runtime/acl_log.py)"""
    zenoh: ZenohOptions = field(default_factory=lambda: ZenohOptions(mode="router"))


def configure(parser: argparse.ArgumentParser) -> None:
    add_world_flags(parser, wait_agents=None)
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
    parser.add_argument(
        "--run-id",
        metavar="ID",
        help="this run's id in the map and the world's token (default: date, time, random)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress or table")
    parser.add_argument(
        "--no-access-log",
        action="store_true",
        help="with access control in the zenoh config: do not count its refusals (counting "
        "costs one zenoh log line per message routed; docs/ROBUSTNESS.md)",
    )
    add_zenoh_arguments(parser, listens=True)


def command_from(args: argparse.Namespace) -> WorldCommand:
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise ConfigError(f"--duration must be a positive number, not {args.duration:g}")
    return WorldCommand(
        run=world_options(args, run_id=args.run_id or new_run_id()),
        expect_roles=tuple(keys.check_chunk(role, "role") for role in args.expect),
        duration=args.duration,
        quiet=args.quiet,
        access_log=not args.no_access_log,
        zenoh=options_from_args(args, mode="router"),
    )


def run_options(command: WorldCommand) -> RunOptions:
    opts = command.run
    return RunOptions(
        mode=opts.mode,
        rate=opts.rate or 50.0,
        time_scale=opts.time_scale or 1.0,
        command_timeout=opts.command_timeout_s,
        wait_agents=opts.wait_agents,
        expect_roles=command.expect_roles,
        duration=command.duration,
        progress=not command.quiet,
        flood_budget=PER_OBSERVATION if opts.flood_budget is None else opts.flood_budget,
    )


def run(args: argparse.Namespace) -> int:
    return serve(command_from(args))


def serve(command: WorldCommand) -> int:
    """Run the world of `command` to its end; the exit status."""
    opts = command.run
    if opts.summary is not None:
        check_writable(opts.summary)  # now, not at the run's end
    run_id = opts.run_id or new_run_id()
    options = run_options(command)
    scenario = load_scenario(opts.scenario, seed=opts.seed)
    world = World(scenario, seed=opts.seed)
    gate = CommandGate(robot_ids=list(world.robot_ids), command_timeout=options.command_timeout)
    world_map = map_from(world, opts.world, guidance_params(scenario))
    map_payload = encode(world_map.model_copy(update={"run_id": run_id}))
    check_fits(map_payload, world_state_payload(world))
    started = time.perf_counter()
    config = build_config(command.zenoh)
    with ExitStack() as stack:
        stop = stack.enter_context(stop_on_signals())
        # A router with access control: count what it refuses (zenoh only logs it).
        watch = command.access_log and has_access_control(config)
        denials = stack.enter_context(DenialWatch()) if watch else None
        session = stack.enter_context(open_session(config))
        link = stack.enter_context(
            WorldLink(
                session,
                opts.world,
                world.robot_ids,
                drop_stale_observations=options.mode == "realtime",
                run_id=run_id,
                beacons=behind_access_control(config),
            )
        )
        runner = WorldRunner(world, link, gate, options, map_payload, denials=denials)
        if not command.quiet:
            print(
                f"pursuit world: {scenario.name}, {len(world.robot_ids)} robots, "
                f"{options.mode}, run {run_id}; zenoh {session.zid()}",
                file=sys.stderr,
                flush=True,
            )
        reason = runner.run(stop)
        runner.event("end", None, reason)
        time.sleep(0.2)  # let the end Event leave before the session closes
    summary: dict[str, Any] = world.summary(wall_time=time.perf_counter() - started)
    summary["run_id"] = run_id
    summary["end"] = reason
    summary["final_poses"] = dict(zip(world.robot_ids, world.robot_poses().tolist(), strict=True))
    summary["network"] = runner.network_summary()
    if opts.summary is not None:
        opts.summary.parent.mkdir(parents=True, exist_ok=True)
        opts.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if not command.quiet:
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
    """The end of the run on stdout (services/runtime/report.py)."""
    print("\n".join(run_report(summary)), flush=True)
