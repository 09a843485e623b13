"""The transport alone: zenoh round trips between Python processes that do no other work, the
floor under every figure of `pursuit bench loop`.

- `round_trip`: one process puts a ping, another answers it with a pong; from the first's put
  to its receipt of the pong.
- `fan_out`: one process puts a message to each of several echo processes (one key each), and
  each answers with a reply of a given size: a lockstep tick of a world and its agent
  processes with the messages of a real run and none of the work. Its rounds/s bound the
  lockstep ticks/s of any design that sends those messages between those processes, and the
  latency of its replies (from the round's first put) the loop latency.

Every echo is its own process on tcp/127.0.0.1, answering from its main thread, which takes
the pings as an agent takes its observations (`NewestSample`), or, for the round trip, also
from the zenoh callback itself.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from services.bench.process_stats import cpu_seconds
from services.runtime.children import Children
from services.runtime.latency import latency_figures
from services.runtime.mailbox import NewestSample
from services.runtime.signals import StopFlag
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)

ROUND_BYTES = 8
"""the round's number, at the head of every ping and its pong"""


def ping_key(index: int) -> str:
    return f"bench/ping/{index}"


def pong_key(index: int) -> str:
    return f"bench/pong/{index}"


def echo_main(endpoint: str, from_loop: bool, index: int, reply_bytes: int) -> int:
    """The far end of ping `index`: answer every ping with a pong of its round number and,
    after it, the ping's own bytes (`reply_bytes` < 1) or padding to `reply_bytes` bytes."""
    config = build_config(ZenohOptions(mode="client", connect=(endpoint,)))
    pad = b" " * max(0, reply_bytes - ROUND_BYTES)

    def reply(ping: bytes) -> bytes:
        return ping if reply_bytes < 1 else ping[:ROUND_BYTES] + pad

    with zenoh.open(config) as session:
        pong = session.declare_publisher(pong_key(index), express=True)
        token = session.liveliness().declare_token(f"bench/alive/echo/{index}")
        if not from_loop:
            with session.declare_subscriber(
                ping_key(index), lambda s: pong.put(reply(s.payload.to_bytes()))
            ):
                while token is not None:
                    time.sleep(1.0)
        inbox = NewestSample(session, ping_key(index), StopFlag())
        while token is not None:
            item = inbox.take()
            if item is None:
                continue
            if item.payload == b"stop":
                return 0
            pong.put(reply(item.payload))
        return 0


class _Pongs:
    """The arrival times of the pongs of the current round (older rounds' are dropped)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._round = -1
        self._times: list[float] = []

    def start(self, number: int) -> None:
        with self._cond:
            self._round, self._times = number, []

    def push(self, payload: bytes) -> None:
        now = time.perf_counter()
        with self._cond:
            if int.from_bytes(payload[:ROUND_BYTES], "little") == self._round:
                self._times.append(now)
                self._cond.notify()

    def wait(self, count: int, timeout: float) -> list[float]:
        with self._cond:
            self._cond.wait_for(lambda: len(self._times) >= count, timeout)
            return list(self._times)


@dataclass(frozen=True)
class FanOut:
    rounds_per_s: float
    """complete rounds (every reply in) per wall s"""
    reply: dict[str, Any]
    """latency figures (ms) of every reply, from the round's first put"""
    last: dict[str, Any]
    """latency figures (ms) of each round's last reply"""
    lost: int
    """rounds that timed out without every reply"""
    cpu_per_round_s: float
    """CPU s of every process (the echoes and the sender, with its zenoh threads) a round put,
    complete or lost"""


def fan_out(
    seconds: float,
    pings: Sequence[bytes],
    reply_bytes: int = 0,
    *,
    from_loop: bool = True,
) -> FanOut:
    """`len(pings)` echo processes; for `seconds`, rounds of: put ping i (after the round's
    number) to echo i, one after another, then wait for every pong (replies of `reply_bytes`
    bytes; < 1: the ping's own)."""
    endpoint = loopback_endpoint(free_tcp_port())
    config = build_config(ZenohOptions(mode="router", listen=(endpoint,)))
    count = len(pings)
    pongs = _Pongs()
    alive: set[str] = set()
    up = threading.Condition()

    def on_alive(sample: zenoh.Sample) -> None:
        with up:
            alive.add(str(sample.key_expr))
            up.notify()

    with zenoh.open(config) as session, Children(grace=2.0) as children:
        subs = [
            session.declare_subscriber("bench/pong/*", lambda s: pongs.push(s.payload.to_bytes())),
            session.liveliness().declare_subscriber("bench/alive/echo/*", on_alive),
        ]
        puts = [session.declare_publisher(ping_key(i), express=True) for i in range(count)]
        echoes = [
            children.start(f"echo-{i}", [
                sys.executable, "-m", "services.bench.transport", "echo", endpoint,
                str(int(from_loop)), str(i), str(reply_bytes),
            ])
            for i in range(count)
        ]  # fmt: skip
        with up:
            if not up.wait_for(lambda: len(alive) >= count, 60.0):
                missing = count - len(alive)
                raise RuntimeError(f"{missing} of {count} echo processes did not come up")
        time.sleep(0.2)
        replies: list[float] = []
        lasts: list[float] = []
        lost = rounds = 0
        number = 0
        cpu0 = _cpu_of(echoes)
        started = time.perf_counter()
        end = started + seconds
        while time.perf_counter() < end:
            number += 1
            head = number.to_bytes(ROUND_BYTES, "little")
            pongs.start(number)
            sent = time.perf_counter()
            for put, ping in zip(puts, pings, strict=True):
                put.put(head + ping)
            got = pongs.wait(count, 1.0)
            if len(got) < count:
                lost += 1
                continue
            rounds += 1
            if number > 10:  # the first rounds warm the connections up
                replies.extend(t - sent for t in got)
                lasts.append(max(got) - sent)
        elapsed = time.perf_counter() - started
        cpu = _cpu_of(echoes) - cpu0
        for put in puts:
            put.put(b"stop")
        for sub in subs:
            sub.undeclare()
    return FanOut(
        rounds / elapsed,
        latency_figures(replies),
        latency_figures(lasts),
        lost,
        cpu / max(1, number),
    )


def _cpu_of(echoes: Sequence[Any]) -> float:
    """CPU s so far of this process and of the `echoes` (child processes)."""
    return time.process_time() + sum(cpu_seconds(e.pid) or 0.0 for e in echoes)


def round_trip(seconds: float, from_loop: bool) -> dict[str, Any]:
    """Latency figures (ms) of a ping answered by one echo process with the same bytes."""
    return fan_out(seconds, [b"ping"], from_loop=from_loop).reply


if __name__ == "__main__":
    if len(sys.argv) == 6 and sys.argv[1] == "echo":
        _, _, endpoint, loop, index, size = sys.argv
        sys.exit(echo_main(endpoint, bool(int(loop)), int(index), int(size)))
    usage = "usage: python -m services.bench.transport echo ENDPOINT FROM_LOOP INDEX BYTES"
    print(usage, file=sys.stderr)
    sys.exit(2)
