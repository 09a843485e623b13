"""The viewer's zenoh subscriptions, drained by one thread.

A zenoh callback runs Python on a network thread for every sample; at 1000 robots that is
20 000 status callbacks a second, each taking the interpreter lock from the thread that builds
the frames (measured: frames built fell to 4 a second). Here each subscriber has a ring
channel instead (zenoh keeps the newest `capacity` samples without running Python, dropping
the oldest: a viewer wants the newest picture, not a backlog), and one thread takes what is
there in batches.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import zenoh

from pursuit_msgs import keys

Handle = Callable[[str, bytes], None]
"""(key, payload)"""

RING_CAPACITY = {"map": 4, "state": 4, "events": 1024, "status": 8192}
"""Samples each ring keeps: the newest states; every robot's newest statuses; every event
(they come a few a second)."""
BATCH = 4096
"""Samples taken from one ring before looking at the others."""
IDLE_S = 0.002
"""Pause when every ring is empty (the latency this adds is far below a frame)."""


class Intake:
    """Subscribes to the map, state, events and statuses of `world`; `run` drains them into
    the handlers until `stop` is set; `close` undeclares."""

    def __init__(self, session: zenoh.Session, world: str, handlers: dict[str, Handle]) -> None:
        exprs = {
            "map": keys.map_key(world),
            "state": keys.state_key(world),
            "events": keys.events_key(world),
            "status": keys.all_status_keys(world),
        }
        self._subs = [
            (
                session.declare_subscriber(expr, zenoh.handlers.RingChannel(RING_CAPACITY[kind])),
                handlers[kind],
            )
            for kind, expr in exprs.items()
        ]

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            taken = 0
            for subscriber, handle in self._subs:
                for _ in range(BATCH):
                    sample = subscriber.try_recv()
                    if sample is None:
                        break
                    handle(str(sample.key_expr), sample.payload.to_bytes())
                    taken += 1
            if not taken:
                stop.wait(IDLE_S)

    def close(self) -> None:
        for subscriber, _ in self._subs:
            subscriber.undeclare()
