"""`pursuit record`: every message on `pursuit/**` (or the given key expressions) into MCAP.

The zenoh callback only copies (key, payload, receive time) into a bounded FIFO and returns: it
never blocks the network thread. A writer thread drains the FIFO into the log. When the FIFO is
full a message is dropped and counted, never silently: each new drop count is written into the
file as an Event (`recorder_dropped`) on the events key and published there, and the totals go
into the closing metadata record `pursuit.recorder.end`.

Times: log time = receive time (Unix ns); publish time = the message's `stamp` in ns (the
receive time for a message without one, e.g. a Map). Chunks are closed at least every
`--chunk-age` seconds (0.5 by default, checked every 0.05 s), so a killed recorder loses at
most about that much; SIGINT or SIGTERM finishes the file (summary and index) with everything
received. The map is queried at start (a recorder started after the world still gets it) and
written again at the start of every part of a split log (`F-000.mcap`, `F-001.mcap`, ...).
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
import threading
import time
from collections.abc import Callable
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import ConfigError, DecodeError
from pursuit_msgs.models import Event, Map, WorldState
from services import scene
from services.liveness import process_ident
from services.logfile import LogWriter, SplitLogWriter, TopicSchema, stamp_ns
from services.mailbox import BoundedFifo
from services.shutdown import exit_status, stop_on_signals
from services.zenoh_config import add_zenoh_arguments, config_from_args, open_session

QUEUE_CAPACITY = 200_000
"""Messages the FIFO holds between the zenoh callback and the writer thread."""

POLL_S = 0.05
"""The writer thread's longest sleep: how often it checks chunk age and drops."""

_STAMP = re.compile(rb'"stamp"\s*:\s*([0-9.eE+\-]+)')
_TICK = re.compile(rb'"tick"\s*:\s*([0-9]+)')
_HEAD = 512  # `tick` and `stamp` come first in every stamped message (after a robot id)

Item = tuple[str, bytes, int]
"""(key, payload, receive time in Unix ns)"""


def _stamp_of(payload: bytes) -> tuple[int | None, float | None]:
    """(tick, stamp s) from the head of a JSON payload, without parsing all of it."""
    head = payload[:_HEAD]
    stamp = _STAMP.search(head)
    tick = _TICK.search(head)
    try:
        return (int(tick.group(1)) if tick else None, float(stamp.group(1)) if stamp else None)
    except ValueError:
        return None, None


def _versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for package in ("pursuit", "eclipse-zenoh", "mcap", "pydantic"):
        try:
            out[f"version.{package}"] = version(package)
        except PackageNotFoundError:
            out[f"version.{package}"] = "unknown"
    return out


