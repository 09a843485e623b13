"""Thread-safe hand-over points between zenoh callbacks and a process's main loop.

zenoh calls a subscriber's callback on its own thread. A callback here only copies the sample's
key and bytes into one of these and returns: it never decodes, never waits, never blocks the
network thread. The main loop takes what arrived, with a timeout so that it can also watch its
stop flag (`NewestSample` has no callback: the loop takes from zenoh's channel itself).

- `LatestSlot`: a ring of one. An agent wants the newest observation only; an older one that was
  never read is overwritten (and counted).
- `NewestSample`: the same for one subscription without a callback: the main loop takes the
  samples from zenoh's own ring channel (no Python thread between the network and the loop).
- `LatestByKey`: one such slot per key (an agent host serving many robots).
- `BoundedFifo`: keeps every item in arrival order up to a capacity in items and in bytes,
  then drops the newest and counts it (the recorder's queue). zenoh's own `FifoChannel` blocks
  the network thread when full instead, which would let a flood stall everything behind it.
- `FairInbox`: one small FIFO per known key, bounded in items and in bytes, plus one shared
  FIFO for every other key (the world's commands). A flood on one key fills only that key's
  FIFO: it cannot drop another key's items.

Every byte bound counts payload bytes; a payload over its key's limit
(`pursuit_msgs.codec.max_bytes_for_key`) is dropped in the callback before it is copied out of
zenoh.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from typing import Generic, NamedTuple, TypeVar

import zenoh

from pursuit_msgs.codec import max_bytes_for_key
from services.runtime.signals import StopFlag, StopInterrupt

T = TypeVar("T")


class Received(NamedTuple):
    """A sample as the main loop sees it."""

    key: str
    payload: bytes
    wall: float
    """time.monotonic() when the callback ran, s"""
    put: bool = True
    """False for a DELETE sample (a liveliness token that went away)."""
    oversized: int = 0
    """the size of a payload over its key's limit, which was not copied (`payload` is empty)"""


def received(sample: zenoh.Sample) -> Received:
    """The sample's key and bytes; a payload over its key's byte limit
    (`pursuit_msgs.codec.max_bytes_for_key`) is left in zenoh, its size noted instead."""
    key = str(sample.key_expr)
    size = len(sample.payload)
    put = sample.kind == zenoh.SampleKind.PUT
    if size > max_bytes_for_key(key):
        return Received(key, b"", time.monotonic(), put, oversized=size)
    return Received(key, sample.payload.to_bytes(), time.monotonic(), put)


