"""Thread-safe hand-over points between zenoh callbacks and a process's main loop.

zenoh calls a subscriber's callback on its own thread. A callback here only copies the sample's
key and bytes into one of these and returns: it never decodes, never waits, never blocks the
network thread. The main loop takes what arrived, with a timeout so that it can also watch its
stop flag.

- `LatestSlot`: a ring of one. An agent wants the newest observation only; an older one that was
  never read is overwritten (and counted).
- `LatestByKey`: one such slot per key (an agent host serving many robots).
- `BoundedFifo`: keeps every item in arrival order up to a capacity, then drops the newest and
  counts it (the world's command inbox). zenoh's own `FifoChannel` blocks the network thread
  when full instead, which would let a flood of commands stall the world's observations.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Generic, NamedTuple, TypeVar

import zenoh

T = TypeVar("T")


class Received(NamedTuple):
    """A sample as the main loop sees it."""

    key: str
    payload: bytes
    wall: float
    """time.monotonic() when the callback ran, s"""
    put: bool = True
    """False for a DELETE sample (a liveliness token that went away)."""


def received(sample: zenoh.Sample) -> Received:
    return Received(
        str(sample.key_expr),
        sample.payload.to_bytes(),
        time.monotonic(),
        sample.kind == zenoh.SampleKind.PUT,
    )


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
    """Every item in order, up to `capacity`; beyond it new items are dropped and counted."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        self.capacity = capacity
        self._cond = threading.Condition()
        self._items: deque[T] = deque()
        self._wanted = 1
        self.dropped = 0

    def push(self, item: T) -> None:
        with self._cond:
            if len(self._items) >= self.capacity:
                self.dropped += 1
                return
            self._items.append(item)
            if len(self._items) >= self._wanted:
                self._cond.notify()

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
            return items