class Recording:
    """The writer side of a recorder (no zenoh here): `push` is the callback's hand-over,
    `run` the writer thread's loop."""

    def __init__(
        self,
        out: SplitLogWriter,
        *,
        world: str,
        capacity: int = QUEUE_CAPACITY,
        scene_rate_hz: float | None = None,
        publish: Callable[[str, bytes], None] | None = None,
    ) -> None:
        self.out = out
        self.world = world
        self.inbox: BoundedFifo[Item] = BoundedFifo(capacity)
        self._publish = publish
        self._scene_period_ns = None if not scene_rate_hz else round(1e9 / scene_rate_hz)
        self._last_scene_ns = -(2**63)
        self._last_map_in_scene_ns = -(2**63)
        self._maps: dict[str, tuple[bytes, int]] = {}
        self._map_models: dict[str, Map] = {}
        self.reported_drops = 0
        self.last_tick = 0
        self.last_stamp = 0.0
        self.error: BaseException | None = None
        out.on_open = self.rewrite_maps
        if self._scene_period_ns is not None:
            out.register_topic(
                keys.scene_key(world),
                TopicSchema(scene.SCHEMA_NAME, "jsonschema", scene.schema_bytes()),
            )

    def push(self, key: str, payload: bytes) -> None:
        """Called on zenoh's thread: copy and return."""
        self.inbox.push((key, payload, time.time_ns()))

    def rewrite_maps(self, writer: LogWriter) -> None:
        """`on_open` of every part after the first: the latest Map of each world first."""
        for topic, (payload, log_ns) in self._maps.items():
            writer.write(topic, payload, log_ns, log_ns)

    def record(self, key: str, payload: bytes, log_ns: int) -> None:
        tick, stamp = _stamp_of(payload)
        publish_ns = log_ns if stamp is None else stamp_ns(stamp)
        self.out.write(key, payload, log_ns, publish_ns)
        kind = keys.topic_kind(key)
        if kind == "map":
            self._maps[key] = (payload, log_ns)
            if self._scene_period_ns is not None:
                self._keep_map(key, payload)
        elif kind == "state":
            if tick is not None and stamp is not None:
                self.last_tick, self.last_stamp = tick, stamp
            if self._scene_period_ns is not None:
                self._scene(key, payload, log_ns)

    def _keep_map(self, key: str, payload: bytes) -> None:
        try:
            self._map_models[key.split("/")[1]] = codec.decode(Map, payload)
            self._last_map_in_scene_ns = -(2**63)  # draw the new map with the next scene
        except DecodeError:
            pass

    def _scene(self, key: str, payload: bytes, log_ns: int) -> None:
        period = self._scene_period_ns or 0
        if log_ns - self._last_scene_ns < period:
            return
        world = key.split("/")[1]
        try:
            state = codec.decode(WorldState, payload)
        except DecodeError:
            return
        world_map = self._map_models.get(world)
        with_map = log_ns - self._last_map_in_scene_ns >= 1_000_000_000
        update = scene.scene_update(state, world_map, include_map=with_map)
        self.out.write(keys.scene_key(world), scene.encode(update), log_ns, stamp_ns(state.stamp))
        self._last_scene_ns = log_ns
        if with_map and world_map is not None:
            self._last_map_in_scene_ns = log_ns

    def report_drops(self) -> None:
        dropped = self.inbox.dropped
        if dropped <= self.reported_drops:
            return
        new, self.reported_drops = dropped - self.reported_drops, dropped
        event = Event(
            tick=self.last_tick,
            stamp=self.last_stamp,
            kind="recorder_dropped",
            detail=f"{new} messages dropped (total {dropped}): the recorder's queue of "
            f"{self.inbox.capacity} was full",
        )
        payload = codec.encode(event)
        topic = keys.events_key(self.world)
        self.out.write(topic, payload, time.time_ns(), stamp_ns(event.stamp))
        if self._publish is not None:
            self._publish(topic, payload)

    def run(self, stop: threading.Event) -> None:
        """Writer thread: drain, write, close old chunks; after `stop`, drain what is left."""
        try:
            while True:
                stopping = stop.is_set()
                for key, payload, log_ns in self.inbox.drain(timeout=POLL_S):
                    self.record(key, payload, log_ns)
                self.out.flush_due()
                self.report_drops()
                if stopping:
                    break
        except BaseException as exc:  # reported by the main thread, which then stops
            self.error = exc
            stop.set()


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", "-o", required=True, type=Path, metavar="F.mcap")
    parser.add_argument(
        "--keys",
        action="append",
        default=None,
        metavar="EXPR",
        help="key expression to record (repeatable; default pursuit/** or pursuit/WORLD/**)",
    )
    parser.add_argument("--world", default=None, help="record only this world")
    parser.add_argument("--id", default=None, help="recorder id in its liveliness key")
    parser.add_argument(
        "--split-size",
        type=float,
        default=None,
        metavar="MB",
        help="start a new part after MB megabytes (10^6 bytes): F-000.mcap, F-001.mcap, ...",
    )
    parser.add_argument(
        "--split-duration",
        type=float,
        default=None,
        metavar="S",
        help="start a new part every S seconds of wall time",
    )
    parser.add_argument(
        "--scene",
        action="store_true",
        help="also write a Foxglove SceneUpdate channel pursuit/WORLD/scene",
    )
    parser.add_argument(
        "--scene-rate", type=float, default=20.0, metavar="HZ", help="scene messages per second"
    )
    parser.add_argument(
        "--chunk-age", type=float, default=0.5, metavar="S", help="close chunks this old (s)"
    )
    parser.add_argument(
        "--queue", type=int, default=QUEUE_CAPACITY, metavar="N", help="FIFO capacity (messages)"
    )
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    parser.add_argument("--progress", type=float, default=5.0, metavar="S", help="0: quiet")
    add_zenoh_arguments(parser)


def _exprs(args: argparse.Namespace) -> list[str]:
    if args.keys:
        return list(args.keys)
    return [keys.everything(args.world)] if args.world else [keys.everything()]


def _start_metadata(args: argparse.Namespace, exprs: list[str], ident: str) -> dict[str, str]:
    now = datetime.now(UTC)
    return {
        "role": "recorder",
        "recorder_id": ident,
        "command": shlex.join(sys.argv),
        "keys": " ".join(exprs),
        "world": args.world or "",
        "start_time": now.isoformat(),
        "start_time_ns": str(time.time_ns()),
        "chunk_age_s": str(args.chunk_age),
        "queue_capacity": str(args.queue),
        **_versions(),
    }


