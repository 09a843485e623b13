"""`pursuit log info | recover | verify`: inspect, repair and check MCAP logs.

- `info F.mcap`: size, whether the file was finalized (and why not), duration, per-channel
  counts, rates and schemas, recorder drops, metadata. A finalized file is described from its
  summary; `--scan` (or a file without a summary) reads every record.
- `recover F.mcap -o G.mcap`: copy every complete chunk of a damaged or unfinalized log into a
  new finalized one, and say what was lost.
- `verify F.mcap [--scenario S.yaml]`: every message on a key of docs/INTERFACES.md §1
  decodes as its model, world ticks never go backwards, the recorder dropped nothing; with a
  scenario, the recorded world states also match a headless run of it
  (`services.sim.command.simulate`, same seed) to within `--tolerance` metres at every recorded
  tick: a lockstep run over zenoh is deterministic, so it must agree with the in-process one.
  Exit status 1 if any check fails.

Reading goes through `services.log.reader` (LogReader), repair through
`services.log.recovery.recover`.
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
from pursuit_msgs.errors import ConfigError, DecodeError, no_such_file
from pursuit_msgs.models import Event, WorldState
from services.log.errors import LogError
from services.log.reader import LogInfo, LogReader
from services.log.recovery import recover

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
    verify.add_argument("--scenario", type=Path, help="compare with a headless run of it")
    verify.add_argument("--seed", type=int, default=None, help="the run's seed override")
    verify.add_argument("--world", default=None, help="world to compare (default: the first)")
    verify.add_argument("--tolerance", type=float, default=1e-6, metavar="M")


def run(args: argparse.Namespace) -> int:
    if not args.file.is_file():
        raise no_such_file(args.file)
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
        if args.scenario is not None:
            problems += compare_with_headless(
                args.file, args.scenario, seed=args.seed, world=args.world, tol=args.tolerance
            )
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


def print_info(path: Path, info: LogInfo, drops: int | None, out: TextIO | None = None) -> None:
    out = out if out is not None else sys.stdout  # looked up now: it may have been replaced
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


def recorded_poses(
    path: Path, world: str | None = None
) -> dict[int, dict[str, tuple[float, float]]]:
    """Per world tick: {"goal" and each robot id: (x, y)} from the log's WorldStates."""
    out: dict[int, dict[str, tuple[float, float]]] = {}
    with LogReader(path) as reader:
        for message in reader.messages(lambda t: keys.topic_kind(t) == "state"):
            name = message.topic.split("/")[1]
            if world is None:
                world = name
            if name != world:
                continue
            state = codec.decode(WorldState, message.data)
            poses = {"goal": (state.goal.pose.x, state.goal.pose.y)}
            poses.update({r.id: (r.pose.x, r.pose.y) for r in state.robots})
            out[state.tick] = poses
    return out


def compare_with_headless(
    path: Path, scenario_path: Path, *, seed: int | None, world: str | None, tol: float
) -> list[str]:
    """Problems where the log's world states differ from a headless run of the scenario."""
    try:
        from services.sim.command import simulate
        from sim_world.scenario import load_scenario
    except ImportError as exc:
        return [f"cannot compare: the headless simulator is not available ({exc})"]
    scenario = load_scenario(scenario_path, seed=seed)
    recorded = recorded_poses(path, world)
    if not recorded:
        return ["no world states to compare"]
    result = simulate(scenario, seed=seed, trace_every=1)
    ids = [robot.id for robot in scenario.robots]
    worst = (0.0, -1, "")
    compared = 0
    for t, robots, goal in zip(
        result.trace.times, result.trace.robots, result.trace.goal, strict=True
    ):
        tick = round(t / scenario.dt)
        poses = recorded.get(tick)
        if poses is None:
            continue
        compared += 1
        expected = {"goal": (float(goal[0]), float(goal[1]))}
        expected.update(
            {rid: (float(p[0]), float(p[1])) for rid, p in zip(ids, robots, strict=True)}
        )
        for name, (x, y) in expected.items():
            if name not in poses:
                return [f"tick {tick}: {name} is in the headless run but not in the log"]
            error = ((poses[name][0] - x) ** 2 + (poses[name][1] - y) ** 2) ** 0.5
            if error > worst[0]:
                worst = (error, tick, name)
    problems = []
    if compared == 0:
        problems.append("no recorded tick matches the headless run")
    if worst[0] > tol:
        problems.append(
            f"{worst[2]} at tick {worst[1]} is {worst[0]:.3g} m from the headless run "
            f"(tolerance {tol} m, {compared} ticks compared)"
        )
    return problems
