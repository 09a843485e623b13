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

Recording one world (`--world`), it follows the world's flood quarantine
(services/world/quarantine.py): it stops hearing the cmd and status keys of a robot the world
quarantined, and hears them again once the world readmits it, writing a `recorder_unheard`
Event each time (what it does not hear it cannot count: the events give the span).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shlex
import sys
import threading
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path

import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import ConfigError
from services.log import scene
from services.log.writer import SplitLogWriter
from services.runtime.liveliness import process_ident
from services.runtime.mailbox import HandedOverTwice
from services.runtime.output_file import check_writable
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import (
    SessionInterrupted,
    add_zenoh_arguments,
    config_from_args,
    open_session,
    zenoh_reason,
)
from services.transport.recording import (
    QUEUE_BYTES,
    QUEUE_CAPACITY,
    Recording,
    package_versions,
    run_path,
)

SUBSCRIBER_OVERLAP_S = 1.0
"""wall s after a change of subscribers during which a message both hand over is kept once"""
END_GRACE_S = 0.5
"""wall s recorded after the `end` event with --stop-at-end (the last statuses and events)"""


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
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also write a Foxglove SceneUpdate channel pursuit/WORLD/scene (default: yes)",
    )
    parser.add_argument(
        "--scene-rate",
        type=float,
        default=1.0 / scene.PERIOD_S,
        metavar="HZ",
        help="scene messages per second",
    )
    parser.add_argument(
        "--chunk-age", type=float, default=0.5, metavar="S", help="close chunks this old (s)"
    )
    parser.add_argument(
        "--queue", type=int, default=QUEUE_CAPACITY, metavar="N", help="FIFO capacity (messages)"
    )
    parser.add_argument(
        "--queue-mb",
        type=float,
        default=QUEUE_BYTES / 1e6,
        metavar="MB",
        help=f"FIFO capacity in payload megabytes (default {QUEUE_BYTES / 1e6:.0f})",
    )
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    parser.add_argument(
        "--stop-at-end",
        action="store_true",
        help="stop when the world's run ends (its `end` event, or another run starts); "
        "default: a new file for each run, F-run2.mcap, F-run3.mcap, ...",
    )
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
        "queue_mb": str(args.queue_mb),
        **package_versions(),
    }


@contextlib.contextmanager
def _session_or_finished(config: zenoh.Config, out: SplitLogWriter) -> Iterator[zenoh.Session]:
    """`open_session`; when a signal ends its wait for a router, the log is still finished
    (an empty one, with its summary and index) before the interruption goes on."""
    try:
        session = open_session(config)
    except SessionInterrupted:
        out.finish()
        raise
    with session:
        yield session


def _progress(rec: Recording, since: float, count_before: int, now: float) -> str:
    out = rec.out
    # a new run's file counts from 0: its messages since the last line are all of its own
    since_last = out.message_count - count_before
    rate = (since_last if since_last >= 0 else out.message_count) / max(now - since, 1e-9)
    return (
        f"pursuit record: {out.message_count} messages ({rate:.0f}/s), "
        f"{len(out.channel_counts)} channels, {out.bytes_written / 1e6:.1f} MB, "
        f"{rec.inbox.dropped} dropped -> {out.paths[-1]}"
    )


