"""One place that builds every process's zenoh config (docs/INTERFACES.md §1).

Order, as in zenoh-python's examples: the config file first (`--zenoh-config`, JSON5), then the
command-line flags (`--mode`, `--connect`, `--listen`), then the rules that always hold here:
multicast scouting off, a short lease so that a peer whose link goes silent is seen as lost
within about a second rather than zenoh's default ten, and the limits below (`LIMITS`).

Limits (docs/ROBUSTNESS.md, "Load"): zenoh takes messages of up to 1 GiB by default and
reassembles a fragmented one whole before anything, its access control included, looks at it;
here no message may be larger than the protocol's largest (`MAX_MESSAGE_BYTES`). A router also
drops, on the way in, statuses and events larger than their type allows (`size_filters`):
they fan out to every recorder and viewer, and a login that may put them could otherwise make
the router hold and forward half a megabyte a message. zenoh's filter drops without a trace
(it is the one drop the project cannot count); commands are left to the world, which drops
and counts the oversized ones itself (services/runtime/mailbox.py). A connection that has not
finished its handshake and login gets `ACCEPT_TIMEOUT_MS` instead of ten seconds, with room
for `ACCEPT_PENDING` of them at once instead of 100.
"""

from __future__ import annotations

import argparse
import json
import re
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import json5
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import MAX_BYTES, MAX_PAYLOAD_BYTES
from pursuit_msgs.errors import ConfigError, PursuitError, no_such_file
from pursuit_msgs.models import AgentStatus, Event
from services.runtime.signals import StopFlag, current_stop_flag

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""The world's embedded router listens here; every other process connects here."""

LEASE_MS = 1000
"""Transport lease: a link silent for this long is closed (zenoh's default is 10 s)."""

KEEP_ALIVE = 4
"""Keep-alive messages per lease period (zenoh's default)."""

CONNECT_ATTEMPT_MS = 1000
"""A client's session opening gives up after this long; `open_session` tries again."""
RETRY_PAUSE_S = 0.2
WAIT_NOTE_AFTER_S = 3.0
"""s a client waits for a router before it says so: processes started together (as
`pursuit up` starts its world and the others) find the world within it, and say nothing"""

RECONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}
"""A client retries its router every 0.1 s, backing off to 0.5 s (zenoh's default backs off to
4 s): after a world or router restart it is back within half a second, however long the
outage was."""

MODES = ("router", "peer", "client")

MAX_MESSAGE_BYTES = MAX_PAYLOAD_BYTES + 64 * 1024
"""zenoh's `transport/link/rx/max_message_size`: the codec's largest payload and room for the key
expression, encoding and framing (zenoh's default: 1 GiB)."""
ACCEPT_TIMEOUT_MS = 2000
"""`transport/unicast/accept_timeout`: a connection that has not opened a session (TCP, TLS,
login) within this long is closed (zenoh's default 10 s). A login on loopback takes a few ms,
across a loaded network a few hundred."""
ACCEPT_PENDING = 1000
"""`transport/unicast/accept_pending`: connections that may be opening at once (default 100);
beyond it every new connection, a valid login's included, is refused until one is done."""
MAX_SESSIONS = 1100
"""`transport/unicast/max_sessions`: open sessions (default 1000): every agent of the largest
world (`pursuit_msgs.codec.MAX_ROBOTS`), the world, recorders and viewers."""

LIMITS: dict[str, object] = {
    "transport/link/rx/max_message_size": MAX_MESSAGE_BYTES,
    # zenoh 1.10 hands a message over 3 KB to a process of the same machine through shared
    # memory: it is never fragmented, so the limit above never applies (an 8 MB put reached
    # the world whole), and the receiver maps the sender's memory. Off: every byte crosses the
    # link and is bounded by it.
    "transport/shared_memory/enabled": False,
    "transport/unicast/accept_timeout": ACCEPT_TIMEOUT_MS,
    "transport/unicast/accept_pending": ACCEPT_PENDING,
    "transport/unicast/max_sessions": MAX_SESSIONS,
}
"""What every config gets (a file's own values are overridden: these are the protocol's)."""


