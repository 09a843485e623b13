"""Shared fixtures: free loopback ports, child processes that are always stopped, a zenoh
client session that is always closed, and a check for processes left behind."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from services.procs import Child, Children, pursuit_argv
from services.zenoh_config import free_tcp_port, loopback_endpoint

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on."""
    return free_tcp_port()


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
                **({} if stop_signal is None else {"stop_signal": stop_signal}),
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


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    """Every process started through this fixture is stopped (process group killed) at the
    end of the test, whatever happens."""
    logs = tmp_path / "logs"
    logs.mkdir()
    with Children(grace=3.0) as children:
        yield Procs(children, logs)


@pytest.fixture
def endpoint(free_port: int) -> str:
    return loopback_endpoint(free_port)
