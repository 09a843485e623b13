"""Helpers for the tests that start processes: child `pursuit` processes that are always
stopped (`Procs`), zenoh observers of a world (`Observer`), waiting and looking for leftovers.
The fixtures that hand them out are in tests/conftest.py."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import zenoh

from pursuit_msgs import keys
from services.runtime.children import Child, Children, pursuit_argv
from services.runtime.zenoh_config import ZenohOptions, build_config

REPO = Path(__file__).resolve().parents[2]


def processes_matching(text: str) -> list[int]:
    """Pids of this user's processes whose command line contains `text`."""
    found = []
    me = os.getuid()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if entry.stat().st_uid != me:
                continue
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            status = (entry / "status").read_text()
        except OSError:
            continue
        if text in cmdline and "State:\tZ" not in status:
            found.append(int(entry.name))
    return found


def wait_until(predicate: Callable[[], bool], timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


@dataclass
class Procs:
    """`pursuit` subcommands as child processes, each logging to `logs/NAME.log`."""

    children: Children
    logs: Path
    started: list[Child] = field(default_factory=list)

    def start(self, name: str, *args: str, stop_signal: int | None = None) -> Child:
        log = (self.logs / f"{name}.log").open("wb")
        try:
            child = self.children.start(
                name,
                pursuit_argv(*args),
                stdout=log,
                stderr=log,
                cwd=REPO,
                stop_signal=signal.SIGTERM if stop_signal is None else stop_signal,
            )
        finally:
            log.close()
        self.started.append(child)
        return child

    def log(self, name: str) -> str:
        path = self.logs / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait(self, child: Child, timeout: float) -> int:
        """The child's exit status; fails the test (with its log) if it runs past `timeout`."""
        deadline = time.monotonic() + timeout
        while child.poll() is None:
            if time.monotonic() > deadline:
                log = self.log(child.name)
                pytest.fail(f"{child.name} still running after {timeout} s:\n{log}")
            time.sleep(0.05)
        return int(child.poll() or 0)

    def stop(self, *children: Child) -> None:
        self.children.stop(list(children) if children else None)


class Observer:
    """A zenoh client that watches one world: every Event, the newest WorldState, the
    AgentStatus messages per robot, and liveliness tokens. Thread-safe readers."""

    def __init__(self, session: zenoh.Session, world: str = keys.DEFAULT_WORLD) -> None:
        self.session = session
        self._lock = threading.Lock()
        self.events: list[dict[str, Any]] = []
        self.state: dict[str, Any] | None = None
        self.states = 0
        self.statuses: dict[str, int] = {}
        self._subs = [
            session.declare_subscriber(keys.events_key(world), self._on_event),
            session.declare_subscriber(keys.state_key(world), self._on_state),
            session.declare_subscriber(keys.all_status_keys(world), self._on_status),
        ]

    def _on_event(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.events.append(json.loads(sample.payload.to_bytes()))

    def _on_state(self, sample: zenoh.Sample) -> None:
        state = json.loads(sample.payload.to_bytes())
        with self._lock:
            self.state = state
            self.states += 1

    def _on_status(self, sample: zenoh.Sample) -> None:
        rid = keys.robot_id_of(str(sample.key_expr)) or "?"
        with self._lock:
            self.statuses[rid] = self.statuses.get(rid, 0) + 1

    def find(self, kind: str, robot_id: str | None = None) -> list[dict[str, Any]]:
        with self._lock:
            return [
                e
                for e in self.events
                if e["kind"] == kind and (robot_id is None or e["robot_id"] == robot_id)
            ]

    def wait_event(self, kind: str, robot_id: str | None = None, timeout: float = 30.0) -> float:
        """Wall time (time.monotonic) at which such an event was first seen; fails after
        `timeout` s."""
        if not wait_until(lambda: bool(self.find(kind, robot_id)), timeout, 0.01):
            pytest.fail(f"no {kind} event for {robot_id} within {timeout} s: {self.events}")
        return time.monotonic()

    def wait_ticking(self, timeout: float = 60.0) -> None:
        """Until the world publishes states past tick 0 (it has started stepping)."""
        if not wait_until(lambda: self.tick() > 0, timeout, 0.01):
            pytest.fail(f"the world did not start stepping within {timeout} s")

    def tick(self) -> int:
        with self._lock:
            return -1 if self.state is None else int(self.state["tick"])

    def robot(self, robot_id: str) -> dict[str, Any]:
        with self._lock:
            if self.state is None:
                pytest.fail("no WorldState received")
            return next(r for r in self.state["robots"] if r["id"] == robot_id)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


class Observers:
    """Opens Observers on demand (a client session can only open once a router listens, so
    a test connects after starting its world) and closes them all at the end."""

    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self._open: list[tuple[zenoh.Session, Observer]] = []

    def connect(self, world: str = keys.DEFAULT_WORLD) -> Observer:
        config = build_config(ZenohOptions(mode="client", connect=(self.endpoint,)))
        deadline = time.monotonic() + 30.0
        while True:
            try:
                session = zenoh.open(config)
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        observer = Observer(session, world)
        self._open.append((session, observer))
        return observer

    def close(self) -> None:
        for session, observer in self._open:
            observer.close()
            session.close()
