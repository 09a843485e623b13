"""`pursuit bench view`: frames a second delivered to each page and the viewer's CPU, with 1,
10 and 50 pages watching 1000 robots at 20 Hz, and how long a page waits for its hello (the
map and the trails) when that many join at once. Frames are counted over `--seconds` after
each page's hello.

A synthetic world in a process of its own (`python -m services.bench.view ENDPOINT ROBOTS`, a
zenoh router) publishes a WorldState of 1000 moving robots and an AgentStatus per robot 20 times
a second; `pursuit view` runs as its own process; the pages are WebSocket clients in this
process that count the frames they get.
Baseline, measured in the same run: the viewer's CPU with no page open (what the zenoh load
alone costs it). CPU is the viewer process's user + system time over wall time (1.0 = one
core busy).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import signal
import subprocess
import sys
import time
import urllib.request
from typing import Any

import aiohttp
import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.models import AgentStatus, BodyState, Map, Pose2D, WorldState
from services.bench.process_stats import cpu_seconds
from services.runtime.children import Children, pursuit_argv
from services.runtime.signals import StopFlag, stop_on_signals
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)

ROBOTS = 1000
RATE_HZ = 20.0
VIEWER_COUNTS = (1, 10, 50)
PAGES_PER_PROCESS = 10
"""Pages one client process holds: a Python client decoding 60 kB frames 30 times a second
is itself a bottleneck, so the pages are spread over processes."""


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of the viewer so far; it must still be running."""
    seconds = cpu_seconds(pid)
    if seconds is None:
        raise RuntimeError(f"the viewer (pid {pid}) is gone")
    return seconds


def _publish(session: zenoh.Session, robots: int, stop: StopFlag) -> None:
    """The synthetic world: robots on a ring turning about the goal, at RATE_HZ."""
    w = keys.DEFAULT_WORLD
    session.put(keys.map_key(w), codec.encode(Map(bounds=((-60.0, -60.0), (60.0, 60.0)))))
    statuses = [
        (
            keys.status_key(w, f"r{i}"),
            codec.encode(
                AgentStatus(
                    robot_id=f"r{i}",
                    tick=0,
                    stamp=0.0,
                    mode="pursuit",
                    law="vpgl",
                    range=30.0,
                    los=0.0,
                    los_rate=0.0,
                )
            ),
        )
        for i in range(robots)
    ]
    state_key = keys.state_key(w)
    period, tick = 1.0 / RATE_HZ, 0
    next_at = time.monotonic()
    while not stop.is_set():
        t = tick * period
        bodies = [
            BodyState(
                id=f"r{i}",
                pose=Pose2D(x=40 * math.cos(0.1 * t + i), y=40 * math.sin(0.1 * t + i), theta=0.0),
                radius=0.3,
            )
            for i in range(robots)
        ]
        goal = BodyState(id="goal", pose=Pose2D(x=0.0, y=0.0))
        state = WorldState(tick=tick, stamp=t, goal=goal, robots=bodies)
        session.put(state_key, codec.encode(state))
        for key, payload in statuses:
            session.put(key, payload)
        tick += 1
        next_at += period
        stop.wait(max(0.0, next_at - time.monotonic()))


async def _watch(url: str, pages: int, seconds: float) -> list[tuple[int, float]]:
    """(frames received in `seconds` after the hello, wall s from connecting to the hello) of
    each of `pages` WebSocket clients, connecting at once."""
    results = [(0, math.inf)] * pages

    async def page(i: int, client: aiohttp.ClientSession) -> None:
        started = time.monotonic()
        async with client.ws_connect(url, max_msg_size=0) as ws:
            message = await ws.receive(timeout=60)
            if message.type != aiohttp.WSMsgType.TEXT or '"type":"hello"' not in message.data[:20]:
                return
            joined = time.monotonic() - started
            frames = 0
            deadline = time.monotonic() + seconds
            while (left := deadline - time.monotonic()) > 0:
                try:
                    message = await ws.receive(timeout=left)
                except TimeoutError:
                    break
                if message.type != aiohttp.WSMsgType.TEXT:
                    break
                if message.data.startswith('{"type":"frame"'):
                    frames += 1
            results[i] = (frames, joined)

    async with aiohttp.ClientSession() as client:
        await asyncio.gather(*(page(i, client) for i in range(pages)))
    return results


