"""Attack bench: one agent's login against the secure profile, beside an unattacked baseline.

    .venv/bin/python -m services.bench.attack [--seconds 20] [--mode lockstep|realtime|both]

Each run starts a world whose session is the router of a secure profile (logins and access
control, services/launch/secure.py) on 127.0.0.1, a recorder, and honest agents for r1 and r2
of tests/data/fuzz-world.yaml (a run that never ends by itself). The baseline has an honest
agent for r0 too. The attacked run gives r0's login to the attacker instead, which, at once:

- holds r0's liveliness token and never answers (lockstep: every tick would wait for it),
- floods r0's own cmd key, puts messages over zenoh's limit, floods r0's status key with
  payloads just under it and r1's cmd key (denied): services/bench/attacker.py,
- keeps `IDLE_CONNECTIONS` TCP connections to the world's port open without logging in.

The attacker is a process of its own (services/bench/attacker.py): it stands for a process on
another machine. It floods r0's cmd key at a fixed rate (`--flood-rate`, default
`FLOOD_RATE`) from a publisher with payloads made beforehand, so that its own CPU on this
machine stays small; `--nice` runs it at nice 19 (its autogroup too) flooding as fast as the
CPU left over allows instead. Its CPU seconds are printed, and what of its flood reached the
world (r0's commands the world's inbox and gate counted, per second, and the refusals
counted), so that a figure bought by a weak attacker shows as such. `--phases S` pauses and
resumes the attack every S s within the attacked run and prints the ticks/s of both kinds of
phase: the same minutes of the machine's load on both sides of the ratio.

Printed per mode: world and recorder memory growth (peak RSS over the run minus RSS when
stepping started), the world's ticks per wall second, r1's and r2's commands taken and dropped,
what the world counted, each as a ratio to the baseline of the same invocation. A benchmark:
nothing fails on a slow machine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from pursuit_msgs import keys  # noqa: E402
from services.bench import attacker  # noqa: E402
from services.bench.process_stats import cpu_seconds, rss_kib  # noqa: E402
from services.launch.secure import Profile, principals_for, temporary_profile  # noqa: E402
from services.runtime.children import Child, Children, pursuit_argv  # noqa: E402
from services.runtime.zenoh_config import (  # noqa: E402
    MAX_MESSAGE_BYTES,
    ZenohOptions,
    build_config,
    free_tcp_port,
)

SCENARIO = REPO / "tests" / "data" / "fuzz-world.yaml"
ROBOTS = ("r0", "r1", "r2")
HONEST = ("r1", "r2")
IDLE_CONNECTIONS = 150
FLOOD_RATE = 20_000.0
"""commands/s of the own-cmd flood by default: the attacker's own CPU for it stays small"""
ATTACKS = (*attacker.ATTACKS, "idle")


HONEST_CPU, ATTACKER_CPU = 0, 1
"""with `--pin`: the world, the recorder and r1's and r2's agents on one core, r0's login (its
honest agent in the baseline, the attacker in the attacked run) on the other: a machine of its
own for each side, in both runs"""


