"""The attack bench's attacker: a process of its own holding one agent's login, at nice 19.

    python -m services.bench.attacker --connect E --zenoh-config agent-r0.json5 --sent F

It stands for a compromised agent on another machine. By default it runs at the machine's
normal priority and floods at a fixed rate (`--flood-rate`, set by the bench), so that its
share of this machine's CPU stays small and is printed beside the figures; with `--nice` it
runs at nice 19 instead, all its threads (zenoh's too: set before its session opens, and the
threads it starts inherit it) and its scheduling group, and floods as fast as the CPU left
over lets it.

At once it holds r0's liveliness token and never answers (lockstep: every tick would wait for
it). The first SIGUSR1 starts the attacks named by `--only` (one thread each), each further
one pauses or resumes them all (the bench's phases with and without the attack, in one run);
on SIGINT or SIGTERM it stops and writes how many messages each attack sent, and the seconds
it was attacking, (JSON) to `--sent`:

- `flood_own_cmd`: r0's own cmd key, small valid-looking commands, as fast as it can (or at
  `--flood-rate` commands per second),
- `big_puts`: messages of `BIG_BYTES` on r0's cmd key and on r1's (denied), over zenoh's limit,
- `status_flood`: r0's status key, payloads just under zenoh's limit (the recorder hears them),
- `denied_flood`: r1's cmd key (denied: counted by the world's access-control watch).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

import zenoh  # noqa: E402

from pursuit_msgs import keys  # noqa: E402
from pursuit_msgs.codec import MAX_PAYLOAD_BYTES  # noqa: E402
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session  # noqa: E402

BIG_BYTES = 8 * 1024 * 1024
"""a put over zenoh's limit (`MAX_MESSAGE_BYTES`): it must be dropped before it is held whole"""
NEAR_LIMIT_BYTES = MAX_PAYLOAD_BYTES - 4096
ATTACKS = ("flood_own_cmd", "big_puts", "status_flood", "denied_flood")
NICE = 19
BURST = 100
PAYLOADS = 1000
"""distinct commands of the own-cmd flood (ticks 0 to 999, over and over)"""
"""commands per burst of the own-cmd flood (its rate is checked once a burst)"""


def command(robot: str, tick: int) -> bytes:
    return json.dumps(
        {"robot_id": robot, "tick": tick, "stamp": tick * 0.01, "v": 1.0, "w": 0.0}
    ).encode()


