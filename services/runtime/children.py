"""Child processes that cannot outlive their parent: the launcher's and the tests'.

Each child runs in its own session and process group (`start_new_session`), so a Ctrl-C in the
terminal reaches only the parent, which then stops the children in the order it wants (agents
first, the recorder last so that it can finish its file). On Linux each child also asks the
kernel for SIGTERM when its parent dies (`PR_SET_PDEATHSIG`), so even a SIGKILLed launcher
leaves nothing behind. `Children.__exit__` kills every group still alive, on every path.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from services.runtime.closing import ClosedOnExit

PR_SET_PDEATHSIG = 1


def pursuit_argv(*args: str) -> list[str]:
    """The command line of a `pursuit` subcommand run by this interpreter."""
    return [sys.executable, "-m", "services.cli", *args]


def _die_with_parent() -> Callable[[], None] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def preexec() -> None:  # runs in the child between fork and exec: keep it tiny
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)

    return preexec


@dataclass
class Child:
    name: str
    popen: subprocess.Popen[bytes]
    stop_signal: int = signal.SIGTERM

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def signal_group(self, sig: int) -> None:
        """Send `sig` to the child's whole process group (it and anything it started)."""
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.popen.pid, sig)


class Children(ClosedOnExit):
    """A set of child processes, each in its own process group; all stopped on exit."""

    def __init__(self, grace: float = 5.0) -> None:
        self.grace = grace
        self.items: list[Child] = []

    def start(
        self,
        name: str,
        argv: Sequence[str],
        *,
        stop_signal: int = signal.SIGTERM,
        stdout: IO[bytes] | int | None = None,
        stderr: IO[bytes] | int | None = None,
        env: dict[str, str] | None = None,
        cwd: Path | None = None,
    ) -> Child:
        popen = subprocess.Popen(
            list(argv),
            stdin=subprocess.DEVNULL,
            stdout=stdout,
            stderr=stderr,
            env=env,
            cwd=cwd,
            start_new_session=True,
            preexec_fn=_die_with_parent(),
        )
        child = Child(name, popen, stop_signal)
        self.items.append(child)
        return child

    def first_exited(self, among: Sequence[Child] | None = None) -> Child | None:
        for child in among if among is not None else self.items:
            if child.poll() is not None:
                return child
        return None

    def stop(self, children: Sequence[Child] | None = None, grace: float | None = None) -> None:
        """Ask each child to stop (its stop signal), wait up to `grace` s, then SIGKILL the
        groups of those still running. Groups are killed even when the leader already exited."""
        targets = list(self.items if children is None else children)
        for child in targets:
            if child.poll() is None:
                child.signal_group(child.stop_signal)
        deadline = time.monotonic() + (self.grace if grace is None else grace)
        for child in targets:
            remaining = max(0.0, deadline - time.monotonic())
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(timeout=remaining)
        for child in targets:
            child.signal_group(signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(timeout=2.0)

    def close(self) -> None:
        """Stop every child (`with Children() as children:` does it on any way out)."""
        self.stop()
