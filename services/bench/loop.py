"""`pursuit bench loop`: the networked control loop's figures, beside zenoh's own round trip.

Measured in one run, on this machine, all over tcp/127.0.0.1:
- raw round trip: one process puts a ping, another answers it with a pong; from the first's
  put to its receipt of the pong. Twice: the answer put from the zenoh callback itself, and
  put from the main thread after a hand-over through a slot (the agents' path).
- loop latency: lockstep world with 1, 10, 100 agent processes (and 100 robots in 4 agent
  hosts); from the world putting a tick's observation to the world receiving the command
  answering it (every robot, every tick): p50 and p99, and lockstep ticks/s.
- realtime at 50 Hz: the share of ticks at which every agent's command answering the
  observation came within one period (20 ms) of the observation's put, with the same agent
  counts; beside it how late the world's own ticks started, and how late a bare Python loop
  on a 50 Hz schedule wakes up on this machine (the floor under any real-time figure).
On a machine with fewer cores than processes the figures measure the scheduler as much as the
code: compare them with the raw round trip of the same run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from services.runtime.children import Children, pursuit_argv
from services.runtime.latency import latency_figures
from services.runtime.mailbox import LatestSlot
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)

PING_KEY = "bench/ping"
PONG_KEY = "bench/pong"

BENCH_SCENARIO = """\
name: bench-loop-{n}
dt: 0.01
capture_radius: 0.5
end: {{on: first_capture, max_time: 100000}}
seed: 1
goal:
  start: [0, 0]
  motion: {{kind: circle, speed: 1.0, heading: 0.0, turn_rate: 0.05}}
swarm:
  count: {n}
  placement: {{kind: ring, center: [0, 0], radius: 3000}}
  speed: 0.5
  law: vpgl
  id_prefix: b
sensing: {{range: 15}}
"""
"""Robots far from a slowly circling goal: no capture during a measurement."""


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=5.0, help="time per measurement")
    parser.add_argument("--quick", action="store_true", help="1 and 10 agents only")


def run(args: argparse.Namespace) -> int:
    return bench(args)


# -- raw round trip ---------------------------------------------------------------------------


def echo_main(endpoint: str, via_slot: bool) -> int:
    """The far end of the ping: answer every ping with a pong carrying the same bytes."""
    config = build_config(ZenohOptions(mode="client", connect=(endpoint,)))
    with zenoh.open(config) as session:
        pong = session.declare_publisher(PONG_KEY, express=True)
        slot: LatestSlot[bytes] = LatestSlot()
        if via_slot:
            sub = session.declare_subscriber(PING_KEY, lambda s: slot.push(s.payload.to_bytes()))
        else:
            sub = session.declare_subscriber(PING_KEY, lambda s: pong.put(s.payload.to_bytes()))
        token = session.liveliness().declare_token("bench/alive/echo")
        while sub is not None and token is not None:
            item = slot.take(0.5)
            if item == b"stop":
                return 0
            if item is not None:
                pong.put(item)
        return 0


def round_trip(seconds: float, via_slot: bool) -> dict[str, Any]:
    endpoint = loopback_endpoint(free_tcp_port())
    config = build_config(ZenohOptions(mode="router", listen=(endpoint,)))
    argv = [sys.executable, "-m", "services.bench.loop", "echo", endpoint, str(int(via_slot))]
    with zenoh.open(config) as session, Children(grace=2.0) as children:
        slot: LatestSlot[float] = LatestSlot()
        alive: LatestSlot[bool] = LatestSlot()
        subs = [
            session.declare_subscriber(PONG_KEY, lambda s: slot.push(time.perf_counter())),
            session.liveliness().declare_subscriber("bench/alive/*", lambda s: alive.push(True)),
        ]
        ping = session.declare_publisher(PING_KEY, express=True)
        children.start("echo", argv)
        if alive.take(30.0) is None:
            raise RuntimeError("echo process did not come up")
        time.sleep(0.2)
        samples: list[float] = []
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            sent = time.perf_counter()
            ping.put(b"ping")
            got = slot.take(1.0)
            if got is not None:
                samples.append(got - sent)
        ping.put(b"stop")
        for sub in subs:
            sub.undeclare()
    return latency_figures(samples[10:])


def timer_lateness(seconds: float, rate: float = 50.0) -> dict[str, Any]:
    """How late a plain Python loop wakes up for a `rate` Hz schedule on this machine: the
    floor under the world's own real-time ticks."""
    cond = threading.Condition()
    late: list[float] = []
    due = time.monotonic()
    end = due + seconds
    while due < end:
        due += 1.0 / rate
        with cond:
            while (left := due - time.monotonic()) > 0:
                cond.wait(left)
        late.append(time.monotonic() - due)
    figures = latency_figures(late)
    figures["over_3ms"] = sum(x > 0.003 for x in late) / max(1, len(late))
    return figures


