"""The attack bench's attacker: a process of its own holding one agent's login, at nice 19.

    python -m services.bench.attacker --connect E --zenoh-config agent-r0.json5 --sent F

It stands for a compromised agent on another machine. On the bench's one machine it runs at
nice 19, all its threads (zenoh's too: the niceness is set before its session opens, and the
threads it starts inherit it), so that it takes only the CPU the honest processes leave; the
bench prints its CPU seconds and the rates that reached the world beside the figures.

At once it holds r0's liveliness token and never answers (lockstep: every tick would wait for
it). On SIGUSR1 it starts the attacks named by `--only` (one thread each), on SIGINT or
SIGTERM it stops and writes how many messages each attack sent (JSON) to `--sent`:

- `flood_own_cmd`: r0's own cmd key, small valid-looking commands, as fast as it can (or at
  `--flood-rate` commands per second),
- `big_puts`: messages of `BIG_BYTES` on r0's cmd key and on r1's (denied), over zenoh's limit,
- `status_flood`: r0's status key, payloads just under zenoh's limit (the recorder hears them),
- `denied_flood`: r1's cmd key (denied: counted by the world's access-control watch).
"""

from __future__ import annotations

import argparse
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
        self.flood_rate = flood_rate
        """commands/s of the own-cmd flood; None: as fast as it can"""
        self.sent: dict[str, int] = {}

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
        key = keys.cmd_key("default", "r0")
        put = self.session.put
        tick = 0
        started = time.monotonic()
        while not self.stop.is_set():
            for _ in range(BURST):
                put(key, command("r0", tick))
                tick += 1
            self.sent["flood_own_cmd"] += BURST
            if self.flood_rate is not None:
                ahead = tick / self.flood_rate - (time.monotonic() - started)
                if ahead > 0 and self.stop.wait(ahead):
                    return

    def big_puts(self) -> None:
        big = b"x" * BIG_BYTES
        while not self.stop.wait(0.5):
            for robot in ("r0", "r1"):
                self.session.put(keys.cmd_key("default", robot), big)
                self.sent["big_puts"] += 1

    def status_flood(self) -> None:
        payload = b'{"pad": "' + b"x" * NEAR_LIMIT_BYTES + b'"}'
        key = keys.status_key("default", "r0")
        while not self.stop.wait(0.002):
            self.session.put(key, payload)
            self.sent["status_flood"] += 1

    def denied_flood(self) -> None:
        key = keys.cmd_key("default", "r1")
        while not self.stop.wait(0.001):
            for _ in range(10):
                self.session.put(key, command("r1", 0))
            self.sent["denied_flood"] += 10


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", required=True, help="the world's endpoint")
    parser.add_argument("--zenoh-config", required=True, type=Path, help="agent-r0's login")
    parser.add_argument("--only", default=",".join(ATTACKS), help="comma-separated attacks")
    parser.add_argument("--flood-rate", type=float, default=None, help="own-cmd commands/s")
    parser.add_argument("--sent", required=True, type=Path, help="JSON of messages sent")
    args = parser.parse_args(argv)
    only = tuple(a for a in args.only.split(",") if a)
    unknown = set(only) - set(ATTACKS)
    if unknown:
        parser.error(f"unknown attacks: {', '.join(sorted(unknown))}")
    os.nice(NICE)  # before any thread starts: zenoh's threads inherit it
    stop = threading.Event()
    go = threading.Event()

    def on_stop(signum: int, frame: object) -> None:
        stop.set()
        go.set()

    signal.signal(signal.SIGUSR1, lambda *_: go.set())
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_stop)
    options = ZenohOptions(mode="client", connect=(args.connect,), config_file=args.zenoh_config)
    with open_session(build_config(options)) as session:
        # The silent agent: r0's token, and never an answer.
        token = session.liveliness().declare_token(
            keys.agent_token_key("default", "r0", "intruder")
        )
        while not go.wait(0.1):
            pass
        attack = Attack(session, stop, args.flood_rate)
        threads = attack.start(only) if not stop.is_set() else []
        while not stop.wait(0.1):
            pass
        for thread in threads:
            thread.join(timeout=5)
        token.undeclare()
    args.sent.write_text(json.dumps(attack.sent if threads else {}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