def size_filters() -> list[dict[str, object]]:
    """zenoh's `low_pass_filter` for a router: statuses and events larger than their message
    type allows (the codec's `MAX_BYTES`) are dropped on the way in, before they are routed."""
    sized = [
        ("status", keys.status_of_every_world(), MAX_BYTES[AgentStatus]),
        ("events", keys.events_of_every_world(), MAX_BYTES[Event]),
        ("notices", keys.notices_of_every_world(), MAX_BYTES[Event]),
    ]
    return [
        {
            "id": f"size-{name}",
            "flows": ["ingress"],
            "messages": ["put"],
            "key_exprs": [expr],
            "size_limit": limit,
        }
        for name, expr, limit in sized
    ]


def limits_tree(*, router: bool) -> dict[str, Any]:
    """`LIMITS` (and a router's `size_filters`) as a nested JSON5 tree, for config files."""
    tree: dict[str, Any] = {}
    for path, value in LIMITS.items():
        node = tree
        *parents, leaf = path.split("/")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    if router:
        tree["low_pass_filter"] = size_filters()
    return tree


def merged(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """`base` with `extra` merged in, nested objects key by key (`extra` wins)."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


class SessionError(PursuitError):
    """zenoh could not open a session (a port in use, a bad endpoint, ...)."""


class SessionInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived while waiting for a router to connect to."""

    def __init__(self, signum: int | None = None) -> None:
        super().__init__(signum)
        self.signum = signum
        """the signal (None: the stop flag was set by the program)"""


def loopback_endpoint(port: int) -> str:
    """`tcp/127.0.0.1:{port}`: the endpoint of a world or router on this machine."""
    if not 0 < port < 65536:
        raise ConfigError(f"port {port} is not between 1 and 65535")
    return f"tcp/127.0.0.1:{port}"


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@dataclass(frozen=True)
class ZenohOptions:
    """What a process asked for on its command line; `build_config` turns it into a Config."""

    mode: str = "client"
    connect: Sequence[str] = ()
    listen: Sequence[str] = ()
    config_file: Path | None = None
    extra: dict[str, object] = field(default_factory=dict)
    """More `key -> JSON value` insertions, applied after the flags (used by --secure)."""


def add_zenoh_arguments(parser: argparse.ArgumentParser, *, listens: bool = False) -> None:
    """The flags every process shares. A world (`listens=True`) listens by default; the others
    connect by default."""
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--zenoh-mode",
        choices=MODES,
        default=None,
        help="zenoh session mode (default: router for a world or router, client otherwise)",
    )
    group.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"endpoint to connect to (repeatable; default {DEFAULT_ENDPOINT} for clients)",
    )
    group.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=(
            f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT})"
            if listens
            else "endpoint to listen on (repeatable; default: none)"
        ),
    )
    group.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        metavar="FILE",
        help="zenoh JSON5 config file, applied before the flags",
    )


def options_from_args(args: argparse.Namespace, *, mode: str) -> ZenohOptions:
    """`mode` is the process's default; `--zenoh-mode`, else a mode set in the config file,
    overrides it."""
    connect = tuple(args.connect or ())
    listen = tuple(args.listen or ())
    chosen = getattr(args, "zenoh_mode", None)
    if chosen is None and args.zenoh_config is not None:
        chosen = _mode_in_file(Path(args.zenoh_config))
    mode = chosen or mode
    if args.zenoh_config is None:
        if mode == "router" and not listen and not connect:
            listen = (DEFAULT_ENDPOINT,)
        elif mode != "router" and not connect and not listen:
            connect = (DEFAULT_ENDPOINT,)
    return ZenohOptions(mode=mode, connect=connect, listen=listen, config_file=args.zenoh_config)


