"""`pursuit router`: a standalone zenoh router, for deployments across machines.

The world opens its own router by default; a separate router lets the world, the agents and
the recorder run anywhere and all connect to one known endpoint (deploy/README.md). It holds a
liveliness token `pursuit/{w}/alive/router/{id}` and runs until SIGINT or SIGTERM. With access
control in its config it counts what the access list refuses and says so on stderr, at most
once a second per kind of message (services/runtime/acl_log.py; `--no-access-log`: not).
"""

from __future__ import annotations

import argparse
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass

from pursuit_msgs import keys
from services.runtime.acl_log import DenialWatch, has_access_control
from services.runtime.liveliness import process_ident
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import (
    ZenohOptions,
    add_zenoh_arguments,
    build_config,
    open_session,
    options_from_args,
)


@dataclass(frozen=True)
class RouterOptions:
    token_key: str
    access_log: bool
    zenoh: ZenohOptions


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name (for liveliness)")
    parser.add_argument(
        "--id", default=None, help="router id in its liveliness key (default: host-pid)"
    )
    parser.add_argument(
        "--no-access-log",
        action="store_true",
        help="with access control in the config: do not count its refusals",
    )
    add_zenoh_arguments(parser, listens=True)


def options_from(args: argparse.Namespace) -> RouterOptions:
    return RouterOptions(
        token_key=keys.alive_key(args.world, "router", args.id or process_ident()),
        access_log=not args.no_access_log,
        zenoh=options_from_args(args, mode="router"),
    )


def run(args: argparse.Namespace) -> int:
    return serve(options_from(args))


def serve(opts: RouterOptions) -> int:
    config = build_config(opts.zenoh)
    with ExitStack() as stack:
        stop = stack.enter_context(stop_on_signals())
        watch = opts.access_log and has_access_control(config)
        denials = stack.enter_context(DenialWatch()) if watch else None
        session = stack.enter_context(open_session(config))
        stack.enter_context(session.liveliness().declare_token(opts.token_key))
        print(f"pursuit router: {session.zid()} up; Ctrl-C stops it", file=sys.stderr)
        while not stop.wait(0.5):
            if denials is not None:
                for line in denials.reports(time.monotonic()):
                    print(f"pursuit router: access refused: {line}", file=sys.stderr)
        if denials is not None:
            for line in denials.reports(time.monotonic(), flush=True):
                print(f"pursuit router: access refused: {line}", file=sys.stderr)
    print("pursuit router: stopped", file=sys.stderr)
    return exit_status(stop)
