"""Two hosts made of two network namespaces joined by a veth pair (a private /30 assigned inside
the namespaces only): the router and the world on one, an agent host on the other, talking over
the veth link only. The lockstep run captures the goal exactly as `pursuit sim` does.

Needs root and iproute2 (`ip netns`); skipped, with the reason, where either is missing.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import pytest

from services.runtime.children import Child, Children, pursuit_argv
from tests.support.processes import REPO

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"
PORT = 7447  # each namespace has its own ports: the default is free there


class Hosts(NamedTuple):
    world_ns: str
    agents_ns: str
    world_ip: str
    agents_ip: str
    agents_link: str


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


def _why_not() -> str | None:
    if shutil.which("ip") is None:
        return "iproute2's `ip` is not installed"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"pursuit-probe-{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except (subprocess.CalledProcessError, OSError) as exc:
        return f"`ip netns add` is not permitted here: {exc}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=10)
    return None


@contextmanager
def two_hosts() -> Iterator[Hosts]:
    """Namespaces A and B, veth A<->B with 10.251.N.1/30 and .2/30; removed on every path."""
    tag = os.getpid() % 10_000
    subnet = f"10.251.{tag % 250}"
    hosts = Hosts(f"pursuit-a-{tag}", f"pursuit-b-{tag}", f"{subnet}.1", f"{subnet}.2",
                  f"pvb{tag}")  # fmt: skip
    made: list[str] = []
    try:
        for ns in (hosts.world_ns, hosts.agents_ns):
            _ip("netns", "add", ns)
            made.append(ns)
        a, b = f"pva{tag}", hosts.agents_link
        _ip("link", "add", a, "netns", hosts.world_ns, "type", "veth", "peer", "name", b,
            "netns", hosts.agents_ns)  # fmt: skip
        for ns, dev, ip in (
            (hosts.world_ns, a, hosts.world_ip),
            (hosts.agents_ns, b, hosts.agents_ip),
        ):
            _ip("-n", ns, "addr", "add", f"{ip}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield hosts
    finally:
        for ns in made:  # deleting a namespace deletes its end of the veth, and so the pair
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


def in_ns(ns: str, *args: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *pursuit_argv(*args)]


def link_bytes(hosts: Hosts) -> int:
    """Bytes received plus sent on the agents' end of the veth."""
    out = subprocess.run(
        ["ip", "-n", hosts.agents_ns, "-s", "link", "show", hosts.agents_link],
        check=True, capture_output=True, text=True, timeout=10,
    ).stdout  # fmt: skip
    numbers = [int(n) for n in re.findall(r"^\s+(\d+)\s+\d+", out, re.M)]
    return sum(numbers[:2])


@pytest.mark.e2e
@pytest.mark.timeout(180)
def test_world_and_agents_on_two_hosts_capture_as_pursuit_sim(tmp_path: Path) -> None:
    reason = _why_not()
    if reason is not None:
        pytest.skip(reason)
    sim = tmp_path / "sim.json"
    subprocess.run(pursuit_argv("sim", str(SCENARIO), "--summary", str(sim)), check=True,
                   capture_output=True, cwd=REPO)  # fmt: skip
    summary = tmp_path / "world.json"
    logs = {name: (tmp_path / f"{name}.log").open("wb") for name in ("router", "world", "agents")}
    with two_hosts() as hosts, Children(grace=5.0) as children:
        try:
            router_at = f"tcp/{hosts.world_ip}:{PORT}"
            client = ("--zenoh-mode", "client", "--connect", router_at)

            def start(name: str, argv: list[str]) -> Child:
                return children.start(name, argv, stdout=logs[name], stderr=logs[name], cwd=REPO,
                                      stop_signal=signal.SIGINT)  # fmt: skip

            start("router", in_ns(hosts.world_ns, "router", "--listen", router_at))
            world = start("world", in_ns(
                hosts.world_ns, "world", str(SCENARIO), "--wait-agents", "60", "--summary",
                str(summary), "--quiet", *client,
            ))  # fmt: skip
            start("agents", in_ns(hosts.agents_ns, "agents", "--all", "--quiet", *client))
            assert world.popen.wait(timeout=150) == 0, (tmp_path / "world.log").read_text()
            crossed = link_bytes(hosts)
        finally:
            children.stop()
            for log in logs.values():
                log.close()
    expected, got = json.loads(sim.read_text()), json.loads(summary.read_text())
    assert got["captured"] and got["capture_time"] == expected["capture_time"]
    assert got["captured_by"] == expected["captured_by"]
    for mine, ref in zip(got["robots"], expected["robots"], strict=True):
        assert mine["capture_time"] == ref["capture_time"] and mine["id"] == ref["id"]
        assert mine["path_length"] == pytest.approx(ref["path_length"], abs=1e-9)
    assert got["network"]["lockstep_waits_timed_out"] == 0
    assert crossed > 100 * got["ticks"]  # every tick's observations and commands went over it
