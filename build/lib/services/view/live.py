"""What the viewers of one world see, kept up to date from zenoh callbacks (no zenoh here).

The callbacks (`put_*`, any thread) only store bytes and read a message's tick and stamp from
its head, so a burst of states or statuses costs the network threads almost nothing. Decoding
is done by the readers, at their own rate (`refresh`): the newest WorldState only (older ones
that were never read are skipped, never queued), and each robot's newest AgentStatus at most
every `status_refresh_s`. Everything kept is bounded: one state, one status per robot, trails
of at most `trail_points` points each, the last `events_kept` events.

A run starts over when the tick goes back (a restarted world, a new run, a replay looping) or a
different Map arrives: the generation `gen` goes up and the states, statuses, trails, events
and captures of the old run are dropped (the map is kept until a new one arrives).
Every message that does not decode is counted under its kind (`rejected`) and the last reason
kept (`last_rejection`), never dropped silently.
"""

from __future__ import annotations

import re
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import AgentStatus, Event, Map, WorldState

TRAIL_POINTS = 300
"""Points kept per trail (robots and goal)."""
TRAIL_SPACING_M = 0.25
"""A trail gets a new point once its body has moved this far from the last one, m."""
EVENTS_KEPT = 200
STATUS_REFRESH_S = 0.25
"""Wall s between two decodings of the statuses (a robot's mode shows within this): 1000
statuses take about 9 ms to decode, so 4 times a second costs the viewer under 4 % of a core."""
RATE_WINDOW_S = 2.0
"""Wall s over which the real-time factor and the state rate are measured."""

_TICK = re.compile(rb'"tick"\s*:\s*([0-9]+)')
_STAMP = re.compile(rb'"stamp"\s*:\s*([0-9.eE+\-]+)')
_HEAD = 512  # `tick` and `stamp` come first in every stamped message (after a robot id)


def _head_numbers(payload: bytes) -> tuple[int, float] | None:
    """(tick, stamp s) read from the head of a JSON payload, or None when absent."""
    head = payload[:_HEAD]
    tick, stamp = _TICK.search(head), _STAMP.search(head)
    if tick is None or stamp is None:
        return None
    try:
        return int(tick.group(1)), float(stamp.group(1))
    except ValueError:
        return None


@dataclass(frozen=True)
class Rates:
    """Measured over the last RATE_WINDOW_S of wall time."""

    states_per_s: float
    realtime_factor: float | None
    """sim s per wall s; None before two states arrived"""


@dataclass
class Snapshot:
    """A reader's copy of the run (the state and statuses are immutable models)."""

    gen: int
    version: int
    """goes up with every state decoded: a reader compares it to know whether to redraw"""
    world_map: Map | None
    map_version: int
    state: WorldState | None
    statuses: dict[str, AgentStatus]
    captures: list[tuple[str, float]]
    """(robot id, sim time s) of every capture event of this run"""
    events: list[tuple[int, Event]]
    """(sequence number, event): the newest EVENTS_KEPT"""
    rates: Rates
    rejected: dict[str, int] = field(default_factory=dict)


