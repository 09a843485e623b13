"""`pursuit bench record` (or `python -m services.bench.record`): MCAP and recorder throughput.

Prints, for a mix of wire messages (commands, observations, 10-robot world states):
- LogWriter write rate and LogReader read rate, in memory;
- replay's read-and-schedule rate at `--rate 0` (publishing to a no-op) and with zenoh
  publishers on a session of its own;
- the recorder as a real process on 127.0.0.1 behind a router: a publisher sends as fast as
  zenoh lets it (congestion control BLOCK) for a few seconds; the figure is the rate at which the
  recorder's file received them, with the recorder's drop count (0 is the requirement).
"""

from __future__ import annotations

import argparse
import io
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.models import BodyState, Observation, Pose2D, Twist2D, VelocityCommand, WorldState
from services.log.reader import LogReader
from services.log.writer import LogWriter
from services.runtime.children import Children, pursuit_argv
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)
from services.transport.replay import replay_once


def message_mix(count: int) -> list[tuple[str, bytes]]:
    """`count` (topic, payload) pairs: per tick one state, and per robot (10) an observation
    and a command."""
    robots = [f"r{i}" for i in range(10)]
    out: list[tuple[str, bytes]] = []
    tick = 0
    while len(out) < count:
        stamp = tick * 0.01
        goal = BodyState(id="goal", pose=Pose2D(x=0.0, y=stamp), twist=Twist2D(v=1.0))
        bodies = [
            BodyState(id=r, pose=Pose2D(x=float(i), y=-5.0, theta=0.3), twist=Twist2D(v=1.25))
            for i, r in enumerate(robots)
        ]
        state = WorldState(tick=tick, stamp=stamp, goal=goal, robots=bodies)
        out.append((keys.state_key(), codec.encode(state)))
        for body in bodies:
            obs = Observation(tick=tick, stamp=stamp, robot=body, goal=goal)
            out.append((keys.obs_key("default", body.id), codec.encode(obs)))
            cmd = VelocityCommand(robot_id=body.id, tick=tick, stamp=stamp, v=1.25, w=0.1)
            out.append((keys.cmd_key("default", body.id), codec.encode(cmd)))
        tick += 1
    return out[:count]


def bench_log_io(messages: list[tuple[str, bytes]]) -> dict[str, float]:
    buf = io.BytesIO()
    started = time.perf_counter()
    with LogWriter(buf) as writer:
        for i, (topic, payload) in enumerate(messages):
            writer.write(topic, payload, 1_000_000 * i, 1_000_000 * i)
    write_s = time.perf_counter() - started
    data = buf.getvalue()
    reader = LogReader(io.BytesIO(data))
    started = time.perf_counter()
    count = sum(1 for _ in reader.messages())
    read_s = time.perf_counter() - started
    started = time.perf_counter()
    replayed = replay_once(reader, lambda _t, _p: None, rate=0)
    replay_s = time.perf_counter() - started
    return {
        "messages": float(count),
        "bytes_per_message": len(data) / max(count, 1),
        "write_per_s": len(messages) / write_s,
        "read_per_s": count / read_s,
        "replay_schedule_per_s": replayed / replay_s,
    }


def bench_replay_zenoh(path: Path, endpoint: str) -> float:
    """Messages/s that replay_once publishes through real zenoh publishers at rate 0."""
    config = build_config(ZenohOptions(mode="client", connect=[endpoint]))
    with zenoh.open(config) as session, LogReader(path) as reader:
        publishers: dict[str, zenoh.Publisher] = {}

        def publish(topic: str, payload: bytes) -> None:
            publisher = publishers.get(topic)
            if publisher is None:
                publisher = publishers[topic] = session.declare_publisher(
                    topic, congestion_control=zenoh.CongestionControl.BLOCK
                )
            publisher.put(payload)

        started = time.perf_counter()
        sent = replay_once(reader, publish, rate=0)
        elapsed = time.perf_counter() - started
        for publisher in publishers.values():
            publisher.undeclare()
    return sent / elapsed


