"""The viewer's server flags, declared once for `pursuit view`, `pursuit up --view` and
`pursuit replay --view`, and the command line that starts a viewer beside a run. No zenoh,
Foxglove or aiohttp here: the commands that only start a viewer do not load them."""

from __future__ import annotations

import argparse
import socket
from dataclasses import dataclass

from services.runtime.children import pursuit_argv

DEFAULT_HTTP_PORT = 8080
DEFAULT_FOXGLOVE_PORT = 8765


@dataclass(frozen=True)
class ViewAddress:
    """Where a viewer serves: its page at http://host:http_port/, Foxglove at ws://host:port."""

    host: str = "127.0.0.1"
    http_port: int = DEFAULT_HTTP_PORT
    foxglove_port: int = DEFAULT_FOXGLOVE_PORT

    @property
    def page_url(self) -> str:
        return f"http://{self.host}:{self.http_port}/"

    @property
    def foxglove_url(self) -> str:
        return f"ws://{self.host}:{self.foxglove_port}"


def add_view_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("viewer")
    group.add_argument(
        "--host", default="127.0.0.1", help="address the viewer's servers bind (127.0.0.1)"
    )
    group.add_argument(
        "--http-port",
        type=int,
        default=DEFAULT_HTTP_PORT,
        help=f"the viewer's web page port (default {DEFAULT_HTTP_PORT}; 0: a free one)",
    )
    group.add_argument(
        "--foxglove-port",
        type=int,
        default=DEFAULT_FOXGLOVE_PORT,
        help=f"the viewer's Foxglove WebSocket port (default {DEFAULT_FOXGLOVE_PORT}; 0: free)",
    )


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        port: int = sock.getsockname()[1]
        return port


def address_from_args(args: argparse.Namespace, *, resolve_zero: bool) -> ViewAddress:
    """The address the flags ask for; with `resolve_zero`, a port of 0 becomes a free port
    chosen here (a launcher must know the port to print it)."""
    from pursuit_msgs.errors import ConfigError

    ports = []
    for flag, port in (("--http-port", args.http_port), ("--foxglove-port", args.foxglove_port)):
        if not 0 <= port < 65536:
            raise ConfigError(f"{flag} must be between 0 and 65535 (got {port})")
        ports.append(_free_port(args.host) if port == 0 and resolve_zero else port)
    return ViewAddress(args.host, ports[0], ports[1])


def view_argv(address: ViewAddress, *, world: str, connect: str, quiet: bool = False) -> list[str]:
    """The command line of a viewer of `world` connecting to the zenoh endpoint `connect`."""
    argv = [
        "view", "--world", world, "--connect", connect, "--host", address.host,
        "--http-port", str(address.http_port), "--foxglove-port", str(address.foxglove_port),
    ]  # fmt: skip
    if quiet:
        argv += ["--progress", "0"]
    return pursuit_argv(*argv)