def run(args: argparse.Namespace) -> int:
    if args.split_size is not None and args.split_size <= 0:
        raise ConfigError("--split-size must be positive (MB)")
    if not args.chunk_age > 0 or args.queue < 1 or not args.queue_mb >= 1:
        raise ConfigError("--chunk-age must be positive, --queue and --queue-mb at least 1")
    world = args.world or keys.DEFAULT_WORLD
    ident = args.id or process_ident("rec-")
    token_key = keys.alive_key(world, "recorder", ident)
    try:
        exprs = [str(zenoh.KeyExpr.autocanonize(e)) for e in _exprs(args)]
    except zenoh.ZError as exc:
        reason = zenoh_reason(exc)
        raise ConfigError(f"--keys: not a key expression: {reason}") from None
    config = config_from_args(args, mode="client")
    _check_allowed(config, args)
    check_writable(args.out)
    metadata = _start_metadata(args, exprs, ident)

    def open_log(number: int) -> SplitLogWriter:
        path = run_path(args.out, number)
        if number > 1:
            print(f"pursuit record: a new run of the world: now recording to {path}",
                  file=sys.stderr, flush=True)  # fmt: skip
        return SplitLogWriter(
            path,
            split_bytes=None if args.split_size is None else round(args.split_size * 1e6),
            split_duration_s=args.split_duration,
            metadata=metadata,
            max_chunk_age_s=args.chunk_age,
        )

    out = open_log(1)
    writer_stop = threading.Event()
    with (
        stop_on_signals() as stop,
        contextlib.ExitStack() as finish,
        _session_or_finished(config, out) as session,
    ):
        publisher = session.declare_publisher(
            keys.events_key(world),
            encoding=codec.ENCODING,
            allowed_destination=zenoh.Locality.REMOTE,
        )
        rec = Recording(
            out,
            world=world,
            capacity=args.queue,
            max_bytes=round(args.queue_mb * 1e6),
            scene_rate_hz=args.scene_rate if args.scene else None,
            publish=lambda _topic, payload: publisher.put(payload),
            new_file=None if args.stop_at_end else open_log,
        )
        finish.callback(lambda: rec.out.finish())

        twice = HandedOverTwice()

        def on_sample(sample: zenoh.Sample) -> None:
            key, payload = str(sample.key_expr), sample.payload
            if twice.seen(key, sample):
                return
            if len(payload) > codec.max_bytes_for_key(key):  # not copied out of zenoh at all
                rec.drop_oversized()
            else:
                rec.push(key, payload.to_bytes())

        writer = threading.Thread(target=rec.run, args=(writer_stop,), name="mcap-writer")
        writer.start()
        try:
            subscribers = [session.declare_subscriber(e, on_sample) for e in exprs]
            unheard: frozenset[str] = frozenset()
            # the map first: whoever waits for the token to start publishing finds the map
            # already first in the log
            _query_maps(session, exprs, world if args.world else "*", rec)
            token = session.liveliness().declare_token(token_key)
            print(f"pursuit record: recording {' '.join(exprs)} -> {args.out}", file=sys.stderr)
            started = last = time.monotonic()
            count_before = 0
            ended_at: float | None = None
            while not stop.wait(0.1) and not writer_stop.is_set():
                now = time.monotonic()
                if args.duration is not None and now - started >= args.duration:
                    break
                if args.stop_at_end and (rec.run_ended or rec.halted):
                    ended_at = ended_at or now
                    if rec.halted or now - ended_at >= END_GRACE_S:
                        print("pursuit record: the run ended; stopping", file=sys.stderr)
                        break
                if args.world and not args.keys and rec.quarantined != unheard:
                    subscribers, unheard = _follow_quarantine(
                        session, rec, args.world, on_sample, subscribers, unheard, twice
                    )
                if args.progress > 0 and now - last >= args.progress:
                    print(_progress(rec, last, count_before, now), file=sys.stderr)
                    last, count_before = now, rec.out.message_count
            for subscriber in subscribers:
                subscriber.undeclare()
            token.undeclare()
        finally:
            writer_stop.set()
            writer.join()
        publisher.undeclare()
        rec.out.add_metadata(
            "pursuit.recorder.end",
            {
                "end_time": datetime.now(UTC).isoformat(),
                "messages": str(rec.out.message_count),
                "dropped": str(rec.inbox.dropped),
                "stopped_by": "signal" if stop.signal else "end",
            },
        )
    if rec.error is not None:
        raise ConfigError(f"writing {rec.out.paths[-1]} failed: {rec.error}")
    print(_progress(rec, started, 0, time.monotonic()), file=sys.stderr)
    paths = [*rec.paths, *rec.out.paths]
    print(f"pursuit record: wrote {', '.join(map(str, paths))}", file=sys.stderr)
    return exit_status(stop)


def _follow_quarantine(
    session: zenoh.Session,
    rec: Recording,
    world: str,
    on_sample: Callable[[zenoh.Sample], None],
    subscribers: list[zenoh.Subscriber[None]],
    unheard: frozenset[str],
    twice: HandedOverTwice,
) -> tuple[list[zenoh.Subscriber[None]], frozenset[str]]:
    """Stop hearing the cmd and status keys of the robots the world quarantined for a flood
    (its `agent_quarantined` Events), and hear them again when it readmits them: a flood the
    world does not take is not worth recording, and with no subscriber left zenoh does not
    route it (a client's zenoh does not even send it). Says so in the log and on the events
    key (`recorder_unheard`): what is not heard cannot be counted, so its span is what the
    log holds. Only for the robots of the newest
    WorldState (an Event cannot name keys of its choosing)."""
    ids = rec.robot_ids()
    wanted = frozenset(rid for rid in rec.quarantined if rid in ids)
    if wanted == unheard:
        return subscribers, unheard
    exprs = [keys.everything(world)]
    if wanted:
        exprs = keys.everything_except_robots(world, ids, wanted)
    twice.expect(SUBSCRIBER_OVERLAP_S)
    new = [session.declare_subscriber(e, on_sample) for e in exprs]
    for subscriber in subscribers:
        subscriber.undeclare()
    for rid in sorted(wanted - unheard):
        rec.note(
            "recorder_unheard",
            f"{keys.cmd_key(world, rid)} and {keys.status_key(world, rid)} not recorded from "
            f"now on: the world quarantined {rid} for a flood",
        )
    for rid in sorted(unheard - wanted):
        rec.note(
            "recorder_unheard",
            f"{keys.cmd_key(world, rid)} and {keys.status_key(world, rid)} recorded again",
        )
    return new, wanted


def _check_allowed(config: zenoh.Config, args: argparse.Namespace) -> None:
    """Under a login (the secure profile) the router lets a recorder hear `pursuit/WORLD/**`
    only, and refuses a wider subscription without a word: the log would stay empty. So a
    recorder that logs in must name its world (or its keys)."""
    user = json.loads(config.get_json("transport/auth/usrpwd/user"))
    if user is not None and args.world is None and not args.keys:
        raise ConfigError(
            f"logged in as {user!r}: the secure profile allows recording one world only "
            f"({keys.everything('WORLD')}), and would silently refuse {keys.everything()}; "
            "pass --world NAME"
        )


def _query_maps(session: zenoh.Session, exprs: list[str], world: str, rec: Recording) -> None:
    """Ask the world's map queryable for the current Map (a recorder may start late)."""
    wanted = [zenoh.KeyExpr(e) for e in exprs]
    map_expr = keys.map_pattern(world)
    if not any(w.intersects(zenoh.KeyExpr(map_expr)) for w in wanted):
        return
    for reply in session.get(map_expr, timeout=1.0):
        if reply.ok is not None:
            key = str(reply.ok.key_expr)
            if any(w.intersects(zenoh.KeyExpr(key)) for w in wanted):
                rec.push(key, reply.ok.payload.to_bytes())