def build_config(options: ZenohOptions) -> zenoh.Config:
    """A zenoh Config from a file and flags, with multicast scouting always off."""
    if options.config_file is not None:
        path = Path(options.config_file)
        if not path.is_file():
            raise no_such_file(path)
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh raises ZError and others for a bad file
            raise ConfigError(f"{path}: not a valid zenoh config: {zenoh_reason(exc)}") from None
    else:
        config = zenoh.Config()
    _insert(config, "mode", options.mode)
    if options.connect:
        _insert(config, "connect/endpoints", list(options.connect))
    if options.listen:
        _insert(config, "listen/endpoints", list(options.listen))
    elif options.mode == "peer" and isinstance(
        json.loads(config.get_json("listen/endpoints")), dict
    ):
        # zenoh's default for a peer is every interface: stay on loopback unless told otherwise.
        _insert(config, "listen/endpoints", ["tcp/127.0.0.1:0"])
    _insert(config, "scouting/multicast/enabled", False)
    _insert(config, "scouting/gossip/enabled", True)
    _insert(config, "transport/link/tx/lease", LEASE_MS)
    _insert(config, "transport/link/tx/keep_alive", KEEP_ALIVE)
    for key, value in LIMITS.items():
        _insert(config, key, value)
    if options.mode == "router" and json.loads(config.get_json("low_pass_filter")) == []:
        _insert(config, "low_pass_filter", size_filters())  # a file's own filters stay
    # A client tries its router for a second at a time (`open_session` retries, watching for
    # signals: zenoh.open cannot be interrupted) and, once connected, reconnects by itself
    # when the router goes away and comes back (the world restarted).
    if options.mode == "client":
        _insert(config, "connect/timeout_ms", CONNECT_ATTEMPT_MS)
        _insert(config, "connect/exit_on_failure", False)
        if json.loads(config.get_json("connect/retry")) is None:  # a file's own choice stays
            _insert(config, "connect/retry", RECONNECT_RETRY)
    for key, value in options.extra.items():
        _insert(config, key, value)
    return config


def config_from_args(args: argparse.Namespace, *, mode: str) -> zenoh.Config:
    return build_config(options_from_args(args, mode=mode))


def open_session(config: zenoh.Config, stop: StopFlag | None = None) -> zenoh.Session:
    """`zenoh.open`, with its failure as a one-line SessionError. Use it in a `with` block.

    A client that finds no router tries again until one answers, so processes may start in
    any order (it says what it waits for once it has waited `WAIT_NOTE_AFTER_S`);
    SIGINT/SIGTERM (the `stop` flag, by default the innermost `stop_on_signals` flag) ends
    the wait with SessionInterrupted."""
    flag = stop if stop is not None else current_stop_flag()
    waiting = False
    note_at = time.monotonic() + WAIT_NOTE_AFTER_S
    while True:
        try:
            return zenoh.open(config)
        except zenoh.ZError as exc:
            reason = zenoh_reason(exc)
            if "Unable to connect" not in reason:
                raise SessionError(f"cannot open zenoh session: {reason}") from None
        if not waiting and time.monotonic() >= note_at:
            print(waiting_line(config), file=sys.stderr, flush=True)
            waiting = True
        if flag is None:
            time.sleep(RETRY_PAUSE_S)
        elif flag.wait(RETRY_PAUSE_S):
            raise SessionInterrupted(flag.signal)


def waiting_line(config: zenoh.Config) -> str:
    """What a client says while no router answers: where it looks and what would answer."""
    try:
        endpoints = json.loads(config.get_json("connect/endpoints"))
    except (ValueError, zenoh.ZError):
        endpoints = []
    where = ", ".join(map(str, endpoints)) if isinstance(endpoints, list) else str(endpoints)
    return (
        f"pursuit: no zenoh router answers at {where or 'the configured endpoints'}: waiting "
        "for one (a `pursuit world` or `pursuit router`; Ctrl-C to stop)"
    )


def _mode_in_file(path: Path) -> str | None:
    try:
        data = json5.loads(path.read_text())
    except (OSError, ValueError):
        return None  # build_config reports the bad file
    mode = data.get("mode") if isinstance(data, dict) else None
    return mode if mode in MODES else None


_RUST_LOCATION = re.compile(r" at /\S+?\.rs:\d+\.?")
_JSON5_MESSAGE = re.compile(r'Json5Err\(Message \{ msg: "(.*?)"')


def zenoh_reason(exc: BaseException) -> str:
    """A zenoh error as one readable line: without the Rust source locations it carries, and
    a config error's message without its Rust wrapping."""
    text = _RUST_LOCATION.sub("", str(exc))
    wrapped = _JSON5_MESSAGE.search(text)
    return wrapped.group(1) if wrapped else text


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except Exception as exc:
        raise ConfigError(f"zenoh config {key} = {value!r}: {zenoh_reason(exc)}") from None
