"""The world's run flags, declared once for `pursuit world` and `pursuit up`, and the frozen
options they turn into (`WorldOptions`); `world_argv` turns options back into the flags of a
world child process.
"""

from __future__ import annotations

import argparse
import math
import secrets
import time
from dataclasses import dataclass
from pathlib import Path

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.world.quarantine import PER_OBSERVATION, SLACK, WINDOW_S

REALTIME_COMMAND_TIMEOUT_S = 0.5
LOCKSTEP_COMMAND_TIMEOUT_S = 5.0
MODES = ("lockstep", "realtime")


def new_run_id() -> str:
    """A fresh run id: UTC date and time to the second, then 4 random hex digits (a key
    chunk, readable, and distinct for two worlds started in one second)."""
    return time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-" + secrets.token_hex(2)


@dataclass(frozen=True)
class WorldOptions:
    """What a world run was asked for. Times are wall seconds unless said otherwise."""

    scenario: Path
    mode: str = "lockstep"
    rate: float | None = None
    """realtime control rate, Hz of simulated time (None: 50)"""
    time_scale: float | None = None
    """realtime: simulated s per wall s (None: 1)"""
    command_timeout: float | None = None
    """None: the mode's default (`command_timeout_s`)"""
    wait_agents: float | None = None
    """longest wait at start for every robot's agent; None: until they come"""
    seed: int | None = None
    world: str = keys.DEFAULT_WORLD
    summary: Path | None = None
    run_id: str | None = None
    """None: a new one (`new_run_id`)"""
    flood_budget: float | None = None
    """commands a robot's key may carry per observation put to it before the robot is
    quarantined (services/world/quarantine.py); None: `PER_OBSERVATION`; 0: never"""

    @property
    def command_timeout_s(self) -> float:
        if self.command_timeout is not None:
            return self.command_timeout
        return LOCKSTEP_COMMAND_TIMEOUT_S if self.mode == "lockstep" else REALTIME_COMMAND_TIMEOUT_S


def add_world_flags(parser: argparse.ArgumentParser, *, wait_agents: float | None) -> None:
    """The flags of a world run; `wait_agents` is the command's default limit (None: wait
    until the agents come)."""
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="lockstep",
        help="lockstep: each tick waits for every live agent's command (deterministic); "
        "realtime: wall-clock ticks at rate x time-scale Hz, each round(1 / (rate dt)) physics "
        "steps, with the newest commands (default lockstep)",
    )
    parser.add_argument(
        "--rate", type=float, default=None, help="realtime: control rate, Hz of sim time (50)"
    )
    parser.add_argument(
        "--time-scale", type=float, default=None, help="realtime: sim seconds per wall second (1)"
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
    until = "until they come" if wait_agents is None else f"{wait_agents:g} s"
    parser.add_argument(
        "--wait-agents",
        type=float,
        default=wait_agents,
        metavar="S",
        help=f"wall s to wait at start for every robot's agent, then start with those there "
        f"(default: {until})",
    )
    parser.add_argument(
        "--flood-budget",
        type=float,
        default=None,
        metavar="N",
        help="commands a robot's cmd key may carry per observation put to it (plus "
        f"{SLACK} per {WINDOW_S:g} s) before the robot is quarantined: stopped, reported and "
        f"its key unheard for a while (default {PER_OBSERVATION:g}; 0: never)",
    )
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")
    parser.add_argument("--summary", type=Path, metavar="F.json", help="write the summary JSON")


def _positive(name: str, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"--{name} must be a positive number, not {value:g}")
    return value


def _at_least_zero(name: str, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise ConfigError(f"--{name} must be a number >= 0, not {value:g}")
    return value


def world_options(args: argparse.Namespace, *, run_id: str | None = None) -> WorldOptions:
    """The flags of `add_world_flags`, checked."""
    if args.wait_agents is not None and not (
        math.isfinite(args.wait_agents) and args.wait_agents >= 0
    ):
        raise ConfigError(f"--wait-agents must be >= 0 s, not {args.wait_agents:g}")
    if run_id is not None:
        keys.check_chunk(run_id, "run id")
    return WorldOptions(
        scenario=args.scenario,
        mode=args.mode,
        rate=_positive("rate", args.rate),
        time_scale=_positive("time-scale", args.time_scale),
        command_timeout=_positive("command-timeout", args.command_timeout),
        wait_agents=args.wait_agents,
        seed=args.seed,
        world=keys.check_chunk(args.world, "world name"),
        summary=args.summary,
        run_id=run_id,
        flood_budget=_at_least_zero("flood-budget", args.flood_budget),
    )


def world_argv(options: WorldOptions) -> list[str]:
    """The `pursuit world` arguments that ask for `options`."""
    argv = [str(options.scenario), "--mode", options.mode, "--world", options.world]
    for flag, value in (
        ("--rate", options.rate),
        ("--time-scale", options.time_scale),
        ("--command-timeout", options.command_timeout),
        ("--wait-agents", options.wait_agents),
        ("--seed", options.seed),
        ("--summary", options.summary),
        ("--run-id", options.run_id),
        ("--flood-budget", options.flood_budget),
    ):
        if value is not None:
            argv += [flag, str(value)]
    return argv