def bench(args: argparse.Namespace) -> int:
    robots = 100 if args.quick else ROBOTS
    seconds = max(args.seconds, 2.0)
    endpoint = loopback_endpoint(free_tcp_port())
    http_port = free_tcp_port()
    with Children(grace=5.0) as children:
        world = [sys.executable, "-m", "services.bench.view", endpoint, str(robots)]
        children.start("synthetic-world", world, stop_signal=signal.SIGINT)
        argv = pursuit_argv(
            "view", "--connect", endpoint, "--http-port", str(http_port),
            "--foxglove-port", str(free_tcp_port()), "--progress", "0",
        )  # fmt: skip
        view = children.start("view", argv, stop_signal=signal.SIGINT)
        _wait_ready(http_port)
        print(f"pursuit view, {robots} robots at {RATE_HZ:g} Hz, {seconds:g} s per row:")
        rows = [0, *((1, 3) if args.quick else VIEWER_COUNTS)]
        base = 0.0
        for pages in rows:
            before = _stats(http_port)
            cpu0, wall0 = _cpu_s(view.pid), time.monotonic()
            if pages:
                results = _watch_in_processes(f"http://127.0.0.1:{http_port}/ws", pages, seconds)
            else:
                time.sleep(seconds)
            wall = time.monotonic() - wall0
            cpu = (_cpu_s(view.pid) - cpu0) / wall
            after = _stats(http_port)
            states = (after["received"].get("state", 0) - before["received"].get("state", 0)) / wall
            if not pages:
                base = cpu
                print(
                    f"   0 pages (baseline): viewer CPU {cpu:.2f} cores;"
                    f" states received {states:.1f}/s"
                )
                continue
            rates = sorted(n / seconds for n, _ in results)
            joins = sorted(t for _, t in results)
            print(
                f"  {pages:2d} pages: frames/s per page min {rates[0]:.1f}"
                f" median {rates[len(rates) // 2]:.1f} max {rates[-1]:.1f}"
                f" (states {states:.1f}/s, cap 30);"
                f" hello after {joins[len(joins) // 2]:.2f} s median, {joins[-1]:.2f} s max;"
                f" viewer CPU {cpu:.2f} cores ({cpu / max(base, 1e-9):.1f}x baseline)"
            )
    return 0


def _watch_in_processes(url: str, pages: int, seconds: float) -> list[tuple[int, float]]:
    sizes = [PAGES_PER_PROCESS] * (pages // PAGES_PER_PROCESS)
    if pages % PAGES_PER_PROCESS:
        sizes.append(pages % PAGES_PER_PROCESS)
    workers = [
        subprocess.Popen(
            [sys.executable, "-m", "services.bench.view", "--pages", url, str(n), str(seconds)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for n in sizes
    ]
    results: list[tuple[int, float]] = []
    for worker in workers:
        out, _ = worker.communicate(timeout=seconds + 120)
        results += [(int(n), float(t)) for n, t in json.loads(out)]
    return results


def _stats(http_port: int) -> dict[str, Any]:
    with urllib.request.urlopen(f"http://127.0.0.1:{http_port}/stats.json", timeout=5) as r:
        result: dict[str, Any] = json.load(r)
        return result


def _wait_ready(http_port: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    url = f"http://127.0.0.1:{http_port}/stats.json"
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as response:
                if b'"state"' in response.read():
                    return
        except OSError:
            pass
        time.sleep(0.2)
    raise RuntimeError("the viewer did not come up")


def main(endpoint: str, robots: int) -> int:
    """The synthetic world's process: publish until SIGINT or SIGTERM."""
    config = build_config(ZenohOptions(mode="router", listen=(endpoint,)))
    with stop_on_signals() as stop, zenoh.open(config) as session:
        _publish(session, robots, stop)
    return 0


if __name__ == "__main__":
    if sys.argv[1] == "--pages":  # a client process: URL PAGES SECONDS -> counts as JSON
        print(json.dumps(asyncio.run(_watch(sys.argv[2], int(sys.argv[3]), float(sys.argv[4])))))
        sys.exit(0)
    sys.exit(main(sys.argv[1], int(sys.argv[2])))
