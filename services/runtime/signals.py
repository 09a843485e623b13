"""SIGINT and SIGTERM as a stop flag, so that every process leaves its loop and closes its zenoh
session (docs/INTERFACES.md §1: a session left open can hang the interpreter at exit)."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopInterrupt(Exception):
    """Raised by a stop signal into the main thread's wait within `StopFlag.interrupting`."""


class StopFlag:
    """Set by a signal (or by the program); loops poll `is_set()` or `wait(timeout)`."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal: int | None = None
        """the signal that set the flag, if one did"""
        self._interrupting = False

    @contextmanager
    def interrupting(self) -> Iterator[None]:
        """Within the block (on the main thread), a stop signal also raises StopInterrupt:
        for a wait without a timeout that runs the signal handlers while it blocks (a zenoh
        channel's `recv`). The caller checks the flag inside the block, before it waits."""
        self._interrupting = True
        try:
            yield
        finally:
            self._interrupting = False

    def set(self) -> None:
        self._event.set()

    def is_set(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float) -> bool:
        """Sleep up to `timeout` s; True at once if the flag is (or becomes) set."""
        return self._event.wait(timeout)

    def __bool__(self) -> bool:
        return self._event.is_set()


_active: list[StopFlag] = []
"""The flags of the `stop_on_signals` blocks now open, innermost last (signals are
process-wide: a blocking call deep down can still see that one arrived)."""


def current_stop_flag() -> StopFlag | None:
    """The flag of the innermost `stop_on_signals` block, if any."""
    return _active[-1] if _active else None


@contextmanager
def stop_on_signals() -> Iterator[StopFlag]:
    """Within the block, SIGINT and SIGTERM set the returned flag instead of raising (and the
    GIL changes hands quickly: `quick_thread_handover`)."""
    quick_thread_handover()
    flag = StopFlag()

    def handler(signum: int, frame: FrameType | None) -> None:
        flag.signal = signum
        flag.set()
        if flag._interrupting:
            raise StopInterrupt(signum)

    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    _active.append(flag)
    try:
        yield flag
    finally:
        _active.remove(flag)
        for s, h in previous.items():
            signal.signal(s, h)


SWITCH_INTERVAL_S = 2e-4
"""The GIL hand-over interval of the zenoh processes (Python's default is 5 ms)."""


def quick_thread_handover() -> None:
    """zenoh runs each subscriber's callback on its own Python thread. While the main thread
    computes, a callback waits up to the interpreter's switch interval for the GIL, and with
    many subscribers those waits queue up (20 subscribers at 5 ms: 100 ms before the last
    observation is handed over). A 0.2 ms interval keeps the hand-over near the network's own
    latency."""
    sys.setswitchinterval(SWITCH_INTERVAL_S)


def exit_status(flag: StopFlag, normal: int = 0) -> int:
    """130 after SIGINT, 143 after SIGTERM (the shell's 128 + n), else `normal`."""
    return normal if flag.signal is None else 128 + flag.signal
