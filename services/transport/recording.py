"""The zenoh-free half of the recorder: a bounded FIFO of received samples drained by a writer
thread into an MCAP log, with dropped samples counted and reported (see
`services.transport.recorder`).
"""

from __future__ import annotations

import re
import sys
import threading
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import Event, EventKind, Map, WorldState
from services.log import scene
from services.log.profile import TopicSchema, stamp_ns
from services.log.writer import LogWriter, SplitLogWriter
from services.runtime.mailbox import BoundedFifo

QUEUE_CAPACITY = 200_000
"""Messages the FIFO holds between the zenoh callback and the writer thread."""
QUEUE_BYTES = 64 * 1024 * 1024
"""Payload bytes the FIFO holds: a flood of large messages fills this long before the count
(200 000 messages of the 512 KiB codec limit would be 100 GB)."""

POLL_S = 0.05
"""The writer thread's longest sleep: how often it checks chunk age and drops."""

_STAMP = re.compile(rb'"stamp"\s*:\s*([0-9.eE+\-]+)')
_TICK = re.compile(rb'"tick"\s*:\s*([0-9]+)')
_HEAD = 512  # `tick` and `stamp` come first in every stamped message (after a robot id)

Item = tuple[str, bytes, int]
"""(key, payload, receive time in Unix ns)"""

NewFile = Callable[[int], SplitLogWriter]
"""Opens the log of run number n (from 2) when a new run of the world starts."""


def run_path(base: Path, number: int) -> Path:
    """The log of the recorder's run `number`: `F.mcap` for the first, `F-run2.mcap`, ..."""
    return base if number == 1 else base.with_name(f"{base.stem}-run{number}{base.suffix}")


def _run_id_of(payload: bytes) -> str | None:
    try:
        return codec.decode(Map, payload).run_id
    except DecodeError:
        return None


def _size(item: Item) -> int:
    return len(item[1])


def _stamp_of(payload: bytes) -> tuple[int | None, float | None]:
    """(tick, stamp s) from the head of a JSON payload, without parsing all of it."""
    head = payload[:_HEAD]
    stamp = _STAMP.search(head)
    tick = _TICK.search(head)
    try:
        return (int(tick.group(1)) if tick else None, float(stamp.group(1)) if stamp else None)
    except ValueError:
        return None, None