class Attack:
    """What the attacker does until `stop` is set (one thread per attack)."""

    def __init__(self, session: zenoh.Session, stop: threading.Event, flood_rate: float | None):
        self.session = session
        self.stop = stop
        self.on = threading.Event()
        """set while attacking (cleared: paused)"""
        self.on_s = 0.0
        """wall s attacked so far, pauses left out"""
        self._on_since: float | None = None
        self.flood_rate = flood_rate
        """commands/s of the own-cmd flood; None: as fast as it can"""
        self.sent: dict[str, int] = {}

    def toggle(self) -> None:
        """Pause the attacks, or resume them."""
        now = time.monotonic()
        if self._on_since is not None:
            self.on_s += now - self._on_since
            self._on_since = None
            self.on.clear()
        else:
            self._on_since = now
            self.on.set()

    def paused(self) -> bool:
        """Wait while paused (True while so, to look again), False while attacking."""
        if self.on.is_set():
            return False
        self.on.wait(0.1)
        return True

    def start(self, only: tuple[str, ...]) -> list[threading.Thread]:
        jobs: dict[str, Callable[[], None]] = {
            "flood_own_cmd": self.flood_own_cmd,
            "big_puts": self.big_puts,
            "status_flood": self.status_flood,
            "denied_flood": self.denied_flood,
        }
        threads = []
        for name in only:
            self.sent[name] = 0
            thread = threading.Thread(target=jobs[name], name=name, daemon=True)
            thread.start()
            threads.append(thread)
        return threads

    def flood_own_cmd(self) -> None:
        # A publisher and payloads made beforehand: the most puts per CPU second it can get.
        publisher = self.session.declare_publisher(keys.cmd_key("default", "r0"))
        put = publisher.put
        payloads = [command("r0", t) for t in range(PAYLOADS)]
        tick = tick0 = 0
        started = time.monotonic()
        while not self.stop.is_set():
            if self.paused():
                started, tick0 = time.monotonic(), tick
                continue
            for _ in range(BURST):
                put(payloads[tick % PAYLOADS])
                tick += 1
            self.sent["flood_own_cmd"] += BURST
            if self.flood_rate is not None:
                ahead = (tick - tick0) / self.flood_rate - (time.monotonic() - started)
                if ahead > 0 and self.stop.wait(ahead):
                    break
        publisher.undeclare()

    def big_puts(self) -> None:
        big = b"x" * BIG_BYTES
        while not self.stop.wait(0.5):
            if self.paused():
                continue
            for robot in ("r0", "r1"):
                self.session.put(keys.cmd_key("default", robot), big)
                self.sent["big_puts"] += 1

    def status_flood(self) -> None:
        payload = b'{"pad": "' + b"x" * NEAR_LIMIT_BYTES + b'"}'
        key = keys.status_key("default", "r0")
        while not self.stop.wait(0.002):
            if self.paused():
                continue
            self.session.put(key, payload)
            self.sent["status_flood"] += 1

    def denied_flood(self) -> None:
        key = keys.cmd_key("default", "r1")
        while not self.stop.wait(0.001):
            if self.paused():
                continue
            for _ in range(10):
                self.session.put(key, command("r1", 0))
            self.sent["denied_flood"] += 10


def lowest_priority() -> None:
    """Nice 19 for this process and every thread it starts from now on (zenoh's inherit it),
    and for its session's scheduling group: with Linux's autogroups (each session one group,
    sharing the CPU with the other groups whatever the nice of its processes) a process's own
    nice only ranks it against the rest of its group, and the attacker, a session of its own,
    would still get a full share."""
    os.nice(NICE)
    with contextlib.suppress(OSError):  # not Linux, or no autogroups: the nice above is all
        Path("/proc/self/autogroup").write_text(f"{NICE}\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", required=True, help="the world's endpoint")
    parser.add_argument("--zenoh-config", required=True, type=Path, help="agent-r0's login")
    parser.add_argument("--only", default=",".join(ATTACKS), help="comma-separated attacks")
    parser.add_argument("--flood-rate", type=float, default=None, help="own-cmd commands/s")
    parser.add_argument("--nice", action="store_true", help="at nice 19 (and its autogroup)")
    parser.add_argument("--sent", required=True, type=Path, help="JSON of messages sent")
    args = parser.parse_args(argv)
    only = tuple(a for a in args.only.split(",") if a)
    unknown = set(only) - set(ATTACKS)
    if unknown:
        parser.error(f"unknown attacks: {', '.join(sorted(unknown))}")
    if args.nice:
        lowest_priority()
    stop = threading.Event()
    toggles: list[int] = []
    signal.signal(signal.SIGUSR1, lambda *_: toggles.append(1))
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    options = ZenohOptions(mode="client", connect=(args.connect,), config_file=args.zenoh_config)
    with open_session(build_config(options)) as session:
        # The silent agent: r0's token, and never an answer.
        token = session.liveliness().declare_token(
            keys.agent_token_key("default", "r0", "intruder")
        )
        attack = Attack(session, stop, args.flood_rate)
        threads: list[threading.Thread] = []
        while not stop.wait(0.01):
            while toggles:
                toggles.pop()
                attack.toggle()
                if not threads:
                    threads = attack.start(only)
        if attack.on.is_set():
            attack.toggle()
        attack.on.set()  # let paused threads see the stop
        for thread in threads:
            thread.join(timeout=5)
        token.undeclare()
    args.sent.write_text(json.dumps({"sent": attack.sent, "attacking_s": round(attack.on_s, 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
