"""A test's own view of a running pursuit bus: a zenoh client session that keeps every Event
and WorldState it hears, with the wall time it heard each one."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import Event, WorldState
from services.runtime.zenoh_config import ZenohOptions, build_config


class Heard(NamedTuple):
    wall: float
    """time.monotonic() when the sample arrived, s"""
    message: Event | WorldState


class Bus:
    """What a client session heard on the events and state keys of one world."""

    def __init__(self, session: zenoh.Session, world: str = keys.DEFAULT_WORLD) -> None:
        self.session = session
        self.world = world
        self._lock = threading.Lock()
        self.events: list[Heard] = []
        self.states: list[Heard] = []
        self.undecodable = 0
        self._subs = [
            session.declare_subscriber(keys.events_key(world), self._on_event),
            session.declare_subscriber(keys.state_key(world), self._on_state),
        ]

    def _on_event(self, sample: zenoh.Sample) -> None:
        self._keep(sample, Event, self.events)

    def _on_state(self, sample: zenoh.Sample) -> None:
        self._keep(sample, WorldState, self.states)

    def _keep(
        self, sample: zenoh.Sample, model: type[Event] | type[WorldState], into: list[Heard]
    ) -> None:
        now = time.monotonic()
        try:
            message = codec.decode(model, sample.payload.to_bytes())
        except DecodeError:
            with self._lock:
                self.undecodable += 1
            return
        with self._lock:
            into.append(Heard(now, message))

    def events_of(self, kind: str, robot_id: str | None = None, since: float = 0.0) -> list[Heard]:
        with self._lock:
            return [
                h
                for h in self.events
                if isinstance(h.message, Event)
                and h.message.kind == kind
                and (robot_id is None or h.message.robot_id == robot_id)
                and h.wall >= since
            ]

    def wait_event(
        self, kind: str, robot_id: str | None = None, since: float = 0.0, timeout: float = 5.0
    ) -> Heard | None:
        """The first such Event heard at or after `since`, waiting up to `timeout` s."""
        deadline = time.monotonic() + timeout
        while True:
            found = self.events_of(kind, robot_id, since)
            if found:
                return found[0]
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)

    def wait_state(
        self, min_tick: int = 0, since: float = 0.0, timeout: float = 5.0
    ) -> Heard | None:
        """The first WorldState of tick >= `min_tick` heard at or after `since`."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                for h in self.states:
                    message = h.message
                    fresh = h.wall >= since and isinstance(message, WorldState)
                    if fresh and isinstance(message, WorldState) and message.tick >= min_tick:
                        return h
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)

    def states_since(self, since: float) -> list[WorldState]:
        with self._lock:
            return [
                h.message
                for h in self.states
                if h.wall >= since and isinstance(h.message, WorldState)
            ]

    def running(self) -> bool:
        """The world has started stepping (its `started` Event, or a state past tick 0)."""
        latest = self.latest_state()
        return bool(self.events_of("started")) or (latest is not None and latest.tick > 0)

    def latest_state(self) -> WorldState | None:
        with self._lock:
            for h in reversed(self.states):
                if isinstance(h.message, WorldState):
                    return h.message
        return None

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


OPEN_TIMEOUT_MS = 30_000
"""A test's client gives up opening after this long (a test blocked inside zenoh.open cannot be
interrupted by its timeout); once open, it reconnects after a restart like any client."""


def client_config(endpoint: str, **extra: object) -> zenoh.Config:
    """A test client of `endpoint` (multicast off, as everywhere)."""
    extra = {"connect/timeout_ms": OPEN_TIMEOUT_MS, **extra}
    return build_config(ZenohOptions(mode="client", connect=(endpoint,), extra=extra))


@contextmanager
def watching(endpoint: str, world: str = keys.DEFAULT_WORLD) -> Iterator[Bus]:
    """A Bus on `endpoint`, closed with its session at the end of the block."""
    with zenoh.open(client_config(endpoint)) as session:  # raises after OPEN_TIMEOUT_MS
        bus = Bus(session, world)
        try:
            yield bus
        finally:
            bus.close()


def robot_speeds(state: WorldState) -> dict[str, float]:
    return {r.id: r.twist.v for r in state.robots}