def package_versions() -> dict[str, str]:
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
        max_bytes: int = QUEUE_BYTES,
        scene_rate_hz: float | None = None,
        publish: Callable[[str, bytes], None] | None = None,
        new_file: NewFile | None = None,
    ) -> None:
        """`new_file`: a new log per run of the world (a Map of another run id); None: stop
        recording when another run starts (`halted`)."""
        self.out = out
        self.new_file = new_file
        self.run_id: str | None = None
        self.runs = 1
        self.paths: list[Path] = []
        """logs of the runs already finished"""
        self.run_ended = False
        """the world's `end` Event of the current run was recorded"""
        self.halted = False
        """another run started and there is no `new_file`: nothing more is written"""
        self.world = world
        self.inbox: BoundedFifo[Item] = BoundedFifo(capacity, max_bytes=max_bytes, size=_size)
        self.oversized = 0
        """payloads over their type's byte limit, dropped unread (also in `dropped`)"""
        self._publish = publish
        self._cadence = None if not scene_rate_hz else scene.Cadence(1.0 / scene_rate_hz)
        self._maps: dict[str, tuple[bytes, int]] = {}
        self._map_models: dict[str, Map] = {}
        self.reported_drops = 0
        self.last_tick = 0
        self.last_stamp = 0.0
        self.error: BaseException | None = None
        self.quarantined: frozenset[str] = frozenset()
        """robots the world quarantined (its `agent_quarantined` and `agent_readmitted`
        Events): the recorder may stop hearing their cmd keys too"""
        self.last_state: bytes | None = None
        """the newest WorldState's payload (its robots name the cmd keys to hear)"""
        self._prepare(out)

    def _prepare(self, out: SplitLogWriter) -> None:
        out.on_open = self.rewrite_maps
        if self._cadence is not None:
            out.register_topic(
                keys.scene_key(self.world),
                TopicSchema(scene.SCHEMA_NAME, "jsonschema", scene.schema_bytes()),
            )

    def _on_run(self, run_id: str) -> None:
        """A Map of run `run_id` is about to be written: start a new log if it is a new run."""
        if self.run_id == run_id:
            return
        if self.run_id is not None:
            if self.new_file is None:
                self.halted = True
                return
            self.out.add_metadata("pursuit.recorder.end", {"stopped_by": f"new run {run_id}"})
            self.out.finish()
            self.paths += self.out.paths
            self.runs += 1
            self._maps.clear()  # the new log starts with the new run's map, not the old one
            self._map_models.clear()
            self.run_ended = False
            self.out = self.new_file(self.runs)
            self._prepare(self.out)
        self.run_id = run_id
        self.out.add_metadata("pursuit.run", {"run_id": run_id})

    def push(self, key: str, payload: bytes) -> None:
        """Called on zenoh's thread: copy and return."""
        self.inbox.push((key, payload, time.time_ns()))

    def drop_oversized(self) -> None:
        """Called on zenoh's thread for a payload over its type's byte limit, instead of copying
        it: counted, and reported with the queue's drops."""
        self.oversized += 1
        self.inbox.count_drop()

    def rewrite_maps(self, writer: LogWriter) -> None:
        """`on_open` of every part after the first: the latest Map of each world first."""
        for topic, (payload, log_ns) in self._maps.items():
            writer.write(topic, payload, log_ns, log_ns)

    def record(self, key: str, payload: bytes, log_ns: int) -> None:
        kind = keys.topic_kind(key)
        if kind == "map":
            run_id = _run_id_of(payload)
            if run_id is not None:
                self._on_run(run_id)
        if self.halted:
            return
        tick, stamp = _stamp_of(payload)
        publish_ns = log_ns if stamp is None else stamp_ns(stamp)
        self.out.write(key, payload, log_ns, publish_ns)
        if kind == "events" and (b'"end"' in payload or b'"agent_' in payload):
            self._on_event(payload)
        elif kind == "map":
            self._maps[key] = (payload, log_ns)
            if self._cadence is not None:
                self._keep_map(key, payload)
        elif kind == "state":
            self.last_state = payload
            if tick is not None and stamp is not None:
                self.last_tick, self.last_stamp = tick, stamp
            if self._cadence is not None:
                self._scene(key, payload, log_ns, self._cadence)

    def _on_event(self, payload: bytes) -> None:
        try:
            event = codec.decode(Event, payload)
        except DecodeError:
            return  # a bad Event is recorded as it came; it ends nothing
        if event.kind == "end":
            self.run_ended = True
        elif event.kind == "agent_quarantined" and event.robot_id is not None:
            self.quarantined = self.quarantined | {event.robot_id}
        elif event.kind == "agent_readmitted" and event.robot_id is not None:
            self.quarantined = self.quarantined - {event.robot_id}

    def robot_ids(self) -> list[str]:
        """The robots of the newest WorldState recorded (none before the first)."""
        if self.last_state is None:
            return []
        try:
            return [r.id for r in codec.decode(WorldState, self.last_state).robots]
        except DecodeError:
            return []

    def note(self, kind: EventKind, detail: str) -> None:
        """An Event of the recorder's own: recorded in order (through the queue) and
        published."""
        event = Event(tick=self.last_tick, stamp=self.last_stamp, kind=kind, detail=detail)
        payload = codec.encode(event)
        topic = keys.events_key(self.world)
        self.inbox.push((topic, payload, time.time_ns()))
        if self._publish is not None:
            self._publish(topic, payload)

    def _keep_map(self, key: str, payload: bytes) -> None:
        try:
            self._map_models[key.split("/")[1]] = codec.decode(Map, payload)
            if self._cadence is not None:
                self._cadence.new_map()
        except DecodeError:
            pass

    def _scene(self, key: str, payload: bytes, log_ns: int, cadence: scene.Cadence) -> None:
        if not cadence.due(log_ns):
            return
        world = key.split("/")[1]
        try:
            state = codec.decode(WorldState, payload)
        except DecodeError:
            return
        world_map = self._map_models.get(world)
        with_map = cadence.map_due(log_ns)
        update = scene.scene_update(state, world_map, include_map=with_map)
        self.out.write(keys.scene_key(world), scene.encode(update), log_ns, stamp_ns(state.stamp))
        cadence.sent(log_ns, with_map=with_map and world_map is not None)

    def report_drops(self) -> None:
        dropped = self.inbox.dropped
        if dropped <= self.reported_drops:
            return
        new, self.reported_drops = dropped - self.reported_drops, dropped
        event = Event(
            tick=self.last_tick,
            stamp=self.last_stamp,
            kind="recorder_dropped",
            detail=f"{new} messages dropped (total {dropped}, {self.oversized} of them over "
            f"their type's byte limit, the others because the queue of {self.inbox.capacity} "
            f"messages or {self.inbox.max_bytes} bytes was full)",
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