class LatestSlot(Generic[T]):
    """Holds the newest item; `take` waits for one that was not taken yet."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: T | None = None
        self.overwritten = 0
        """items replaced before the main loop took them"""

    def push(self, item: T) -> None:
        with self._cond:
            if self._item is not None:
                self.overwritten += 1
            self._item = item
            self._cond.notify()

    def take(self, timeout: float) -> T | None:
        """The newest item, or None after `timeout` seconds without one."""
        with self._cond:
            if self._item is None:
                self._cond.wait(timeout)
            item, self._item = self._item, None
            return item


class NewestSample:
    """The newest sample of subscription `key`, taken by the loop's own thread out of zenoh's
    ring channel (`take`). A callback would hand each sample over through a Python thread of
    its own: a thread wake and a GIL hand-over per sample, about a quarter of an agent's CPU
    a tick (`pursuit bench loop`'s round trips show both paths).

    `take` has no timeout (zenoh's `recv` has none): it returns None when `wake()` is called
    from any thread, or when a stop signal comes (`StopFlag.interrupting`). A wake is a
    sample put within this session only, marked with a secret: one from elsewhere, whatever
    it holds, is taken as a sample.
    """

    RING = 64
    """samples held between two takes (1.3 s of a robot's observations at 50 Hz; at most
    64 x zenoh's 576 KiB message cap in memory whatever a flood sends, a quarter of what
    zenoh-python's hand-over FIFO of 256 for a callback holds). The ones a take finds there
    but the newest are counted (`overwritten`); zenoh's ring drops the oldest when it is
    full, uncounted: `ring_full` counts the takes that found it full, when that may have
    happened."""

    def __init__(self, session: zenoh.Session, key: str, stop: StopFlag) -> None:
        self._session = session
        self._key = key
        self._stop = stop
        self._mark = secrets.token_bytes(16)
        self._sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(self.RING))
        self._lock = threading.Lock()
        self._closed = False
        self.overwritten = 0
        """samples replaced by a newer one before a take"""
        self.ring_full = 0

    def wake(self) -> None:
        """Make the waiting (or the next) `take` return None; nothing once closed. (Wakes
        come from zenoh's threads: one at a time, and never while `close` runs, so that none
        is in the session when it closes.)"""
        with self._lock:
            if self._closed:
                return
            self._session.put(
                self._key,
                b"",
                attachment=self._mark,
                allowed_destination=zenoh.Locality.SESSION_LOCAL,
            )

    def take(self) -> Received | None:
        """The newest sample not taken yet, waiting for one; None on a stop, or on a wake with
        no sample come since the last take."""
        handler = self._sub.handler
        sample: zenoh.Sample | None
        try:  # the signal may land anywhere in the block, not only in `recv`
            with self._stop.interrupting():
                if self._stop:
                    return None
                sample = handler.recv()
        except StopInterrupt:
            return None
        newest: zenoh.Sample | None = None
        for taken in range(1, self.RING + 1):  # a ring's worth: a flood cannot hold the loop
            if not self._is_wake(sample):
                if newest is not None:
                    self.overwritten += 1
                newest = sample
            if taken == self.RING:
                self.ring_full += 1
                break
            sample = handler.try_recv()
            if sample is None:
                break
        return None if newest is None else received(newest)

    def _is_wake(self, sample: zenoh.Sample) -> bool:
        attachment = sample.attachment  # copied only when it is a mark's size
        mark = self._mark
        return (
            attachment is not None
            and len(attachment) == len(mark)
            and attachment.to_bytes() == mark
        )

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._sub.undeclare()


class LatestByKey(Generic[T]):
    """The newest item of each key; `take_all` waits until at least one key has one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._items: dict[str, T] = {}
        self.overwritten = 0

    def push(self, key: str, item: T) -> None:
        with self._cond:
            if key in self._items:
                self.overwritten += 1
            self._items[key] = item
            self._cond.notify()

    def wait_any(self, timeout: float) -> bool:
        """Wait (at most `timeout` s) until some key has an item; whether one has."""
        with self._cond:
            return self._cond.wait_for(lambda: bool(self._items), timeout)

    def take_all(self, timeout: float) -> dict[str, T]:
        with self._cond:
            if not self._items:
                self._cond.wait(timeout)
            items, self._items = self._items, {}
            return items

    def wait_for(self, predicate: Callable[[dict[str, T]], bool], timeout: float) -> None:
        """Wait (at most `timeout` s) until `predicate` holds on the pending items."""
        with self._cond:
            self._cond.wait_for(lambda: predicate(self._items), timeout)


class BoundedFifo(Generic[T]):
    """Every item in order, up to `capacity` items and `max_bytes` bytes (`size(item)` each;
    no byte bound without `size`); beyond either, new items are dropped and counted."""

    def __init__(
        self,
        capacity: int,
        *,
        max_bytes: int | None = None,
        size: Callable[[T], int] | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        if max_bytes is not None and (max_bytes < 1 or size is None):
            raise ValueError("a byte bound needs max_bytes >= 1 and a size function")
        self.capacity = capacity
        self.max_bytes = max_bytes
        self._size = size
        self._cond = threading.Condition()
        self._items: deque[T] = deque()
        self._wanted = 1
        self.bytes = 0
        """bytes queued now"""
        self.dropped = 0

    def push(self, item: T) -> bool:
        """Queue `item`; False if it was dropped (the FIFO was full)."""
        nbytes = 0 if self._size is None else self._size(item)
        with self._cond:
            full = len(self._items) >= self.capacity
            if self.max_bytes is not None and self.bytes + nbytes > self.max_bytes:
                full = True
            if full:
                self.dropped += 1
                return False
            self._items.append(item)
            self.bytes += nbytes
            if len(self._items) >= self._wanted:
                self._cond.notify()
            return True

    def count_drop(self) -> None:
        """Count an item its producer dropped before pushing it (e.g. oversized)."""
        with self._cond:
            self.dropped += 1

    def drain(self, timeout: float = 0.0, at_least: int = 1) -> list[T]:
        """Everything queued; waits up to `timeout` s for `at_least` items when fewer are
        queued (the waiter is woken once, not once per item: the lockstep world waits for
        one command per agent)."""
        with self._cond:
            if len(self._items) < at_least and timeout > 0:
                self._wanted = max(1, at_least)
                try:
                    self._cond.wait(timeout)
                finally:
                    self._wanted = 1
            items = list(self._items)
            self._items.clear()
            self.bytes = 0
            return items


class HandedOverTwice:
    """Tells a sample handed over a second time while two subscribers that both match its key
    overlap (one replaces the other: the new one is declared before the old one goes, so that
    nothing is missed). A sample is told by its timestamp (a router stamps every sample it
    routes, and the same sample has the same one in every subscriber), or by its key and
    bytes when it has none."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._until = 0.0
        self._seen: set[tuple[str, object]] = set()
        self.count = 0
        """samples seen twice, so far"""

    def expect(self, seconds: float) -> None:
        """Samples may come twice for the next `seconds` s."""
        with self._lock:
            self._until = time.monotonic() + seconds

    def seen(self, key: str, sample: zenoh.Sample) -> bool:
        """True if `sample` was handed over already (then drop it: it is kept once)."""
        if not self._until:
            return False
        stamp = sample.timestamp
        ident: object = str(stamp) if stamp is not None else sample.payload.to_bytes()
        with self._lock:
            if time.monotonic() > self._until:
                self._until = 0.0
                self._seen.clear()
                return False
            if (key, ident) in self._seen:
                self.count += 1
                return True
            self._seen.add((key, ident))
            return False


def payload_size(sample: Received) -> int:
    return len(sample.payload)


class _KeyFifo:
    """One key's samples, bounded in items and bytes (FairInbox holds the lock)."""

    __slots__ = ("bytes", "capacity", "items", "max_bytes")

    def __init__(self, capacity: int, max_bytes: int) -> None:
        self.items: deque[Received] = deque()
        self.bytes = 0
        self.capacity = capacity
        self.max_bytes = max_bytes


class FairInbox:
    """Received samples in one FIFO per known key (`per_key` items, `per_key_bytes` bytes
    each) and one shared FIFO (`other_capacity` items, as many bytes) for any other key. A
    full FIFO drops its oldest samples for the new one: the newest is what a receiver of
    commands wants. Drops are counted per key (`dropped`; None for the shared FIFO), and
    payloads over their key's limit apart (`oversized`), never silently.

    `drain(timeout, at_least)` returns everything queued, key by key in arrival order within a
    key, waiting until `at_least` samples are queued in all (as `BoundedFifo.drain`)."""

    def __init__(
        self,
        known_keys: Iterable[str],
        *,
        per_key: int,
        per_key_bytes: int,
        other_capacity: int,
        max_payload: Callable[[str], int],
    ) -> None:
        if per_key < 1 or per_key_bytes < 1 or other_capacity < 1:
            raise ValueError("capacities must be at least 1")
        self._fifos: dict[str | None, _KeyFifo] = {
            key: _KeyFifo(per_key, per_key_bytes) for key in known_keys
        }
        self._known = frozenset(self._fifos)
        """the keys given at construction (`close_key` leaves them)"""
        self._closing: dict[str | None, _KeyFifo] = {}
        """closed keys' FIFOs that still hold samples, until the next drain"""
        self._fifos[None] = _KeyFifo(other_capacity, per_key_bytes)
        self._max_payload = max_payload
        self._cond = threading.Condition()
        self._ready: dict[str | None, None] = {}
        """keys with something queued, in the order they got it (a dict keeps order)"""
        self._queued = 0
        self._wanted = 1
        self._dropped: Counter[str | None] = Counter()
        self._oversized: Counter[str | None] = Counter()
        self._arrived: Counter[str | None] = Counter()
        self.losses = 0
        """samples dropped so far, full FIFOs and oversized alike: a reader sees with one int
        whether `dropped` or `oversized` changed"""
        self.twice = HandedOverTwice()
        """samples handed over twice while subscribers overlap: one kept"""

    # zenoh's threads add to the counts while the main loop reads them: each is read as a copy
    # taken under the lock (iterating the live Counter while a new key comes in fails).

    @property
    def dropped(self) -> Counter[str | None]:
        """Samples dropped because their FIFO was full, per key (None: the shared FIFO)."""
        with self._cond:
            return Counter(self._dropped)

    @property
    def oversized(self) -> Counter[str | None]:
        """Samples dropped unread because their payload was over their key's limit."""
        with self._cond:
            return Counter(self._oversized)

    @property
    def arrived(self) -> Counter[str | None]:
        """Samples handed over per key (None: the shared FIFO), whatever became of them."""
        with self._cond:
            return Counter(self._arrived)

    def open_key(self, key: str, capacity: int, max_bytes: int) -> None:
        """Give `key` a FIFO of its own from now on (`capacity` items, `max_bytes` bytes), if it
        has none yet: a key known only at run time (an agent host's)."""
        if capacity < 1 or max_bytes < 1:
            raise ValueError("capacities must be at least 1")
        with self._cond:
            if key not in self._fifos:
                closing = self._closing.pop(key, None)
                self._fifos[key] = _KeyFifo(capacity, max_bytes) if closing is None else closing

    def close_key(self, key: str) -> None:
        """Take back the FIFO `open_key` gave `key`: what it holds is still drained, what comes
        later goes to the shared FIFO."""
        with self._cond:
            fifo = self._fifos.get(key)
            if fifo is not None and key not in self._known:
                if fifo.items:
                    self._closing[key] = fifo
                del self._fifos[key]

    def slot_of(self, key: str) -> str | None:
        """The FIFO `key` goes to: its own, or None (the shared one)."""
        return key if key in self._fifos else None

    def push_sample(self, sample: zenoh.Sample) -> None:
        """zenoh's callback: drop an oversized payload before copying it, queue the rest."""
        key = str(sample.key_expr)
        if self.twice.seen(key, sample):
            return
        if len(sample.payload) > self._max_payload(key):
            slot = self.slot_of(key)
            with self._cond:
                self._arrived[slot] += 1
                self._oversized[slot] += 1
                self.losses += 1
            return
        self.push(received(sample))

    def push(self, item: Received) -> None:
        slot = self.slot_of(item.key)
        nbytes = len(item.payload)
        with self._cond:
            self._arrived[slot] += 1
            fifo = self._fifos[slot]
            if nbytes > fifo.max_bytes:
                self._dropped[slot] += 1
                self.losses += 1
                return
            while fifo.items and (
                len(fifo.items) >= fifo.capacity or fifo.bytes + nbytes > fifo.max_bytes
            ):
                old = fifo.items.popleft()
                fifo.bytes -= len(old.payload)
                self._queued -= 1
                self._dropped[slot] += 1
                self.losses += 1
            fifo.items.append(item)
            fifo.bytes += nbytes
            self._queued += 1
            self._ready[slot] = None
            if self._queued >= self._wanted:
                self._cond.notify()

    def queued_bytes(self) -> int:
        with self._cond:
            return sum(f.bytes for f in (*self._fifos.values(), *self._closing.values()))

    def drain(self, timeout: float = 0.0, at_least: int = 1) -> list[Received]:
        with self._cond:
            if self._queued < at_least and timeout > 0:
                self._wanted = max(1, at_least)
                try:
                    self._cond.wait(timeout)
                finally:
                    self._wanted = 1
            out: list[Received] = []
            for slot in self._ready:
                fifo = self._fifos[slot] if slot in self._fifos else self._closing[slot]
                out.extend(fifo.items)
                fifo.items.clear()
                fifo.bytes = 0
            self._ready.clear()
            self._closing.clear()
            self._queued = 0
            return out
