"""Shared fixtures: free loopback ports, child processes that are always stopped, a zenoh
client session that is always closed (`Observer`), and a check for processes left behind.
The helpers behind them live in tests/support/processes.py."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from services.runtime.children import Children
from services.runtime.zenoh_config import free_tcp_port, loopback_endpoint
from tests.support.processes import Observers, Procs, processes_matching, wait_until


@pytest.fixture
def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on."""
    return free_tcp_port()


@pytest.fixture
def procs(tmp_path: Path, free_port: int) -> Iterator[Procs]:
    """Every process started through this fixture is stopped (process group killed) at the
    end of the test, whatever happens; then no process may still mention the test's port
    (`free_port`, which the `endpoint` fixture uses): nothing was left behind."""
    logs = tmp_path / "logs"
    logs.mkdir()
    with Children(grace=3.0) as children:
        yield Procs(children, logs)
    tag = f"127.0.0.1:{free_port}"
    assert wait_until(lambda: not processes_matching(tag), 10.0), (
        f"left behind: {processes_matching(tag)}"
    )


@pytest.fixture
def endpoint(free_port: int) -> str:
    return loopback_endpoint(free_port)


@pytest.fixture
def observers(endpoint: str) -> Iterator[Observers]:
    """`observers.connect()` watches the world at `endpoint`; closed at the end."""
    opened = Observers(endpoint)
    try:
        yield opened
    finally:
        opened.close()
