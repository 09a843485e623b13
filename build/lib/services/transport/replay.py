"""`pursuit replay F.mcap`: publish a log's messages again on zenoh, with their recorded timing.

The Map of each world goes out first (whatever its place in the file), then every selected
message at its log time scaled by `--rate` (2 = twice as fast; 0 = as fast as possible), with
zenoh encoding application/json. `--start-offset S` skips the first S seconds of the log;
`--keys REGEX` keeps only topics matching one of the expressions, `--exclude REGEX` drops
those matching any. A late message is sent at once (the schedule does not drift: it is anchored
to the first message). `--loop` starts over at the end. Ctrl-C stops between two messages.

`--view` also starts a viewer (`pursuit view`, services/view/) and waits for it before the
first message. With no `--connect`, `--listen` or `--zenoh-config` the replayer then needs no
router: it opens a peer session listening on a free loopback port, and the viewer connects
there.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import ConfigError, no_such_file
from services.log.errors import LogError
from services.log.reader import LogInfo, LogMessage, LogReader
from services.runtime.children import Children
from services.runtime.liveliness import process_ident
from services.runtime.signals import StopFlag, exit_status, stop_on_signals
from services.runtime.zenoh_config import (
    DEFAULT_ENDPOINT,
    add_zenoh_arguments,
    config_from_args,
    free_tcp_port,
    loopback_endpoint,
    open_session,
)
from services.view.options import add_view_arguments, address_from_args, view_argv

VIEWER_WAIT_S = 30.0
"""wall s the replayer waits for its viewer to be up"""

Publish = Callable[[str, bytes], None]


@dataclass(frozen=True)
class Selection:
    """Which topics to replay: any of `keys` (all when empty), none of `exclude`."""

    keys: tuple[re.Pattern[str], ...] = ()
    exclude: tuple[re.Pattern[str], ...] = ()

    @staticmethod
    def of(keys_: list[str] | None, exclude: list[str] | None) -> Selection:
        try:
            return Selection(
                tuple(re.compile(k) for k in keys_ or ()),
                tuple(re.compile(x) for x in exclude or ()),
            )
        except re.error as exc:
            raise ConfigError(f"bad --keys/--exclude expression: {exc}") from None

    def __call__(self, topic: str) -> bool:
        if self.keys and not any(k.search(topic) for k in self.keys):
            return False
        return not any(x.search(topic) for x in self.exclude)


def first_maps(
    reader: LogReader, keep: Callable[[str], bool], info: LogInfo | None = None
) -> list[LogMessage]:
    """The first Map of each world in the log (on selected topics)."""
    info = info or reader.info()

    def is_map(topic: str) -> bool:
        return keys.topic_kind(topic) == "map" and keep(topic)

    wanted = {t for t in info.channels if is_map(t)}
    if info.finalized and not wanted:
        return []
    found: dict[str, LogMessage] = {}
    for message in reader.messages(is_map):
        found.setdefault(message.topic, message)
        if not info.finalized or set(found) >= wanted:
            break
    return list(found.values())


def timed(messages: Iterator[LogMessage], rate: float, stop: StopFlag) -> Iterator[LogMessage]:
    """Yield each message when its time comes: log time since the first one, over `rate`
    (0: no waiting). Stops early when `stop` is set."""
    start_log: int | None = None
    start_wall = 0.0
    for message in messages:
        if stop.is_set():
            return
        if rate > 0:
            if start_log is None:
                start_log, start_wall = message.log_time_ns, time.monotonic()
            due = start_wall + (message.log_time_ns - start_log) / 1e9 / rate
            delay = due - time.monotonic()
            if delay > 0 and stop.wait(delay):
                return
        yield message


def replay_once(
    reader: LogReader,
    publish: Publish,
    *,
    rate: float,
    start_offset_s: float = 0.0,
    keep: Callable[[str], bool] = lambda _t: True,
    stop: StopFlag | None = None,
    on_message: Callable[[int, LogMessage], None] | None = None,
) -> int:
    """One pass over the log: maps first, then the selected messages in time. Returns how many
    messages were published."""
    if stop is None:  # not `or`: a StopFlag that is not set is falsy
        stop = StopFlag()
    sent = 0
    done: set[tuple[str, int]] = set()
    info = reader.info()  # from the summary, or one scan of an unfinalized file
    for message in first_maps(reader, keep, info):
        publish(message.topic, message.data)
        done.add((message.topic, message.log_time_ns))
        sent += 1
    if info.start_ns is None:
        return sent
    start_ns = info.start_ns + round(start_offset_s * 1e9)
    for message in timed(reader.messages(keep, start_ns=start_ns), rate, stop):
        if (message.topic, message.log_time_ns) in done:
            continue
        publish(message.topic, message.data)
        sent += 1
        if on_message is not None:
            on_message(sent, message)
    return sent


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="MCAP log")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor; 0: no waiting")
    parser.add_argument("--loop", action="store_true", help="start over at the end")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S")
    parser.add_argument("--keys", action="append", metavar="REGEX", help="topics to replay")
    parser.add_argument("--exclude", action="append", metavar="REGEX", help="topics to skip")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world of the token")
    parser.add_argument("--id", default=None, help="replayer id in its liveliness key")
    parser.add_argument("--progress", type=float, default=5.0, metavar="S", help="0: quiet")
    parser.add_argument("--view", action="store_true", help="watch the replay in a viewer")
    add_view_arguments(parser)
    add_zenoh_arguments(parser)


def _wait_for_viewer(session: zenoh.Session, world: str, stop: StopFlag) -> None:
    """Until a viewer of `world` holds its liveliness token (it would miss the map otherwise)."""
    deadline = time.monotonic() + VIEWER_WAIT_S
    while not stop.is_set():
        replies = session.liveliness().get(keys.all_alive_keys(world, "viewer"), timeout=0.5)
        if any(reply.ok is not None for reply in replies):
            return
        if time.monotonic() > deadline:
            raise ConfigError(f"no viewer came up within {VIEWER_WAIT_S:g} s")
        stop.wait(0.1)


def run(args: argparse.Namespace) -> int:
    if args.rate < 0 or args.start_offset < 0:
        raise ConfigError("--rate and --start-offset must not be negative")
    keep = Selection.of(args.keys, args.exclude)
    if not args.file.is_file():
        raise no_such_file(args.file)
    try:
        reader = LogReader(args.file)
    except LogError as exc:
        raise ConfigError(str(exc)) from None
    token_key = keys.alive_key(args.world, "replay", args.id or process_ident("replay-"))
    view = address_from_args(args, resolve_zero=True) if args.view else None
    if view is not None and not (args.connect or args.listen or args.zenoh_config):
        args.zenoh_mode, args.listen = "peer", [loopback_endpoint(free_tcp_port())]
    with (
        reader,
        stop_on_signals() as stop,
        open_session(config_from_args(args, mode="client")) as session,
        session.liveliness().declare_token(token_key),
        Children(grace=5.0) as children,
    ):
        if view is not None:
            endpoint = (args.listen or args.connect or [DEFAULT_ENDPOINT])[0]
            argv = view_argv(view, world=args.world, connect=endpoint)
            children.start("viewer", argv, stop_signal=signal.SIGINT)
            print(
                f"pursuit replay: watch at {view.page_url} (Foxglove: {view.foxglove_url})",
                file=sys.stderr,
                flush=True,
            )
            _wait_for_viewer(session, args.world, stop)
        publishers: dict[str, zenoh.Publisher] = {}

        def publish(topic: str, payload: bytes) -> None:
            publisher = publishers.get(topic)
            if publisher is None:
                publisher = publishers[topic] = session.declare_publisher(
                    topic,
                    encoding=codec.ENCODING,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            publisher.put(payload)

        last = [time.monotonic()]

        def progress(sent: int, message: LogMessage) -> None:
            now = time.monotonic()
            if args.progress > 0 and now - last[0] >= args.progress:
                last[0] = now
                print(f"pursuit replay: {sent} messages, at {message.topic}", file=sys.stderr)

        loops = total = 0
        try:
            while not stop.is_set():
                total += replay_once(
                    reader,
                    publish,
                    rate=args.rate,
                    start_offset_s=args.start_offset,
                    keep=keep,
                    stop=stop,
                    on_message=progress,
                )
                loops += 1
                if not args.loop:
                    break
        except LogError as exc:
            raise ConfigError(str(exc)) from None
        finally:
            for publisher in publishers.values():
                publisher.undeclare()
    note = f" (log ends early: {reader.stop_reason})" if reader.stop_reason else ""
    passes = "1 pass" if loops == 1 else f"{loops} passes"
    print(f"pursuit replay: published {total} messages in {passes}{note}", file=sys.stderr)
    return exit_status(stop)
