"""`pursuit router`: a standalone zenoh router, for deployments across machines.

The world opens its own router by default; a separate router lets the world, the agents and
the recorder run anywhere and all connect to one known endpoint (deploy/README.md). It holds a
liveliness token `pursuit/{w}/alive/router/{id}` and runs until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import sys

from pursuit_msgs import keys
from services.runtime.liveliness import process_ident
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import add_zenoh_arguments, config_from_args, open_session


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name (for liveliness)")
    parser.add_argument(
        "--id", default=None, help="router id in its liveliness key (default: host-pid)"
    )
    add_zenoh_arguments(parser, listens=True)


def run(args: argparse.Namespace) -> int:
    token_key = keys.alive_key(args.world, "router", args.id or process_ident())
    config = config_from_args(args, mode="router")
    with (
        stop_on_signals() as stop,
        open_session(config) as session,
        session.liveliness().declare_token(token_key),
    ):
        print(f"pursuit router: {session.zid()} up; Ctrl-C stops it", file=sys.stderr)
        while not stop.wait(0.5):
            pass
    print("pursuit router: stopped", file=sys.stderr)
    return exit_status(stop)