class LiveRun:
    """The run as the viewers see it; see the module docstring."""

    def __init__(
        self,
        *,
        trail_points: int = TRAIL_POINTS,
        trail_spacing_m: float = TRAIL_SPACING_M,
        events_kept: int = EVENTS_KEPT,
        status_refresh_s: float = STATUS_REFRESH_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._lock = threading.Lock()
        self._clock = clock
        self._trail_points = trail_points
        self._spacing2 = trail_spacing_m * trail_spacing_m
        self._status_refresh_s = status_refresh_s
        self.gen = 0
        self._version = 0
        self._map: Map | None = None
        self._map_payload = b""
        self._map_version = 0
        self._pending_state: bytes | None = None
        self._last_tick = -1
        self._state: WorldState | None = None
        self._pending_status: dict[str, bytes] = {}
        self._statuses: dict[str, AgentStatus] = {}
        self._last_status_decode = -1e18
        self._trails: dict[str, deque[tuple[float, float]]] = {}
        self._events: deque[tuple[int, Event]] = deque(maxlen=events_kept)
        self._event_seq = 0
        self._captures: list[tuple[str, float]] = []
        self._samples: deque[tuple[float, float]] = deque()
        self.rejected: Counter[str] = Counter()
        self.last_rejection = ""
        self.received: Counter[str] = Counter()

    # ------------------------------------------------------------------ zenoh callbacks

    def put_map(self, payload: bytes) -> None:
        try:
            world_map = codec.decode(Map, payload)
        except DecodeError as exc:
            self._reject("map", str(exc))
            return
        with self._lock:
            self.received["map"] += 1
            if payload == self._map_payload:
                return
            if self._map is not None:
                self._new_run()
            self._map, self._map_payload = world_map, payload
            self._map_version += 1

    def put_state(self, payload: bytes) -> None:
        numbers = _head_numbers(payload)
        if numbers is None:
            self._reject("state", "no tick and stamp at the head of the payload")
            return
        tick, stamp = numbers
        now = self._clock()
        with self._lock:
            self.received["state"] += 1
            if tick < self._last_tick:
                self._new_run()
            self._last_tick = tick
            self._pending_state = payload
            self._samples.append((now, stamp))
            while self._samples and now - self._samples[0][0] > RATE_WINDOW_S:
                self._samples.popleft()

    def put_status(self, robot_id: str, payload: bytes) -> None:
        with self._lock:
            self.received["status"] += 1
            self._pending_status[robot_id] = payload

    def put_event(self, payload: bytes) -> None:
        try:
            event = codec.decode(Event, payload)
        except DecodeError as exc:
            self._reject("events", str(exc))
            return
        with self._lock:
            self.received["events"] += 1
            if event.tick < self._last_tick and event.kind == "started":
                self._new_run()
            self._event_seq += 1
            self._events.append((self._event_seq, event))
            if event.kind == "captured" and event.robot_id is not None:
                self._captures.append((event.robot_id, event.stamp))

    def _reject(self, kind: str, reason: str) -> None:
        with self._lock:
            self.rejected[kind] += 1
            self.last_rejection = f"{kind}: {reason}"

    def _new_run(self) -> None:
        """Forget the old run (the lock is held)."""
        self.gen += 1
        self._state = None
        self._pending_state = None
        self._statuses.clear()
        self._pending_status.clear()
        self._trails.clear()
        self._events.clear()
        self._captures.clear()
        self._samples.clear()
        self._last_tick = -1

    # -------------------------------------------------------------------------- readers

    def refresh(self) -> Snapshot:
        """Decode what arrived since the last call (see the module docstring) and return a
        copy of the run."""
        with self._lock:
            pending, self._pending_state = self._pending_state, None
            now = self._clock()
            statuses: dict[str, bytes] = {}
            if now - self._last_status_decode >= self._status_refresh_s:
                statuses, self._pending_status = self._pending_status, {}
                self._last_status_decode = now
            gen = self.gen
        # Decoding happens outside the lock: the callbacks never wait for it.
        state: WorldState | None = None
        problems: list[tuple[str, str]] = []
        if pending is not None:
            try:
                state = codec.decode(WorldState, pending)
            except DecodeError as exc:
                problems.append(("state", str(exc)))
        decoded_statuses: dict[str, AgentStatus] = {}
        for robot_id, payload in statuses.items():
            try:
                status = codec.decode(AgentStatus, payload)
            except DecodeError as exc:
                problems.append(("status", str(exc)))
                continue
            if status.robot_id != robot_id:
                problems.append(("status", f"robot {status.robot_id!r} on the key of {robot_id!r}"))
                continue
            decoded_statuses[robot_id] = status
        for kind, reason in problems:
            self._reject(kind, reason)
        with self._lock:
            if gen == self.gen:  # a new run began meanwhile: what was decoded is stale
                if state is not None:
                    self._state = state
                    self._version += 1
                    self._extend_trails(state)
                self._statuses.update(decoded_statuses)
            return Snapshot(
                gen=self.gen,
                version=self._version,
                world_map=self._map,
                map_version=self._map_version,
                state=self._state,
                statuses=dict(self._statuses),
                captures=list(self._captures),
                events=list(self._events),
                rates=self._rates(),
                rejected=dict(self.rejected),
            )

    def _extend_trails(self, state: WorldState) -> None:
        for body in (state.goal, *state.robots):
            ident = "goal" if body is state.goal else body.id
            trail = self._trails.get(ident)
            if trail is None:
                trail = self._trails[ident] = deque(maxlen=self._trail_points)
            x, y = round(body.pose.x, 3), round(body.pose.y, 3)  # mm: plenty, and short JSON
            if trail:
                lx, ly = trail[-1]
                if (x - lx) ** 2 + (y - ly) ** 2 < self._spacing2:
                    continue
            trail.append((x, y))

    def _rates(self) -> Rates:
        if len(self._samples) < 2:
            return Rates(0.0, None)
        (w0, s0), (w1, s1) = self._samples[0], self._samples[-1]
        span = w1 - w0
        if span <= 0:
            return Rates(0.0, None)
        return Rates((len(self._samples) - 1) / span, (s1 - s0) / span)

    def trails(self, max_points: int | None = None) -> dict[str, list[tuple[float, float]]]:
        """A copy of every trail (robot id or "goal" -> points, m, oldest first), each cut to
        its newest `max_points` when given."""
        with self._lock:
            if max_points is None:
                return {k: list(t) for k, t in self._trails.items()}
            if max_points <= 0:
                return {}
            return {k: list(t)[-max_points:] for k, t in self._trails.items()}
