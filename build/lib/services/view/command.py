"""`pursuit view`: watch one world live, in Foxglove and in a browser (services/view/server.py).

Flags become a `ViewOptions`; the session is opened here and closed on every path. Stops on
Ctrl-C, SIGTERM or after `--duration` s.
"""

from __future__ import annotations

import argparse
import asyncio
import sys

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.log import scene
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import add_zenoh_arguments, config_from_args, open_session
from services.view.foxglove_bridge import FoxgloveOptions
from services.view.options import add_view_arguments, address_from_args
from services.view.server import SWITCH_INTERVAL_S, ViewOptions, serve
from services.view.web import WebOptions


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world to watch")
    add_view_arguments(parser)
    parser.add_argument(
        "--fps", type=float, default=30.0, help="frames a second to each viewer, at most"
    )
    parser.add_argument(
        "--scene-rate",
        type=float,
        default=1.0 / scene.PERIOD_S,
        metavar="HZ",
        help="Foxglove scenes a second (the logs' rate by default)",
    )
    parser.add_argument("--max-viewers", type=int, default=64, help="pages at once, at most")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    parser.add_argument("--progress", type=float, default=10.0, metavar="S", help="0: quiet")
    add_zenoh_arguments(parser)


def _options(args: argparse.Namespace) -> ViewOptions:
    keys.check_chunk(args.world, "world name")
    address = address_from_args(args, resolve_zero=False)
    if not args.fps > 0 or not args.scene_rate > 0 or args.max_viewers < 1:
        raise ConfigError("--fps and --scene-rate must be positive, --max-viewers at least 1")
    return ViewOptions(
        world=args.world,
        web=WebOptions(address.host, address.http_port, args.fps, args.max_viewers),
        foxglove=FoxgloveOptions(address.host, address.foxglove_port, args.fps, args.scene_rate),
        duration_s=args.duration,
        progress_s=args.progress,
    )


def run(args: argparse.Namespace) -> int:
    options = _options(args)
    config = config_from_args(args, mode="client")
    with stop_on_signals() as stop, open_session(config) as session:
        # The quick hand-over that stop_on_signals sets suits a control loop; the viewer's
        # threads do bulk work, and hand-overs every 0.2 ms would only cost them time.
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        asyncio.run(serve(session, options, stop))
    return exit_status(stop)
