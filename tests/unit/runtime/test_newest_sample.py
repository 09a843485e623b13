"""`NewestSample` over a real zenoh router on loopback: the newest sample wins and the ones it
replaced are counted, a wake returns None only when no sample came, a sample from elsewhere is
never taken for a wake (whatever it carries), and a stop signal ends a wait that has no
timeout."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator

import pytest
import zenoh

from services.runtime.mailbox import NewestSample
from services.runtime.signals import StopFlag, stop_on_signals
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)
from tests.support.bus import client_config

KEY = "pursuit/test/robot/r0/obs"


@pytest.fixture
def sessions() -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    """(the taker's session: a router; a peer's client session of it)."""
    endpoint = loopback_endpoint(free_tcp_port())
    router = zenoh.open(build_config(ZenohOptions(mode="router", listen=(endpoint,))))
    try:
        with zenoh.open(client_config(endpoint)) as peer:
            yield router, peer
    finally:
        router.close()


def _settled(inbox: NewestSample, peer: zenoh.Session) -> None:
    """Wait until the peer's puts reach the inbox (the subscription is known to it)."""
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        peer.put(KEY, b"probe")
        time.sleep(0.05)
        got = inbox.take()
        if got is not None and got.payload == b"probe":
            inbox.overwritten = 0
            return
    raise AssertionError("the peer's puts never arrived")


ARRIVE_S = 0.3
"""time for a peer's puts to reach the inbox's ring (they take well under 1 ms on loopback)"""


@pytest.fixture
def settled(
    sessions: tuple[zenoh.Session, zenoh.Session],
) -> Iterator[tuple[NewestSample, zenoh.Session]]:
    """(an inbox on the router that the peer's puts reach, the peer), the inbox closed after."""
    router, peer = sessions
    inbox = NewestSample(router, KEY, StopFlag())
    _settled(inbox, peer)
    yield inbox, peer
    inbox.close()


@pytest.mark.parametrize(
    ("sent", "unread", "full"),
    [(5, 4, 0), (NewestSample.RING + 4, NewestSample.RING - 1, 1)],
    ids=["some", "more than the ring holds"],
)
def test_the_newest_sample_is_taken_and_the_others_counted_or_flagged(
    settled: tuple[NewestSample, zenoh.Session], sent: int, unread: int, full: int
) -> None:
    """The ones the ring still holds are counted unread; when zenoh's ring dropped its oldest
    (not countable), the take is flagged instead."""
    inbox, peer = settled
    for k in range(sent):
        peer.put(KEY, f"obs {k}".encode())
    time.sleep(ARRIVE_S)
    got = inbox.take()
    assert got is not None and got.payload == f"obs {sent - 1}".encode() and got.key == KEY
    assert inbox.overwritten == unread and inbox.ring_full == full


def test_a_wake_returns_none_but_never_hides_a_sample(
    settled: tuple[NewestSample, zenoh.Session],
) -> None:
    inbox, peer = settled
    threading.Timer(0.2, inbox.wake).start()
    assert inbox.take() is None  # woken while waiting
    peer.put(KEY, b"obs")
    time.sleep(ARRIVE_S)
    inbox.wake()  # after the sample: the sample is still taken
    got = inbox.take()
    assert got is not None and got.payload == b"obs" and inbox.overwritten == 0


def test_a_sample_from_elsewhere_is_not_a_wake_whatever_it_carries(
    settled: tuple[NewestSample, zenoh.Session],
) -> None:
    inbox, peer = settled
    # What a wake looks like, but without this process's secret: taken as a sample (and the
    # caller then rejects it as it rejects any payload that does not decode).
    peer.put(KEY, b"", attachment=b"\x00" * 16)
    got = inbox.take()
    assert got is not None and got.payload == b""


def test_a_stop_signal_ends_a_wait_without_timeout(
    sessions: tuple[zenoh.Session, zenoh.Session],
) -> None:
    router, _ = sessions
    with stop_on_signals() as stop:
        inbox = NewestSample(router, KEY, stop)
        threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()
        started = time.monotonic()
        assert inbox.take() is None
        assert stop and stop.signal == signal.SIGTERM
        assert time.monotonic() - started < 5.0
        assert inbox.take() is None  # a stopped flag: no wait at all
        inbox.close()


def test_a_stop_signal_anywhere_in_the_wait_ends_it_without_an_error(
    sessions: tuple[zenoh.Session, zenoh.Session], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The signal lands while the flag is checked, before `recv`: the handler's
    StopInterrupt is raised there, and still ends the take with None."""
    router, _ = sessions

    def signalled(flag: StopFlag) -> bool:
        os.kill(os.getpid(), signal.SIGINT)
        return flag.is_set()

    with stop_on_signals() as stop:
        inbox = NewestSample(router, KEY, stop)
        monkeypatch.setattr(StopFlag, "__bool__", signalled)
        assert inbox.take() is None
        monkeypatch.undo()
        assert stop.signal == signal.SIGINT
        inbox.close()


def test_a_stop_set_before_the_wait_does_not_wait(
    sessions: tuple[zenoh.Session, zenoh.Session],
) -> None:
    router, _ = sessions
    stop = StopFlag()
    stop.set()
    inbox = NewestSample(router, KEY, stop)
    assert inbox.take() is None
    inbox.close()
