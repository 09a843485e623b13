"""Attack bench: one agent's login against the secure profile, beside an unattacked baseline.

    .venv/bin/python -m services.bench.attack [--seconds 20] [--mode lockstep|realtime|both]

Each run starts a world whose session is the router of a secure profile (logins and access
control, services/launch/secure.py) on 127.0.0.1, a recorder, and honest agents for r1 and r2
of tests/data/fuzz-world.yaml (a run that never ends by itself). The baseline has an honest
agent for r0 too. The attacked run gives r0's login to the attacker instead, which, at once:

- holds r0's liveliness token and never answers (lockstep: every tick would wait for it),
- floods r0's own cmd key with small valid-looking commands,
- puts messages of `BIG_BYTES` on r0's cmd key and on r1's (denied), over zenoh's limit,
- floods r0's status key with payloads just under zenoh's limit (the recorder hears them),
- floods r1's cmd key (denied: counted by the world's access-control watch),
- keeps `IDLE_CONNECTIONS` TCP connections to the world's port open without logging in.

The attacker runs in this process, its threads at nice 19: it stands for a process on another
machine, and takes only the CPU the honest processes leave on this one.

Printed per mode: world and recorder memory growth (peak RSS over the run minus RSS when
stepping started), the world's ticks per wall second, r1's and r2's commands taken and dropped,
what the world counted, each as a ratio to the baseline of the same invocation. A benchmark:
nothing fails on a slow machine.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from pursuit_msgs import keys  # noqa: E402
from pursuit_msgs.codec import MAX_PAYLOAD_BYTES  # noqa: E402
from services.bench.process_stats import cpu_seconds, rss_kib  # noqa: E402
from services.launch.secure import Profile, principals_for, temporary_profile  # noqa: E402
from services.runtime.children import Child, Children, pursuit_argv  # noqa: E402
from services.runtime.zenoh_config import (  # noqa: E402
    MAX_MESSAGE_BYTES,
    ZenohOptions,
    build_config,
    free_tcp_port,
    open_session,
)

SCENARIO = REPO / "tests" / "data" / "fuzz-world.yaml"
ROBOTS = ("r0", "r1", "r2")
HONEST = ("r1", "r2")
BIG_BYTES = 8 * 1024 * 1024
"""a put over zenoh's limit (`MAX_MESSAGE_BYTES`): it must be dropped before it is held whole"""
NEAR_LIMIT_BYTES = MAX_PAYLOAD_BYTES - 4096
IDLE_CONNECTIONS = 150
ATTACKS = ("flood_own_cmd", "big_puts", "status_flood", "denied_flood", "idle")


def _cpu_s(pid: int) -> float | None:
    """User and system CPU seconds of a process so far, to 0.01 s."""
    seconds = cpu_seconds(pid)
    return None if seconds is None else round(seconds, 2)


def idle_connections(port: int, n: int) -> list[socket.socket]:
    """`n` TCP connections to 127.0.0.1:`port` that never say a word (close them after)."""
    out = []
    for _ in range(n):
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.settimeout(2.0)
        try:
            sock.connect(("127.0.0.1", port))
        except OSError:
            sock.close()
            continue
        out.append(sock)
    return out


def command(robot: str, tick: int) -> bytes:
    return json.dumps(
        {"robot_id": robot, "tick": tick, "stamp": tick * 0.01, "v": 1.0, "w": 0.0}
    ).encode()


