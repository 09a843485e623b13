"""`pursuit log info | recover | verify`: inspect, repair and check MCAP logs.

- `info F.mcap`: size, whether the file was finalized (and why not), duration, per-channel
  counts, rates and schemas, recorder drops, metadata. A finalized file is described from its
  summary; `--scan` (or a file without a summary) reads every record.
- `recover F.mcap -o G.mcap`: copy every complete chunk of a damaged or unfinalized log into a
  new finalized one, and say what was lost.
- `verify F.mcap`: every message on a SPEC key decodes as its model, world ticks never go
  backwards, the recorder dropped nothing; exit status 1 if any check fails.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import ConfigError, DecodeError
from pursuit_msgs.models import Event, WorldState
from services.logfile import LogError, LogInfo, LogReader, recover

_DROPPED = re.compile(r"^(\d+) messages dropped")


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="log_command", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="describe a log")
    info.add_argument("file", type=Path)
    info.add_argument("--scan", action="store_true", help="read every record, not the summary")
    rec = sub.add_parser("recover", help="copy the readable part of a damaged log")
    rec.add_argument("file", type=Path)
    rec.add_argument("-o", "--out", type=Path, required=True)
    verify = sub.add_parser("verify", help="check that a log is complete and well-formed")
    verify.add_argument("file", type=Path)


def run(args: argparse.Namespace) -> int:
    if not args.file.is_file():
        raise ConfigError(f"{args.file}: no such file")
    try:
        if args.log_command == "info":
            with LogReader(args.file) as reader:
                print_info(args.file, reader.info(scan=args.scan), recorder_drops(reader))
            return 0
        if args.log_command == "recover":
            if args.out.resolve() == args.file.resolve():
                raise ConfigError("recover: the output must be another file")
            report = recover(args.file, args.out)
            lost = "unknown" if report.lost_messages is None else str(report.lost_messages)
            print(
                f"{args.out}: kept {report.kept_messages} messages in {report.kept_chunks} "
                f"chunks; lost {report.lost_bytes} bytes, {lost} messages ({report.reason})"
            )
            return 0
        problems = verify(args.file)
        for problem in problems:
            print(f"{args.file}: {problem}")
        if not problems:
            print(f"{args.file}: ok")
        return 1 if problems else 0
    except LogError as exc:
        raise ConfigError(str(exc)) from None


def recorder_drops(reader: LogReader) -> int | None:
    """Messages the recorder dropped: from its closing metadata, else from its
    `recorder_dropped` events; None for a log that no recorder wrote."""
    info = reader.info()
    end = info.metadata_named("pursuit.recorder.end")
    if "dropped" in end:
        return int(end["dropped"])
    if info.metadata_named("pursuit").get("role") != "recorder":
        return None
    events = [t for t in info.channels if keys.topic_kind(t) == "events"]
    total = 0
    for message in reader.messages(events):
        try:
            event = codec.decode(Event, message.data)
        except DecodeError:
            continue
        match = _DROPPED.match(event.detail)
        if event.kind == "recorder_dropped" and match:
            total += int(match.group(1))
    return total


def _time(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds")


def print_info(path: Path, info: LogInfo, drops: int | None, out: TextIO = sys.stdout) -> None:
    state = "finalized" if info.finalized else f"not finalized: {info.stop_reason}"
    print(f"file       {path} ({info.size_bytes / 1e6:.2f} MB, {state})", file=out)
    if info.start_ns is not None and info.end_ns is not None:
        print(
            f"duration   {info.duration_s:.3f} s ({_time(info.start_ns)} to {_time(info.end_ns)})",
            file=out,
        )
    print(f"messages   {info.message_count} in {info.chunk_count} chunks", file=out)
    print(f"drops      {'n/a' if drops is None else drops}", file=out)
    duration = info.duration_s
    width = max([len(t) for t in info.channels] + [5])
    print(f"channels   {len(info.channels)}", file=out)
    print(f"  {'topic':<{width}}  {'count':>8}  {'rate/s':>9}  schema", file=out)
    for topic in sorted(info.channels):
        channel = info.channels[topic]
        rate = f"{channel.count / duration:9.1f}" if duration > 0 else f"{'-':>9}"
        schema = (
            f"{channel.schema_name} ({channel.schema_encoding})" if channel.schema_name else "-"
        )
        print(f"  {topic:<{width}}  {channel.count:>8}  {rate}  {schema}", file=out)
    print(f"metadata   {len(info.metadata)} records", file=out)
    for name, data in info.metadata:
        print(f"  {name}", file=out)
        for key in sorted(data):
            print(f"    {key} = {data[key]}", file=out)


def verify(path: Path) -> list[str]:
    """Problems found in a log (empty: it is complete and well-formed)."""
    problems: list[str] = []
    with LogReader(path) as reader:
        info = reader.info(scan=True)
        if not info.finalized:
            problems.append(f"not finalized: {info.stop_reason}")
        problems.extend(_check_messages(reader))
        drops = recorder_drops(reader)
        if drops:
            problems.append(f"the recorder dropped {drops} messages")
    return problems


def _check_messages(reader: LogReader) -> Iterable[str]:
    last_tick: dict[str, int] = {}
    bad: dict[str, int] = {}
    first_error: dict[str, str] = {}
    for message in reader.messages():
        model = codec.model_for_key(message.topic)
        if model is None:
            continue
        try:
            value = codec.decode(model, message.data)
        except DecodeError as exc:
            bad[message.topic] = bad.get(message.topic, 0) + 1
            first_error.setdefault(message.topic, str(exc))
            continue
        if isinstance(value, WorldState):
            previous = last_tick.get(message.topic, -1)
            if value.tick < previous:
                yield f"{message.topic}: tick {value.tick} after tick {previous}"
            last_tick[message.topic] = value.tick
    for topic, count in sorted(bad.items()):
        yield f"{topic}: {count} messages do not decode (first: {first_error[topic]})"