# -- the control loop -------------------------------------------------------------------------


def loop_run(
    n: int, mode: str, seconds: float, workdir: Path, per_process: int = 1
) -> dict[str, Any]:
    """One world with `n` robots driven by agent processes of `per_process` robots each, for
    `seconds` of stepping; the world's summary."""
    scenario = workdir / f"bench-{n}.yaml"
    scenario.write_text(BENCH_SCENARIO.format(n=n))
    summary = workdir / f"summary-{n}-{mode}.json"
    endpoint = loopback_endpoint(free_tcp_port())
    world_argv = pursuit_argv(
        "world", str(scenario), "--mode", mode, "--listen", endpoint, "--quiet",
        "--duration", str(seconds), "--wait-agents", "300", "--summary", str(summary),
        "--rate", "50", "--command-timeout", "1.0",
    )  # fmt: skip
    from sim_world.scenario import load_scenario

    robot_ids = [r.id for r in load_scenario(scenario).robots]
    started = time.perf_counter()
    with Children(grace=5.0) as children:
        quiet = subprocess.DEVNULL
        world = children.start("world", world_argv, stdout=quiet)
        common = ("--connect", endpoint, "--quiet")
        if per_process == 1:
            argvs = [pursuit_argv("agent", "--robot", rid, *common) for rid in robot_ids]
        else:
            groups = [robot_ids[i : i + per_process] for i in range(0, n, per_process)]
            argvs = [pursuit_argv("agents", "--robots", ",".join(g), *common) for g in groups]
        agents = [children.start(f"agent-{k}", a, stderr=quiet) for k, a in enumerate(argvs)]
        while world.poll() is None:
            time.sleep(0.1)
            dead = [a for a in agents if a.poll() not in (None, 0)]
            if dead:
                raise RuntimeError(f"{dead[0].name} exited with {dead[0].poll()}")
        children.stop(agents)
    if world.poll() != 0:
        raise RuntimeError(f"world exited with status {world.poll()}")
    result: dict[str, Any] = json.loads(summary.read_text())
    result["bench_wall"] = time.perf_counter() - started
    return result


def _ms(figures: dict[str, Any]) -> str:
    if not figures.get("n"):
        return "no samples"
    return f"p50 {figures['p50']:.3f} ms, p99 {figures['p99']:.3f} ms (n={figures['n']})"


def bench(args: argparse.Namespace) -> int:
    seconds = float(args.seconds)
    setups = [(1, 1), (10, 1)] if args.quick else [(1, 1), (10, 1), (100, 1), (100, 25)]
    print(f"zenoh round trip (2 processes, tcp/127.0.0.1, {seconds:.0f} s each)")
    print(f"  echo from the callback:     {_ms(round_trip(seconds, via_slot=False))}")
    print(f"  echo via slot + main loop:  {_ms(round_trip(seconds, via_slot=True))}")
    jitter = timer_lateness(seconds)
    print(
        f"timer: a bare Python 50 Hz loop wakes late by {_ms(jitter)}; "
        f"{100 * jitter['over_3ms']:.1f} % of its ticks over 3 ms late"
    )
    with tempfile.TemporaryDirectory(prefix="pursuit-bench-") as tmp:
        for n, k in setups:
            who = f"{n:3d} agent processes" if k == 1 else f"{n:3d} robots in {n // k} hosts"
            lock = loop_run(n, "lockstep", seconds, Path(tmp), k)
            net = lock["network"]
            rate = lock["ticks"] / max(1e-9, seconds)
            latency = _ms(net["loop_latency_ms"])
            print(f"lockstep, {who}: {rate:8.1f} ticks/s; obs put -> cmd {latency}")
            rt = loop_run(n, "realtime", seconds, Path(tmp), k)
            net = rt["network"]
            share = net["realtime_ticks_all_in_time"] / max(1, net["realtime_ticks"])
            print(
                f"realtime 50 Hz, {who}: {100 * share:6.2f} % of "
                f"{net['realtime_ticks']} ticks with every command within a period, "
                f"{net['realtime_overruns']} overruns; latency {_ms(net['loop_latency_ms'])}; "
                f"world wakes late by {_ms(net['realtime_wake_late_ms'])}"
            )
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "echo":
        sys.exit(echo_main(sys.argv[2], bool(int(sys.argv[3]))))
    print("usage: pursuit bench loop", file=sys.stderr)
    sys.exit(2)