@dataclass
class Attack:
    """What the attacker holding `user`'s login does until `stop` is set (one thread each)."""

    config: zenoh.Config
    port: int
    stop: threading.Event
    sent: dict[str, int]

    def run_all(self, session: zenoh.Session, only: tuple[str, ...]) -> list[threading.Thread]:
        jobs: list[tuple[str, Callable[[zenoh.Session], None]]] = [
            ("flood_own_cmd", self.flood_own_cmd),
            ("big_puts", self.big_puts),
            ("status_flood", self.status_flood),
            ("denied_flood", self.denied_flood),
        ]
        jobs = [(name, job) for name, job in jobs if name in only]
        threads = [
            threading.Thread(target=self._count(name, job), args=(session,), daemon=True)
            for name, job in jobs
        ]
        for t in threads:
            t.start()
        return threads

    def _count(
        self, name: str, job: Callable[[zenoh.Session], None]
    ) -> Callable[[zenoh.Session], None]:
        def run(session: zenoh.Session) -> None:
            # The attacker stands for a process on another machine: on this one it takes
            # only the CPU the honest processes leave (Linux: nice per thread).
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
            self.sent[name] = 0
            job(session)

        return run

    def flood_own_cmd(self, session: zenoh.Session) -> None:
        key = keys.cmd_key("default", "r0")
        tick = 0
        while not self.stop.is_set():
            for _ in range(100):
                session.put(key, command("r0", tick))
                tick += 1
            self.sent["flood_own_cmd"] += 100

    def big_puts(self, session: zenoh.Session) -> None:
        big = b"x" * BIG_BYTES
        while not self.stop.wait(0.5):
            for robot in ("r0", "r1"):
                session.put(keys.cmd_key("default", robot), big)
                self.sent["big_puts"] += 1

    def status_flood(self, session: zenoh.Session) -> None:
        payload = b'{"pad": "' + b"x" * NEAR_LIMIT_BYTES + b'"}'
        key = keys.status_key("default", "r0")
        while not self.stop.wait(0.002):
            session.put(key, payload)
            self.sent["status_flood"] += 1

    def denied_flood(self, session: zenoh.Session) -> None:
        key = keys.cmd_key("default", "r1")
        while not self.stop.wait(0.001):
            for _ in range(10):
                session.put(key, command("r1", 0))
            self.sent["denied_flood"] += 10


class Run:
    """One world, recorder and agents (and maybe the attacker) under a secure profile."""

    def __init__(
        self, work: Path, mode: str, seconds: float, attacked: bool, only: tuple[str, ...]
    ) -> None:
        self.only = only
        self.world_flags: tuple[str, ...] = ()
        self.work = work
        self.mode = mode
        self.seconds = seconds
        self.attacked = attacked
        self.port = free_tcp_port()
        self.summary = work / "world.json"
        self.cpu: dict[str, float | None] = {}

    def start(self, children: Children, name: str, *argv: str) -> Child:
        log = (self.work / f"{name}.log").open("ab")
        try:
            return children.start(name, pursuit_argv(*argv), stdout=log, stderr=log, cwd=REPO,
                                  stop_signal=signal.SIGINT)  # fmt: skip
        finally:
            log.close()

    def log(self, name: str) -> str:
        path = self.work / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def go(self) -> dict[str, Any]:
        principals = principals_for(list(ROBOTS))
        with ExitStack() as stack:
            profile = stack.enter_context(temporary_profile("default", principals))
            endpoint = profile.endpoint("127.0.0.1", self.port)
            children = stack.enter_context(Children(grace=10.0))
            timeout = ["--command-timeout", "1.0"] if self.mode == "lockstep" else []
            world = self.start(
                children, "world", "world", str(SCENARIO), "--mode", self.mode,
                "--listen", endpoint, "--zenoh-config", str(profile.router_config),
                "--wait-agents", "30", "--expect", "recorder", "--duration", str(self.seconds),
                "--summary", str(self.summary), *timeout, *self.world_flags,
            )  # fmt: skip
            recorder = self.start(
                children, "recorder", "record", "--out", str(self.work / "run.mcap"),
                "--world", "default", "--connect", endpoint,
                "--zenoh-config", str(profile.configs["recorder"]), "--progress", "0",
            )  # fmt: skip
            agents = ROBOTS if not self.attacked else HONEST
            for rid in agents:
                self.start(
                    children, f"agent-{rid}", "agent", "--robot", rid, "--connect", endpoint,
                    "--zenoh-config", str(profile.configs[f"agent-{rid}"]), "--quiet",
                )  # fmt: skip
            return self._measure(world, recorder, profile, endpoint, stack)

    def _measure(
        self, world: Child, recorder: Child, profile: Profile, endpoint: str, stack: ExitStack
    ) -> dict[str, Any]:
        stop = threading.Event()
        sent: dict[str, int] = {}
        sockets: list[socket.socket] = []
        if self.attacked:
            options = ZenohOptions(
                mode="client", connect=(endpoint,), config_file=profile.configs["agent-r0"]
            )
            session = stack.enter_context(open_session(build_config(options)))
            # The silent agent: r0's token, and never an answer.
            token = session.liveliness().declare_token(
                keys.agent_token_key("default", "r0", "intruder")
            )
            stack.callback(token.undeclare)
        deadline = time.monotonic() + 60
        while " tick " not in self.log("world") and world.poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the world never stepped:\n{self.log('world')}")
            time.sleep(0.1)
        time.sleep(1.0)
        start_rss = {"world": rss_kib(world.pid) or 0, "recorder": rss_kib(recorder.pid) or 0}
        peak = dict(start_rss)
        threads: list[threading.Thread] = []
        if self.attacked:
            if "idle" in self.only:
                sockets = idle_connections(self.port, IDLE_CONNECTIONS)
            threads = Attack(build_config(options), self.port, stop, sent).run_all(
                session, self.only
            )
        login_ms = None
        while world.poll() is None:
            for name, child in (("world", world), ("recorder", recorder)):
                peak[name] = max(peak[name], rss_kib(child.pid) or 0)
            if login_ms is None and self.attacked and sockets:
                login_ms = self._time_a_login(profile, endpoint)
            time.sleep(0.2)
        stop.set()
        self.cpu = {"world": _cpu_s(world.pid), "recorder": _cpu_s(recorder.pid)}
        for t in threads:
            t.join(timeout=5)
        for sock in sockets:
            sock.close()
        recorder.signal_group(signal.SIGINT)
        recorder.popen.wait(timeout=30)
        net = json.loads(self.summary.read_text())["network"]
        return {
            "rss_growth_mb": {k: round((peak[k] - start_rss[k]) / 1024, 1) for k in peak},
            "ticks_per_s": round(net["ticks_published"] / self.seconds, 1),
            "honest_commands": {r: net["commands_by_robot"][r] for r in HONEST},
            "honest_rejected": {r: net["commands_rejected_by_robot"].get(r, {}) for r in HONEST},
            "rejected": net["commands_rejected"],
            "access_denied": net["access_denied"],
            "agents_unresponsive": net["agents_unresponsive"],
            "lockstep_waits_timed_out": net["lockstep_waits_timed_out"],
            "idle_connections_open": len(sockets),
            "login_with_idle_connections_ms": login_ms,
            "attacker_sent": sent,
            "cpu_s": self.cpu,
        }

    def _time_a_login(self, profile: Profile, endpoint: str) -> float | None:
        """ms for r1's login to open a session while the idle connections are held."""
        options = ZenohOptions(
            mode="client",
            connect=(endpoint,),
            config_file=profile.configs["agent-r1"],
            extra={"connect/timeout_ms": 20000},
        )
        started = time.perf_counter()
        try:
            with zenoh.open(build_config(options)):
                return round((time.perf_counter() - started) * 1e3, 1)
        except zenoh.ZError:
            return None