@contextmanager
def pinned_to(cpu: int) -> Iterator[None]:
    """This process, and every child it starts meanwhile, on `cpu` alone; as before after."""
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpu})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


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
        self.sent_file = work / "attacker-sent.json"
        self.flood_rate = FLOOD_RATE
        self.nice = False
        self.phase_s: float | None = None
        self.sink = False
        self.pin = False
        self.cpu: dict[str, float] = {}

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
            if self.pin:
                stack.enter_context(pinned_to(HONEST_CPU))
            profile = stack.enter_context(temporary_profile("default", principals))
            endpoint = profile.endpoint("127.0.0.1", self.port)
            children = stack.enter_context(Children(grace=10.0))
            timeout = ["--command-timeout", "1.0"] if self.mode == "lockstep" else []
            world = self.start(
                children, "world", "world", str(SCENARIO), "--mode", self.mode,
                "--listen", endpoint, "--zenoh-config", str(profile.router_config),
                "--wait-agents", "10", "--expect", "recorder", "--duration", str(self.seconds),
                "--summary", str(self.summary), *timeout, *self.world_flags,
            )  # fmt: skip
            recorder = self.start(
                children, "recorder", "record", "--out", str(self.work / "run.mcap"),
                "--world", "default", "--connect", endpoint,
                "--zenoh-config", str(profile.configs["recorder"]), "--progress", "0",
            )  # fmt: skip
            for rid in HONEST:
                self.start_agent(children, rid, endpoint, profile)
            intruder = None
            if self.pin:
                # r0's login (its honest agent in the baseline, the attacker in the attacked
                # run) and this bench (its sink, its timed login) on the other core.
                os.sched_setaffinity(0, {ATTACKER_CPU})
            if self.attacked:
                intruder = self.start_attacker(children, endpoint, profile)
                if self.sink:
                    self.open_sink(stack, profile, endpoint)
            else:
                self.start_agent(children, "r0", endpoint, profile)
            return self._measure(world, recorder, intruder, profile, endpoint)

    def start_agent(self, children: Children, rid: str, endpoint: str, profile: Profile) -> None:
        self.start(
            children, f"agent-{rid}", "agent", "--robot", rid, "--connect", endpoint,
            "--zenoh-config", str(profile.configs[f"agent-{rid}"]), "--quiet",
        )  # fmt: skip

    def open_sink(self, stack: ExitStack, profile: Profile, endpoint: str) -> None:
        """A subscriber to r0's cmd key that never reads (a ring of one, in zenoh): zenoh
        then routes r0's flood to it whatever the world and the recorder do, as it would
        carry the flood of a client whose zenoh sends without asking whether anyone listens.
        An upper bound of that: the router also sends each message on to this process."""
        options = ZenohOptions(
            mode="client",
            connect=(endpoint,),
            config_file=profile.configs["recorder"],
            extra={"connect/timeout_ms": 60000},  # the world may not listen yet
        )
        session = stack.enter_context(zenoh.open(build_config(options)))
        stack.enter_context(
            session.declare_subscriber(keys.cmd_key("default", "r0"), zenoh.handlers.RingChannel(1))
        )

    def start_attacker(self, children: Children, endpoint: str, profile: Profile) -> Child:
        """The attacker with r0's login: it holds r0's token at once, attacks on SIGUSR1."""
        argv = [
            sys.executable, "-m", "services.bench.attacker", "--connect", endpoint,
            "--zenoh-config", str(profile.configs["agent-r0"]), "--sent", str(self.sent_file),
            "--only", ",".join(a for a in self.only if a in attacker.ATTACKS),
        ]  # fmt: skip
        if self.flood_rate:
            argv += ["--flood-rate", str(self.flood_rate)]
        if self.nice:
            argv.append("--nice")
        log = (self.work / "attacker.log").open("ab")
        try:
            return children.start("attacker", argv, stdout=log, stderr=log, cwd=REPO,
                                  stop_signal=signal.SIGINT)  # fmt: skip
        finally:
            log.close()

    def _measure(
        self,
        world: Child,
        recorder: Child,
        intruder: Child | None,
        profile: Profile,
        endpoint: str,
    ) -> dict[str, Any]:
        sockets: list[socket.socket] = []
        deadline = time.monotonic() + 60
        while " tick " not in self.log("world") and world.poll() is None:
            if time.monotonic() > deadline:
                raise RuntimeError(f"the world never stepped:\n{self.log('world')}")
            time.sleep(0.1)
        time.sleep(1.0)
        start_rss = {"world": rss_kib(world.pid) or 0, "recorder": rss_kib(recorder.pid) or 0}
        peak = dict(start_rss)
        watched = {"world": world, "recorder": recorder}
        if intruder is not None:
            watched["attacker"] = intruder
        cpu_at_start = {name: _cpu_s(child.pid) or 0.0 for name, child in watched.items()}
        cpu = dict(cpu_at_start)
        attack_started = time.monotonic()
        if intruder is not None:
            if "idle" in self.only:
                sockets = idle_connections(self.port, IDLE_CONNECTIONS)
            intruder.signal_group(signal.SIGUSR1)
        login_ms = None
        phases = Phases(self.phase_s, attack_started, len(self.log("world")))
        while world.poll() is None:
            for name, child in (("world", world), ("recorder", recorder)):
                peak[name] = max(peak[name], rss_kib(child.pid) or 0)
            for name, child in watched.items():
                cpu[name] = _cpu_s(child.pid) or cpu[name]
            if login_ms is None and intruder is not None and sockets:
                login_ms = self._time_a_login(profile, endpoint)
            time.sleep(0.2)
            toggle = intruder is not None and self.phase_s is not None
            if toggle and phases.note(self.log("world"), time.monotonic()) and intruder:
                intruder.signal_group(signal.SIGUSR1)
        attacked_s = time.monotonic() - attack_started
        self.cpu = {name: round(cpu[name] - cpu_at_start[name], 2) for name in watched}
        sent: dict[str, int] = {}
        if intruder is not None:
            intruder.signal_group(signal.SIGINT)
            intruder.popen.wait(timeout=30)
            if self.sent_file.exists():
                report = json.loads(self.sent_file.read_text())
                sent, attacked_s = report["sent"], report["attacking_s"] or attacked_s
        for sock in sockets:
            sock.close()
        recorder.signal_group(signal.SIGINT)
        recorder.popen.wait(timeout=30)
        net = json.loads(self.summary.read_text())["network"]
        r0_seen = net["commands_by_robot"].get("r0", 0) + sum(
            net["commands_rejected_by_robot"].get("r0", {}).values()
        )
        denied = sum(net["access_denied"].values())
        return {
            "rss_growth_mb": {k: round((peak[k] - start_rss[k]) / 1024, 1) for k in peak},
            "ticks_per_s": round(net["ticks_published"] / self.seconds, 1),
            "honest_commands": {r: net["commands_by_robot"][r] for r in HONEST},
            "honest_rejected": {r: net["commands_rejected_by_robot"].get(r, {}) for r in HONEST},
            "rejected": net["commands_rejected"],
            "access_denied": net["access_denied"],
            "agents_unresponsive": net["agents_unresponsive"],
            "agents_quarantined": net.get("agents_quarantined", {}),
            "r0_rejected": net["commands_rejected_by_robot"].get("r0", {}),
            "lockstep_waits_timed_out": net["lockstep_waits_timed_out"],
            "idle_connections_open": len(sockets),
            "login_with_idle_connections_ms": login_ms,
            "attacker_sent": sent,
            "attacker_sent_per_s": {k: round(v / attacked_s) for k, v in sent.items()},
            "r0_commands_reaching_world_per_s": round(r0_seen / attacked_s),
            "refusals_counted_per_s": round(denied / attacked_s),
            "world_cost_us_per_robot_tick": net["cost_us_per_robot_tick"],
            "cpu_s": self.cpu,
            "attacking_s": round(attacked_s, 1),
            **({"phases": phases.figures()} if self.phase_s is not None and intruder else {}),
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


PROGRESS = re.compile(r"\((\d+) ticks/s\)")
"""the world's progress line, once a wall second: the ticks of the second before it"""


class Phases:
    """The attacked run in phases of `phase_s` s, attacking and not in turn (the first one
    attacks): the world's ticks per second of each, from its progress lines. Both kinds of
    phase share the machine's load of the same minute, which two runs one after the other do
    not; a line counts for a phase when the whole second it reports lies within the phase
    (it was read more than `SETTLE_S` after the phase began)."""

    SETTLE_S = 1.3

    def __init__(self, phase_s: float | None, started: float, log_offset: int) -> None:
        self.phase_s = phase_s or 0.0
        self.began = started
        self.attacking = True
        self._offset = log_offset
        self.rates: dict[bool, list[int]] = {True: [], False: []}

    def note(self, log: str, now: float) -> bool:
        """Take the new progress lines of `log`; True when a new phase begins (toggle now)."""
        new, self._offset = log[self._offset :], len(log)
        if now - self.began >= self.SETTLE_S:
            self.rates[self.attacking] += [int(m) for m in PROGRESS.findall(new)]
        if now - self.began < self.phase_s:
            return False
        self.attacking = not self.attacking
        self.began = now
        return True

    def figures(self) -> dict[str, Any]:
        on, off = self.rates[True], self.rates[False]
        return {
            "seconds_attacked": len(on),
            "seconds_not": len(off),
            "ticks_per_s_attacked": statistics.median(on) if on else None,
            "ticks_per_s_not": statistics.median(off) if off else None,
            "ratio": ratio(statistics.median(on), statistics.median(off)) if on and off else None,
        }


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
    parser.add_argument(
        "--phases",
        type=float,
        default=None,
        metavar="S",
        help="in the attacked run, attack and pause in turn every S s, and print the ticks/s "
        "of both kinds of phase (the same minutes' load on the machine)",
    )
    parser.add_argument(
        "--flood-rate",
        type=float,
        default=FLOOD_RATE,
        metavar="N",
        help=f"the own-cmd flood's commands/s (default {FLOOD_RATE:.0f}; 0: as fast as the "
        "attacker can)",
    )
    parser.add_argument(
        "--nice",
        action="store_true",
        help="the attacker at nice 19, its autogroup too (it floods with the CPU left over)",
    )
    parser.add_argument(
        "--sink",
        action="store_true",
        help="in the attacked run, a subscriber to r0's cmd key that never reads: the flood "
        "is routed even while the world and the recorder do not hear r0's key (a client "
        "whose zenoh sends it anyway)",
    )
    parser.add_argument(
        "--pin",
        action="store_true",
        help=f"the world, the recorder and r1's and r2's agents on CPU {HONEST_CPU}, r0's login "
        f"(its agent in the baseline, the attacker in the attacked run) and the bench on CPU "
        f"{ATTACKER_CPU}: the attacker as if on a machine of its own, its CPU not the honest "
        "loop's loss",
    )
    args = parser.parse_args(argv)
    if args.pin and len(os.sched_getaffinity(0)) < 2:
        parser.error("--pin needs two CPUs")
    modes = ("lockstep", "realtime") if args.mode == "both" else (args.mode,)
    only = tuple(a for a in args.only.split(",") if a)
    out: dict[str, Any] = {"max_message_bytes": MAX_MESSAGE_BYTES, "pinned": args.pin}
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
                run.flood_rate = args.flood_rate
                run.nice = args.nice
                run.phase_s = args.phases
                run.sink = args.sink
                run.pin = args.pin
                runs["attacked" if attacked else "baseline"] = run.go()
            base, hit = runs["baseline"], runs["attacked"]
            runs["ratios"] = {
                # With --phases the attacked run pauses half of the time: its own phases' ratio
                # ("phases" of the attacked run) is the figure, not this one.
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
