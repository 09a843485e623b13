"""`pursuit up SCENARIO`: the world, every agent and the recorder as separate processes.

Start order: the world (it is the router; it waits for the others), the recorder when `--record`
is given, then one agent process per robot (or agent hosts of `--agents-per-process` robots).
The world starts stepping once every agent (and the recorder) holds its liveliness token. When
the world ends, the agents are stopped, then the recorder (SIGINT, so it finalizes its file).
The exit status is the world's.

Every child runs in its own process group and dies with the launcher (services/runtime/children.py).
Ctrl-C or SIGTERM stops the world first (it still writes its summary), then the others. A child
that fails while the world runs (exits on its own with an error: a crash, a bad argument)
stops everything: exit status 1. A child killed by a signal from outside is reported and the
run goes on: the world's watchdog stops that agent's robots. `--port 0` picks a free port, so
several runs can share a machine.

`--view` also starts a viewer (`pursuit view`: a web page and a Foxglove server of the run,
services/view/) and prints both addresses; it is stopped with the others at the end.

`--secure` gives every process its own zenoh login and the world's router an access control
list (services/launch/secure.py), from files made in a temporary folder that is removed at the end;
`--tls` adds TLS links with a throw-away CA.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import signal
import sys
import time
from pathlib import Path

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.launch.secure import Profile, principals_for, temporary_profile
from services.runtime.children import Child, Children, pursuit_argv
from services.runtime.signals import StopFlag, stop_on_signals
from services.runtime.zenoh_config import DEFAULT_ENDPOINT, free_tcp_port, loopback_endpoint
from services.view.options import add_view_arguments, address_from_args, view_argv
from sim_world.scenario import load_scenario

POLL_S = 0.05
RECORDER_GRACE = 15.0
"""wall s the recorder gets to finish its file"""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument(
        "--agents-per-process",
        type=int,
        default=1,
        metavar="K",
        help="robots per agent process (K > 1: agent hosts)",
    )
    parser.add_argument("--record", type=Path, metavar="F.mcap", help="record the run")
    parser.add_argument("--summary", type=Path, metavar="F.json", help="write the summary")
    parser.add_argument("--rate", type=float, help="realtime control rate, Hz of sim time")
    parser.add_argument("--time-scale", type=float, help="realtime: sim s per wall s")
    parser.add_argument("--command-timeout", type=float, metavar="S")
    parser.add_argument(
        "--wait-agents",
        type=float,
        default=60.0,
        metavar="S",
        help="wall s the world waits for every agent to be up",
    )
    parser.add_argument("--seed", type=int, help="override the scenario's seed")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")
    parser.add_argument(
        "--port",
        type=int,
        default=int(DEFAULT_ENDPOINT.rsplit(":", 1)[1]),
        help="the world's port on 127.0.0.1 (0: a free one)",
    )
    parser.add_argument("--quiet", action="store_true", help="children quiet but the world")
    parser.add_argument(
        "--secure",
        action="store_true",
        help="per-run logins and access control for every process (services/launch/secure.py)",
    )
    parser.add_argument("--tls", action="store_true", help="with --secure: TLS links too")
    parser.add_argument(
        "--view", action="store_true", help="watch the run live: a web page and Foxglove server"
    )
    add_view_arguments(parser)


def _world_argv(args: argparse.Namespace, endpoint: str, recorder: bool) -> list[str]:
    argv = [
        "world", str(args.scenario), "--mode", args.mode, "--listen", endpoint,
        "--world", args.world, "--wait-agents", str(args.wait_agents),
    ]  # fmt: skip
    for flag, value in (
        ("--rate", args.rate),
        ("--time-scale", args.time_scale),
        ("--command-timeout", args.command_timeout),
        ("--seed", args.seed),
        ("--summary", args.summary),
    ):
        if value is not None:
            argv += [flag, str(value)]
    if recorder:
        argv += ["--expect", "recorder"]
    return pursuit_argv(*argv)


def _agent_argvs(args: argparse.Namespace, robot_ids: list[str], endpoint: str) -> list[list[str]]:
    common = ["--connect", endpoint, "--world", args.world]
    if args.quiet:
        common.append("--quiet")
    k = args.agents_per_process
    if k == 1:
        return [pursuit_argv("agent", "--robot", rid, *common) for rid in robot_ids]
    groups = [robot_ids[i : i + k] for i in range(0, len(robot_ids), k)]
    return [pursuit_argv("agents", "--robots", ",".join(g), *common) for g in groups]


def _login(profile: Profile | None, user: str) -> list[str]:
    """`--zenoh-config` of `user` in the secure profile, if there is one."""
    return [] if profile is None else ["--zenoh-config", str(profile.configs[user])]


def run(args: argparse.Namespace) -> int:
    if args.agents_per_process < 1:
        raise ConfigError("--agents-per-process must be at least 1")
    if args.tls and not args.secure:
        raise ConfigError("--tls goes with --secure")
    if args.view and args.secure:
        raise ConfigError("--view does not go with --secure (the viewer has no login of its own)")
    view = address_from_args(args, resolve_zero=True) if args.view else None
    keys.check_chunk(args.world, "world name")
    scenario = load_scenario(args.scenario, seed=args.seed)
    robot_ids = [r.id for r in scenario.robots]
    endpoint = loopback_endpoint(args.port or free_tcp_port())
    record = (
        args.record is not None
        and importlib.util.find_spec("services.transport.recorder") is not None
    )
    if args.record is not None and not record:
        print("pursuit up: no recorder module in this install; not recording", file=sys.stderr)
    principals = principals_for(robot_ids, args.agents_per_process) if args.secure else []
    with contextlib.ExitStack() as stack:
        stop = stack.enter_context(stop_on_signals())
        # Entered before the children, so its folder goes only once they are all stopped.
        profile = None
        if args.secure:
            profile = stack.enter_context(temporary_profile(args.world, principals, tls=args.tls))
            endpoint = profile.endpoint("127.0.0.1", int(endpoint.rsplit(":", 1)[1]))
        children = stack.enter_context(Children(grace=5.0))
        world_argv = _world_argv(args, endpoint, record) + _login(profile, "world")
        world = children.start("world", world_argv, stop_signal=signal.SIGINT)
        others: list[Child] = []
        if record:
            argv = pursuit_argv("record", "--out", str(args.record), "--connect", endpoint,
                                "--world", args.world, *_login(profile, "recorder"))  # fmt: skip
            others.append(children.start("recorder", argv, stop_signal=signal.SIGINT))
        if view is not None:
            argv = view_argv(view, world=args.world, connect=endpoint, quiet=args.quiet)
            others.append(children.start("viewer", argv, stop_signal=signal.SIGINT))
            print(
                f"pursuit up: watch the run at {view.page_url} (Foxglove: {view.foxglove_url})",
                file=sys.stderr,
                flush=True,
            )
        agent_argvs = _agent_argvs(args, robot_ids, endpoint)
        logins = [
            _login(profile, p.user) + (["--id", p.host] if p.host else [])
            for p in principals
            if p.role == "agent"
        ] or [[]] * len(agent_argvs)
        for i, (argv, login) in enumerate(zip(agent_argvs, logins, strict=True)):
            others.append(children.start(f"agent-{i}", argv + login))
        print(
            f"pursuit up: world on {endpoint}, {len(agent_argvs)} agent processes"
            f" for {len(robot_ids)} robots{', recorder' if record else ''}"
            f"{', viewer' if view else ''}",
            file=sys.stderr,
            flush=True,
        )
        status = _supervise(world, others, stop)
        agents = [c for c in others if c.name not in ("recorder", "viewer")]
        children.stop(agents)
        children.stop([world], grace=10.0)
        children.stop([c for c in others if c.name == "recorder"], grace=RECORDER_GRACE)
        children.stop([c for c in others if c.name == "viewer"])
    if args.summary is not None and status == 0:
        print(f"pursuit up: summary in {args.summary}", file=sys.stderr)
    return status


def _supervise(world: Child, others: list[Child], stop: StopFlag) -> int:
    """Wait for the world to end; stop it early on a signal or a failed child."""
    reported: set[int] = set()
    while True:
        code = world.poll()
        if code is not None:
            return code
        if stop:
            world.signal_group(signal.SIGINT)
            _wait(world, 10.0)
            return 128 + (stop.signal or signal.SIGINT)
        for child in others:
            code = child.poll()
            if code is None or code == 0 or child.pid in reported:
                continue
            if _failed(code):
                print(
                    f"pursuit up: {child.name} (pid {child.pid}) failed with status {code};"
                    " stopping everything",
                    file=sys.stderr,
                )
                world.signal_group(signal.SIGINT)
                _wait(world, 10.0)
                return 1
            # Killed from outside: the world's watchdog stops its robots; the run goes on.
            print(f"pursuit up: {child.name} (pid {child.pid}) ended by a signal ({code})",
                  file=sys.stderr)  # fmt: skip
            reported.add(child.pid)
        time.sleep(POLL_S)


def _failed(code: int) -> bool:
    """A child's own error exit (an exception, a bad argument), not a signal's doing."""
    return 0 < code < 128


def _wait(child: Child, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while child.poll() is None and time.monotonic() < deadline:
        time.sleep(POLL_S)
