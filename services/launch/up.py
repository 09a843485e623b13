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
several runs can share a machine; a port that is taken is refused at once, before any child
starts. The run gets a fresh run id, passed to the world (`--run-id`) and to every agent
(`--run`): the agents steer that run only, never another world that answers on the port.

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
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pursuit_msgs.errors import ConfigError
from services.launch.secure import Profile, principals_for, temporary_profile
from services.runtime.children import Child, Children, pursuit_argv
from services.runtime.output_file import check_writable
from services.runtime.signals import StopFlag, stop_on_signals
from services.runtime.zenoh_config import DEFAULT_ENDPOINT, free_tcp_port, loopback_endpoint
from services.view.options import ViewAddress, add_view_arguments, address_from_args, view_argv
from services.world.options import (
    WorldOptions,
    add_world_flags,
    new_run_id,
    world_argv,
    world_options,
)
from sim_world.scenario import load_scenario

DEFAULT_PORT = int(DEFAULT_ENDPOINT.rsplit(":", 1)[1])
POLL_S = 0.05
RECORDER_GRACE = 15.0
"""wall s the recorder gets to finish its file"""


WAIT_AGENTS_S = 60.0
"""wall s the world waits for the agents `up` starts: they come within seconds, or failed"""


@dataclass(frozen=True)
class UpOptions:
    """`pursuit up`'s flags, checked."""

    run: WorldOptions
    agents_per_process: int = 1
    record: Path | None = None
    port: int = DEFAULT_PORT
    """0: a free one"""
    quiet: bool = False
    secure: bool = False
    tls: bool = False
    view: ViewAddress | None = None
    """where the viewer serves, when `--view` asks for one"""


def configure(parser: argparse.ArgumentParser) -> None:
    add_world_flags(parser, wait_agents=WAIT_AGENTS_S)
    parser.add_argument(
        "--agents-per-process",
        type=int,
        default=1,
        metavar="K",
        help="robots per agent process (K > 1: agent hosts)",
    )
    parser.add_argument("--record", type=Path, metavar="F.mcap", help="record the run")
    parser.add_argument(
        "--port",
        type=int,
        default=DEFAULT_PORT,
        help=f"the world's port on 127.0.0.1 (default {DEFAULT_PORT}; 0: a free one)",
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


def options_from(args: argparse.Namespace) -> UpOptions:
    if args.agents_per_process < 1:
        raise ConfigError("--agents-per-process must be at least 1")
    if args.tls and not args.secure:
        raise ConfigError("--tls goes with --secure")
    if args.view and args.secure:
        raise ConfigError("--view does not go with --secure (the viewer has no login of its own)")
    if not 0 <= args.port < 65536:
        raise ConfigError(f"--port must be 0-65535, not {args.port}")
    return UpOptions(
        run=world_options(args, run_id=new_run_id()),
        agents_per_process=args.agents_per_process,
        record=args.record,
        port=args.port,
        quiet=args.quiet,
        secure=args.secure,
        tls=args.tls,
        view=address_from_args(args, resolve_zero=True) if args.view else None,
    )


def check_port_free(port: int) -> None:
    """ConfigError when something listens on 127.0.0.1:`port` already."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            raise ConfigError(
                f"port {port} on 127.0.0.1 is taken (another world or router?): stop it, or "
                "pass --port N for another port (--port 0: a free one)"
            ) from None


def _world_argv(opts: UpOptions, endpoint: str, recorder: bool) -> list[str]:
    argv = ["world", *world_argv(opts.run), "--listen", endpoint]
    if recorder:
        argv += ["--expect", "recorder"]
    return pursuit_argv(*argv)


def _agent_argvs(opts: UpOptions, robot_ids: list[str], endpoint: str) -> list[list[str]]:
    common = ["--connect", endpoint, "--world", opts.run.world, "--run", str(opts.run.run_id)]
    if opts.quiet:
        common.append("--quiet")
    k = opts.agents_per_process
    if k == 1:
        return [pursuit_argv("agent", "--robot", rid, *common) for rid in robot_ids]
    groups = [robot_ids[i : i + k] for i in range(0, len(robot_ids), k)]
    return [pursuit_argv("agents", "--robots", ",".join(g), *common) for g in groups]


def _login(profile: Profile | None, user: str) -> list[str]:
    """`--zenoh-config` of `user` in the secure profile, if there is one."""
    return [] if profile is None else ["--zenoh-config", str(profile.configs[user])]


def run(args: argparse.Namespace) -> int:
    return launch(options_from(args))


def launch(opts: UpOptions) -> int:
    scenario = load_scenario(opts.run.scenario, seed=opts.run.seed)
    robot_ids = [r.id for r in scenario.robots]
    check_writable(opts.record, opts.run.summary)  # before any child starts
    if opts.port:
        check_port_free(opts.port)
    endpoint = loopback_endpoint(opts.port or free_tcp_port())
    record = (
        opts.record is not None
        and importlib.util.find_spec("services.transport.recorder") is not None
    )
    if opts.record is not None and not record:
        print("pursuit up: no recorder module in this install; not recording", file=sys.stderr)
    principals = principals_for(robot_ids, opts.agents_per_process) if opts.secure else []
    world_name = opts.run.world
    with contextlib.ExitStack() as stack:
        stop = stack.enter_context(stop_on_signals())
        # Entered before the children, so its folder goes only once they are all stopped.
        profile = None
        if opts.secure:
            profile = stack.enter_context(temporary_profile(world_name, principals, tls=opts.tls))
            endpoint = profile.endpoint("127.0.0.1", int(endpoint.rsplit(":", 1)[1]))
        children = stack.enter_context(Children(grace=5.0))
        world_argv = _world_argv(opts, endpoint, record) + _login(profile, "world")
        world = children.start("world", world_argv, stop_signal=signal.SIGINT)
        others: list[Child] = []
        if record:
            argv = pursuit_argv("record", "--out", str(opts.record), "--connect", endpoint,
                                "--world", world_name,
                                *_login(profile, "recorder"))  # fmt: skip
            others.append(children.start("recorder", argv, stop_signal=signal.SIGINT))
        view = opts.view
        if view is not None:
            argv = view_argv(view, world=world_name, connect=endpoint, quiet=opts.quiet)
            others.append(children.start("viewer", argv, stop_signal=signal.SIGINT))
            print(
                f"pursuit up: watch the run at {view.page_url} (Foxglove: {view.foxglove_url})",
                file=sys.stderr,
                flush=True,
            )
        agent_argvs = _agent_argvs(opts, robot_ids, endpoint)
        logins = [
            _login(profile, p.user) + (["--id", p.host] if p.host else [])
            for p in principals
            if p.role == "agent"
        ] or [[]] * len(agent_argvs)
        for i, (argv, login) in enumerate(zip(agent_argvs, logins, strict=True)):
            others.append(children.start(f"agent-{i}", argv + login))
        print(
            f"pursuit up: run {opts.run.run_id}, world on {endpoint}, "
            f"{len(agent_argvs)} agent processes"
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
    if opts.run.summary is not None and status == 0:
        print(f"pursuit up: summary in {opts.run.summary}", file=sys.stderr)
    return status


def _supervise(world: Child, others: list[Child], stop: StopFlag) -> int:
    """Wait for the world to end; stop it early on a signal or a failed child."""
    reported: set[int] = set()
    while True:
        code = world.poll()
        if code is not None:
            if code != 0:
                print(f"pursuit up: the world exited with status {code}; see its messages above",
                      file=sys.stderr)  # fmt: skip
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