def _progress(rec: Recording, since: float, count_before: int, now: float) -> str:
    out = rec.out
    rate = (out.message_count - count_before) / max(now - since, 1e-9)
    return (
        f"pursuit record: {out.message_count} messages ({rate:.0f}/s), "
        f"{len(out.channel_counts)} channels, {out.bytes_written / 1e6:.1f} MB, "
        f"{rec.inbox.dropped} dropped -> {out.paths[-1]}"
    )


def run(args: argparse.Namespace) -> int:
    if args.split_size is not None and args.split_size <= 0:
        raise ConfigError("--split-size must be positive (MB)")
    if not args.chunk_age > 0 or args.queue < 1:
        raise ConfigError("--chunk-age must be positive and --queue at least 1")
    world = args.world or keys.DEFAULT_WORLD
    ident = args.id or process_ident("rec-")
    token_key = keys.alive_key(world, "recorder", ident)
    try:
        exprs = [str(zenoh.KeyExpr.autocanonize(e)) for e in _exprs(args)]
    except zenoh.ZError as exc:
        reason = str(exc).split(" at /", 1)[0]  # drop zenoh's Rust source location
        raise ConfigError(f"--keys: not a key expression: {reason}") from None
    args.out.parent.mkdir(parents=True, exist_ok=True)
    config = config_from_args(args, mode="client")
    out = SplitLogWriter(
        args.out,
        split_bytes=None if args.split_size is None else round(args.split_size * 1e6),
        split_duration_s=args.split_duration,
        metadata=_start_metadata(args, exprs, ident),
        max_chunk_age_s=args.chunk_age,
    )
    writer_stop = threading.Event()
    with stop_on_signals() as stop, out, open_session(config) as session:
        publisher = session.declare_publisher(
            keys.events_key(world),
            encoding=codec.ENCODING,
            allowed_destination=zenoh.Locality.REMOTE,
        )
        rec = Recording(
            out,
            world=world,
            capacity=args.queue,
            scene_rate_hz=args.scene_rate if args.scene else None,
            publish=lambda _topic, payload: publisher.put(payload),
        )

        def on_sample(sample: zenoh.Sample) -> None:
            rec.push(str(sample.key_expr), sample.payload.to_bytes())

        writer = threading.Thread(target=rec.run, args=(writer_stop,), name="mcap-writer")
        writer.start()
        try:
            subscribers = [session.declare_subscriber(e, on_sample) for e in exprs]
            token = session.liveliness().declare_token(token_key)
            _query_maps(session, exprs, world if args.world else "*", rec)
            print(f"pursuit record: recording {' '.join(exprs)} -> {args.out}", file=sys.stderr)
            started = last = time.monotonic()
            count_before = 0
            while not stop.wait(0.1) and not writer_stop.is_set():
                now = time.monotonic()
                if args.duration is not None and now - started >= args.duration:
                    break
                if args.progress > 0 and now - last >= args.progress:
                    print(_progress(rec, last, count_before, now), file=sys.stderr)
                    last, count_before = now, out.message_count
            for subscriber in subscribers:
                subscriber.undeclare()
            token.undeclare()
        finally:
            writer_stop.set()
            writer.join()
        publisher.undeclare()
        out.add_metadata(
            "pursuit.recorder.end",
            {
                "end_time": datetime.now(UTC).isoformat(),
                "messages": str(out.message_count),
                "dropped": str(rec.inbox.dropped),
                "stopped_by": "signal" if stop.signal else "end",
            },
        )
    if rec.error is not None:
        raise ConfigError(f"writing {out.paths[-1]} failed: {rec.error}")
    print(_progress(rec, started, 0, time.monotonic()), file=sys.stderr)
    print(f"pursuit record: wrote {', '.join(map(str, out.paths))}", file=sys.stderr)
    return exit_status(stop)


def _query_maps(session: zenoh.Session, exprs: list[str], world: str, rec: Recording) -> None:
    """Ask the world's map queryable for the current Map (a recorder may start late)."""
    wanted = [zenoh.KeyExpr(e) for e in exprs]
    map_expr = f"{keys.PREFIX}/{world}/map"
    if not any(w.intersects(zenoh.KeyExpr(map_expr)) for w in wanted):
        return
    for reply in session.get(map_expr, timeout=1.0):
        if reply.ok is not None:
            key = str(reply.ok.key_expr)
            if any(w.intersects(zenoh.KeyExpr(key)) for w in wanted):
                rec.push(key, reply.ok.payload.to_bytes())