def ratio(a: float, b: float) -> float | None:
    return round(a / b, 3) if b else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="wall s of each run")
    parser.add_argument("--mode", choices=("lockstep", "realtime", "both"), default="both")
    parser.add_argument(
        "--only",
        default=",".join(ATTACKS),
        help=f"comma-separated attacks (default all: {','.join(ATTACKS)}); the silent token "
        "is always held",
    )
    parser.add_argument(
        "--no-access-log", action="store_true", help="the world does not count refusals"
    )
    args = parser.parse_args(argv)
    modes = ("lockstep", "realtime") if args.mode == "both" else (args.mode,)
    only = tuple(a for a in args.only.split(",") if a)
    out: dict[str, Any] = {"max_message_bytes": MAX_MESSAGE_BYTES}
    with tempfile.TemporaryDirectory(prefix="pursuit-attack-") as tmp:
        for mode in modes:
            runs = {}
            for attacked in (False, True):
                work = Path(tmp) / f"{mode}-{'attacked' if attacked else 'baseline'}"
                work.mkdir()
                print(f"attack bench: {mode}, {'attacked' if attacked else 'baseline'}...",
                      file=sys.stderr, flush=True)  # fmt: skip
                run = Run(work, mode, args.seconds, attacked, only)
                run.world_flags = ("--no-access-log",) if args.no_access_log else ()
                runs["attacked" if attacked else "baseline"] = run.go()
            base, hit = runs["baseline"], runs["attacked"]
            runs["ratios"] = {
                "ticks_per_s": ratio(hit["ticks_per_s"], base["ticks_per_s"]),
                **{
                    f"{r}_commands": ratio(hit["honest_commands"][r], base["honest_commands"][r])
                    for r in HONEST
                },
            }
            out[mode] = runs
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
