"""`pursuit agent --robot ID`: one pursuer as its own process (docs/INTERFACES.md §1, §4).

It asks the world for the Map (retrying until a world answers), keeps only the newest
observation of its robot (taken from zenoh's ring channel, `NewestSample`), runs guidance on
it (the scalar `Pursuer`, or a `BatchPursuer` row when the run has `BATCH_FROM` robots or
more: the engine `pursuit sim` runs, so a lockstep run reproduces the headless one) and puts
the VelocityCommand answering that tick, and an AgentStatus every `--status-period` sim
seconds (at once when the mode or the detour side changes). It holds the liveliness token
`alive/agent/{ID}`, declared once it is subscribed, so the world waits for it only when it can
answer.

Where the robot's spec comes from: `--scenario FILE` if given (the robot of that id in it),
else the world's Map (which lists every robot as the world runs it); `--law` and `--alpha`
override either. A robot that is in neither is an error (exit 2).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.agent.core import (
    AgentIO,
    Rejections,
    add_agent_arguments,
    fetch_map,
    resolve_specs,
    run_option,
    scenario_option,
    status_period,
)
from services.agent.host import HostDecider
from services.guidance import GuidanceError
from services.guidance.engine import uses_batch
from services.guidance.laws import check_deviation
from services.runtime.interpreter import settle
from services.runtime.mailbox import NewestSample
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session
from services.runtime.zenoh_config import options_from_args as zenoh_options

EXIT_REFUSED = 2
"""the world refused this agent: its robot has another one"""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", required=True, help="robot id")
    parser.add_argument("--law", choices=("vpgl", "dpgl", "pn"), help="override the law")
    parser.add_argument("--alpha", type=float, help="override the DPGL deviation, rad")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")
    parser.add_argument("--scenario", type=Path, help="take the robot's spec from this file")
    add_agent_arguments(parser)


@dataclass(frozen=True)
class AgentOptions:
    """`pursuit agent`, its flags checked."""

    robot: str
    world: str
    law: str | None
    alpha: float | None
    """rad"""
    scenario: Path | None
    guidance: str
    """'auto' | 'scalar' | 'batch' (`uses_batch` of the run's robot count)"""
    status_period: float
    """sim s"""
    quiet: bool
    zenoh: ZenohOptions
    run: str | None = None
    """steer only this world run (None: follow the runs of the world found)"""


def options_from(args: argparse.Namespace) -> AgentOptions:
    return AgentOptions(
        robot=keys.check_chunk(args.robot, "robot id"),
        world=keys.check_chunk(args.world, "world name"),
        law=args.law,
        # checked now, not once a world answers
        alpha=None if args.alpha is None else check_deviation(args.alpha),
        scenario=scenario_option(args.scenario),
        guidance=args.guidance,
        status_period=status_period(args.status_period),
        quiet=args.quiet,
        zenoh=zenoh_options(args, mode="client"),
        run=run_option(args.run),
    )


def run(args: argparse.Namespace) -> int:
    return serve(options_from(args))


def serve(options: AgentOptions) -> int:
    """Steer `options.robot` until stopped; the exit status."""
    robot, world, period = options.robot, options.world, options.status_period
    log = Rejections(f"pursuit agent {robot}", quiet=options.quiet)
    with stop_on_signals() as stop, open_session(build_config(options.zenoh)) as session:
        slot = NewestSample(session, keys.obs_key(world, robot), stop)
        try:
            world_map = fetch_map(session, world, stop, log, run_id=options.run)
            if world_map is None:
                return exit_status(stop)
            (spec,), params = resolve_specs(
                world_map, [robot], options.scenario, law=options.law, alpha=options.alpha
            )
            batch = uses_batch(options.guidance, len(world_map.robots))
            decider = HostDecider([spec], params, batch=batch)
            with AgentIO(
                session,
                world,
                [spec],
                host=None,
                status_period=period,
                run_id=world_map.run_id,
                pinned=options.run is not None,
                wake=slot.wake,
            ) as io:
                log.say(
                    f"steering {spec.id} ({spec.law}, alpha {spec.alpha:+.4f} rad, "
                    f"{'batch' if batch else 'scalar'} guidance) in run "
                    f"{world_map.run_id or 'unnamed'}"
                )
                settle()
                while not stop:
                    io.housekeeping(log)
                    if io.finished:
                        break
                    sample = slot.take()  # None: news for housekeeping, or a stop
                    if sample is None:
                        continue
                    obs = io.accept(sample, log)
                    if obs is None:
                        continue
                    if io.is_repeat(obs.robot.id, obs.tick):
                        io.repeat(spec.id)
                        io.send_commands()
                        continue
                    if io.restarted():
                        # The new run may be another scenario: its map says what to steer.
                        new_map = fetch_map(session, world, stop, log, run_id=io.run_id)
                        if new_map is None:
                            break
                        try:
                            (spec,), params = resolve_specs(
                                new_map,
                                [robot],
                                options.scenario,
                                law=options.law,
                                alpha=options.alpha,
                            )
                        except ConfigError as exc:
                            log.say(f"run {io.run_id}: {exc}; stopping")
                            break
                        batch = uses_batch(options.guidance, len(new_map.robots))
                        decider = HostDecider([spec], params, batch=batch)
                        log.say(
                            f"guidance reset for run {io.run_id}: steering {spec.id} "
                            f"({spec.law}, alpha {spec.alpha:+.4f} rad)"
                        )
                    try:
                        decider.decide([obs], io, log)
                        io.send_commands()
                        io.send_statuses()
                    except GuidanceError as exc:  # finite but unusable (e.g. bad shapes)
                        io.reject(log, spec.id, "unusable", str(exc))
            refused = spec.id in io.refused
        finally:
            slot.close()
    log.say("stopped")
    if log.counts or slot.ring_full or not options.quiet:
        print(log.summary(slot.overwritten, slot.ring_full), file=sys.stderr)
    return EXIT_REFUSED if refused else exit_status(stop)
