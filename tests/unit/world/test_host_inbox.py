"""The world's inbox for agent hosts' CommandBatches: a FIFO of its own per host that drives
robots (`FairInbox.open_key`), taken back when the host drives none (`close_key`) without
losing what it holds."""

from __future__ import annotations

import threading
import time

from pursuit_msgs import keys
from pursuit_msgs.codec import max_bytes_for_key
from services.runtime.mailbox import FairInbox, Received

H0, H1 = keys.host_cmd_key("default", "h0"), keys.host_cmd_key("default", "h1")


def batch(key: str, n: int) -> Received:
    return Received(key, b'{"commands":[]}' + b" " * n, 0.0)


def inbox() -> FairInbox:
    return FairInbox(
        [keys.cmd_key("default", "r0")],
        per_key=4,
        per_key_bytes=4096,
        other_capacity=2,
        max_payload=max_bytes_for_key,
    )


def test_a_flood_on_one_hosts_key_drops_none_of_another_hosts_batches() -> None:
    fifo = inbox()
    fifo.open_key(H0, 3, 1 << 20)
    fifo.open_key(H1, 3, 1 << 20)
    for k in range(100):
        fifo.push(batch(H0, k))
    fifo.push(batch(H1, 7))
    drained = fifo.drain()
    assert [len(s.payload) for s in drained if s.key == H1] == [15 + 7]
    assert [len(s.payload) - 15 for s in drained if s.key == H0] == [97, 98, 99]
    assert fifo.dropped[H0] == 97 and fifo.dropped[H1] == 0


def test_a_closed_hosts_batches_are_still_drained_and_later_ones_share_the_fifo() -> None:
    fifo = inbox()
    fifo.open_key(H0, 3, 1 << 20)
    fifo.push(batch(H0, 1))
    fifo.close_key(H0)
    fifo.close_key(keys.cmd_key("default", "r0"))  # a robot's key stays its own
    assert fifo.slot_of(H0) is None
    assert fifo.slot_of(keys.cmd_key("default", "r0")) is not None
    fifo.push(batch(H0, 2))  # to the shared FIFO now
    assert [len(s.payload) - 15 for s in fifo.drain()] == [1, 2]
    assert fifo.queued_bytes() == 0
    # Opened again before a drain: what the closed FIFO held is kept.
    fifo.open_key(H1, 3, 1 << 20)
    fifo.push(batch(H1, 3))
    fifo.close_key(H1)
    fifo.open_key(H1, 3, 1 << 20)
    fifo.push(batch(H1, 4))
    assert [len(s.payload) - 15 for s in fifo.drain()] == [3, 4]


def test_its_counts_can_be_read_while_zenohs_threads_add_keys_to_them() -> None:
    # The world's loop reads the running counts while commands of robots it has not heard
    # yet come in on zenoh's threads (100 agents joining): each read is a copy.
    robots = [keys.cmd_key("default", f"r{i}") for i in range(3000)]
    fifo = FairInbox(
        robots, per_key=4, per_key_bytes=4096, other_capacity=2, max_payload=max_bytes_for_key
    )
    done, reading = threading.Event(), threading.Event()

    def push() -> None:
        reading.wait(10)
        for k, key in enumerate(robots):
            fifo.push(Received(key, b"{}", 0.0))
            if k % 50 == 0:
                time.sleep(0)  # let the reader in: 3000 pushes fit in one GIL switch interval
        done.set()

    thread = threading.Thread(target=push)
    thread.start()
    reading.set()
    reads = 0
    while not done.is_set():
        for counts in (fifo.arrived, fifo.dropped, fifo.oversized):
            for _key, _n in counts.items():
                pass
        reads += 1
    thread.join()
    assert reads > 0
    assert sum(fifo.arrived.values()) == len(robots)