def bench_recorder(
    messages: list[tuple[str, bytes]], seconds: float, workdir: Path
) -> dict[str, Any]:
    """Router and recorder as processes; this process publishes for `seconds`."""
    endpoint = loopback_endpoint(free_tcp_port())
    out = workdir / "bench.mcap"
    config = build_config(ZenohOptions(mode="client", connect=[endpoint]))
    with Children(grace=10.0) as children:
        children.start("router", pursuit_argv("router", "--listen", endpoint))
        time.sleep(0.5)
        recorder = children.start(
            "recorder",
            pursuit_argv(
                "record",
                "--out",
                str(out),
                "--connect",
                endpoint,
                "--id",
                "bench",
                "--progress",
                "0",
            ),
            stop_signal=signal.SIGTERM,
        )
        with zenoh.open(config) as session:
            topics = sorted({t for t, _ in messages})
            publishers = {
                t: session.declare_publisher(t, congestion_control=zenoh.CongestionControl.BLOCK)
                for t in topics
            }
            token = keys.alive_key("default", "recorder", "bench")
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                if any(r.ok is not None for r in session.liveliness().get(token, timeout=0.5)):
                    break
            while not all(p.matching_status for p in publishers.values()):
                time.sleep(0.05)
            sent = 0
            started = time.monotonic()
            while time.monotonic() - started < seconds:
                for topic, payload in messages:
                    publishers[topic].put(payload)
                sent += len(messages)
            publish_s = time.monotonic() - started
            time.sleep(1.5)  # let the recorder drain what is in flight
            for publisher in publishers.values():
                publisher.undeclare()
        children.stop([recorder])
    info = LogReader(out).info()
    end = info.metadata_named("pursuit.recorder.end")
    return {
        "sent": sent,
        "recorded": info.message_count,
        "dropped": int(end.get("dropped", "-1")),
        "publish_per_s": sent / publish_s,
        "recorded_per_s": info.message_count / max(info.duration_s, 1e-9),
        "file": out,
    }


def bench(args: argparse.Namespace) -> int:
    quick = bool(getattr(args, "quick", False))
    seconds = float(getattr(args, "seconds", 3.0))
    mix = message_mix(20_000 if quick else 200_000)
    io_figures = bench_log_io(mix)
    print(
        f"log I/O, {int(io_figures['messages'])} messages of "
        f"{io_figures['bytes_per_message']:.0f} B (compressed) each:\n"
        f"  LogWriter write      {io_figures['write_per_s']:>10,.0f} msg/s\n"
        f"  LogReader read       {io_figures['read_per_s']:>10,.0f} msg/s\n"
        f"  replay, rate 0, no-op publish {io_figures['replay_schedule_per_s']:>10,.0f} msg/s"
    )
    with tempfile.TemporaryDirectory(prefix="pursuit-bench-") as tmp:
        figures = bench_recorder(mix[:2100], min(seconds, 2.0) if quick else seconds, Path(tmp))
        ok = figures["dropped"] == 0 and figures["recorded"] == figures["sent"]
        print(
            "recorder process (router on 127.0.0.1, publisher BLOCK):\n"
            f"  sent {figures['sent']}, recorded {figures['recorded']}, "
            f"dropped {figures['dropped']}\n"
            f"  publisher            {figures['publish_per_s']:>10,.0f} msg/s\n"
            f"  recorded             {figures['recorded_per_s']:>10,.0f} msg/s"
            f"{'  (every message, zero drops)' if ok else '  (LOSSES)'}"
        )
        endpoint = loopback_endpoint(free_tcp_port())
        with Children(grace=5.0) as children:
            children.start("router", pursuit_argv("router", "--listen", endpoint))
            time.sleep(0.5)
            rate = bench_replay_zenoh(figures["file"], endpoint)
        print(f"  replay of that file, rate 0, zenoh publish {rate:>10,.0f} msg/s")
    return 0 if ok else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--quick", action="store_true")
    return bench(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
