"""The world's inbox of velocity commands: input hygiene and the watchdog (docs/INTERFACES.md §2).

Nothing reaches the physics unchecked. A command is dropped, counted under one reason and
reported (rate-limited) when it

- `invalid`: does not decode or validate as a VelocityCommand (bad JSON, missing field, ...),
- `non_finite`: carries NaN or an infinity,
- `oversized`: is larger than a command can be (`pursuit_msgs.codec.MAX_BYTES`; dropped by the
  inbox before it is copied, counted here),
- `unknown_robot`: arrives on the cmd key of a robot the world does not have,
- `wrong_robot`: names another robot than the one of its key, or (in an agent host's
  CommandBatch) a robot that host does not drive,
- `repeated`: names a robot a second time in one CommandBatch (the first is taken),
- `stale`: answers a tick older than the one the world waits for (lockstep), older than the
  newest command already taken for that robot, or older than `command_timeout` (realtime),
- `future`: answers a tick the world has not published yet,
- `inbox_full`: came while its robot's FIFO in the inbox was full, which drops that robot's
  oldest (counted by the inbox, reported here; a flood on one robot's key drops only that
  robot's commands),
- `flood`: is for a robot the world quarantined for flooding its key
  (services/world/quarantine.py; `hold`): heard before its key was unheard.

An agent host's CommandBatch (`host/{host}/cmd`) is checked command by command
(`offer_batch`): a bad command is rejected alone, under its robot when it names one of the
world's robots (under no robot when it does not even decode), and the others are taken as if
each had come on its robot's key. A command that does not decode is counted under the robot it
names if that is one of the host's, else under no robot.

An accepted command is kept as sent (finite, by the codec); `World.step` is the one place that
saturates it to the robot's limits (0 <= v <= speed, |w| <= max_turn_rate).

Watchdog: a robot whose newest accepted command was received more than `command_timeout` wall
seconds ago (lockstep: that does not answer the tick being stepped), or that never got one,
gets v = w = 0; `robot_stopped` and `robot_resumed` mark
the transitions (a robot that never had a command is reported stopped once).
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.views import BadItem, CommandView, decode_command, decode_command_batch
from services.runtime.mailbox import Received
from services.runtime.rate_limit import RateLimitedCounter, Report

REASONS = (
    "invalid",
    "non_finite",
    "oversized",
    "unknown_robot",
    "wrong_robot",
    "repeated",
    "stale",
    "future",
    "inbox_full",
    "flood",
)

TAKEN_MEMORY = 1024
"""ticks of commands taken remembered per robot, to tell a repeat (2 s of lockstep at 500
ticks/s)"""


class Notice(NamedTuple):
    """Something the world reports as an Event."""

    kind: str
    robot_id: str | None
    detail: str


@dataclass
class _Latest:
    tick: int
    v: float
    w: float
    wall: float


@dataclass
class CommandGate:
    robot_ids: list[str]
    command_timeout: float
    """wall seconds"""
    report_interval: float = 1.0
    """at most one command_rejected Event per (robot, reason) per this many wall seconds"""
    accepted: int = 0
    duplicates: int = 0
    """repeats of an answer already taken (lockstep re-sends, or one command handed over by
    two subscribers while they overlap) and commands superseded while they overlap: dropped,
    not reported"""

    def __post_init__(self) -> None:
        self._index = {rid: i for i, rid in enumerate(self.robot_ids)}
        self._latest: list[_Latest | None] = [None] * len(self.robot_ids)
        self.accepted_by_robot = [0] * len(self.robot_ids)
        self.heard = [float("-inf")] * len(self.robot_ids)
        """per robot, wall s of the newest command that named it, of whatever tick"""
        self._stopped: list[bool | None] = [None] * len(self.robot_ids)  # None: not yet known
        self._counter = RateLimitedCounter(self.report_interval, max_subjects=len(self.robot_ids))
        self._due: list[Report] = []
        self._inbox_seen: dict[tuple[str, str | None], int] = {}
        self._by_robot: dict[str, Counter[str]] = {rid: Counter() for rid in self.robot_ids}
        self._taken: list[set[int]] = [set() for _ in self.robot_ids]
        """per robot, the ticks of its last `TAKEN_MEMORY` commands taken"""
        self._taken_order: list[deque[int]] = [deque() for _ in self.robot_ids]
        self._held: set[int] = set()
        """robots quarantined: stopped, their commands dropped (`flood`)"""
        self._reordered_until = float("-inf")
        """wall s until which commands may come out of order (`expect_reordering`)"""

    def expect_reordering(self, until: float) -> None:
        """The world's cmd subscribers changed: until wall time `until`, the old and the new
        one hand commands over on two threads, so a robot's command may come after a newer one
        of its own was taken. Such a one is superseded, not stale: dropped and counted as a
        duplicate, not reported."""
        self._reordered_until = max(self._reordered_until, until)

    def hold(self, robot_id: str) -> None:
        """Stop robot `robot_id` from the next step on and drop its commands (`flood`) until
        `release`."""
        index = self._index[robot_id]
        self._held.add(index)
        self._latest[index] = None

    def release(self, robot_id: str) -> None:
        self._held.discard(self._index[robot_id])

    def rejected_by_robot(self) -> dict[str, dict[str, int]]:
        """Commands dropped per robot of the world and reason (robots with none left out)."""
        return {rid: dict(c) for rid, c in self._by_robot.items() if c}

    @property
    def rejected(self) -> Counter[str]:
        """Commands dropped, per reason."""
        return self._counter.totals

    def offer(self, sample: Received, *, newest_tick: int, oldest_tick: int) -> str | None:
        """Check one received command against the world's published tick `newest_tick` and the
        oldest tick still accepted; keep it, or return the reason it was dropped."""
        rid = keys.robot_id_of(sample.key)
        index = self._index.get(rid) if rid is not None else None
        if index is None:
            return self._reject(rid, "unknown_robot", sample.key, sample.wall)
        if index in self._held:
            return self._reject(
                rid, "flood", "quarantined: its commands are not taken", sample.wall
            )
        try:
            cmd = decode_command(sample.payload)
        except DecodeError as exc:
            return self._reject(rid, exc.category, exc.reason, sample.wall)
        if cmd.robot_id != rid:
            return self._reject(rid, "wrong_robot", f"names {cmd.robot_id!r}", sample.wall)
        return self._take(index, cmd, sample.wall, newest_tick, oldest_tick)

    def offer_batch(
        self,
        sample: Received,
        driver: Callable[[str], str | None],
        *,
        newest_tick: int,
        oldest_tick: int,
    ) -> list[str]:
        """Check an agent host's CommandBatch command by command (`offer` for each, plus: its
        robot is driven by the host of the key, `driver(robot) == host`, and named once);
        the robots whose command was kept."""
        host = keys.host_of(sample.key)
        try:
            items = decode_command_batch(sample.payload)
        except DecodeError as exc:
            self._reject(None, exc.category, f"{sample.key}: {exc.reason}", sample.wall)
            return []
        taken: list[str] = []
        named: set[str] = set()
        for cmd in items:
            if isinstance(cmd, BadItem):
                # under its robot if it names one of the host's, else under no robot
                who = cmd.robot_id
                subject = who if who in self._index and driver(who) == host else None
                error = cmd.error
                self._reject(subject, error.category, f"{sample.key}: {error.reason}", sample.wall)
                continue
            rid = cmd.robot_id
            index = self._index.get(rid)
            if index is None:
                self._reject(rid, "unknown_robot", f"{rid!r} in {sample.key}", sample.wall)
            elif host is None or driver(rid) != host:
                self._reject(rid, "wrong_robot", f"host {host} does not drive it", sample.wall)
            elif rid in named:
                self._reject(rid, "repeated", f"twice in one batch of {host}", sample.wall)
            else:
                named.add(rid)
                if self._take(index, cmd, sample.wall, newest_tick, oldest_tick) is None:
                    taken.append(rid)
        return taken

    def _take(
        self, index: int, cmd: CommandView, wall: float, newest_tick: int, oldest_tick: int
    ) -> str | None:
        rid = self.robot_ids[index]
        if index in self._held:
            return self._reject(rid, "flood", "quarantined: its commands are not taken", wall)
        self.heard[index] = wall
        if cmd.tick > newest_tick:
            return self._reject(rid, "future", f"tick {cmd.tick} > {newest_tick}", wall)
        latest = self._latest[index]
        floor = max(oldest_tick, latest.tick if latest is not None else 0)
        superseded = latest is not None and cmd.tick < latest.tick and wall < self._reordered_until
        if cmd.tick < floor and (cmd.tick in self._taken[index] or superseded):
            # An answer to a tick already answered and stepped: the agent answered a re-sent
            # observation again, or two subscribers handed one command over while they
            # overlapped (or one of theirs came after a newer one: `expect_reordering`). Not an
            # input error: dropped and counted, not reported. (A repeat of the newest tick's
            # answer, still to be stepped, replaces it.)
            self.duplicates += 1
            return "duplicate"
        if cmd.tick < floor:
            return self._reject(rid, "stale", f"tick {cmd.tick} < {floor}", wall)
        self._latest[index] = _Latest(cmd.tick, cmd.v, cmd.w, wall)
        taken, order = self._taken[index], self._taken_order[index]
        taken.add(cmd.tick)
        order.append(cmd.tick)
        if len(order) > TAKEN_MEMORY:
            taken.discard(order.popleft())
        self.accepted += 1
        self.accepted_by_robot[index] += 1
        return None

    def note_inbox_drops(
        self,
        full: Mapping[str | None, int],
        oversized: Mapping[str | None, int],
        wall: float,
    ) -> None:
        """Account for the commands the inbox dropped: its running totals per cmd key (None:
        keys of no robot) of drops because the key's FIFO was full and of oversized ones."""
        for reason, totals in (("inbox_full", full), ("oversized", oversized)):
            for key, total in list(totals.items()):
                seen = self._inbox_seen.get((reason, key), 0)
                if total <= seen:
                    continue
                self._inbox_seen[(reason, key)] = total
                rid = keys.robot_id_of(key) if key is not None else None
                detail = f"{reason.replace('_', ' ')} on {key or 'a cmd key of no robot'}"
                for _ in range(total - seen):
                    self._reject(rid, reason, detail, wall)

    def last_tick_of(self, key: str) -> int | None:
        """The tick of the newest command taken from the cmd key `key`."""
        rid = keys.robot_id_of(key)
        index = self._index.get(rid) if rid is not None else None
        return None if index is None else self.last_tick(index)

    def answered(self, index: int, tick: int) -> bool:
        latest = self._latest[index]
        return latest is not None and latest.tick == tick

    def last_tick(self, index: int) -> int | None:
        latest = self._latest[index]
        return None if latest is None else latest.tick

    def velocities(
        self, now: float, *, require_tick: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, list[Notice]]:
        """(v, w) per robot for the next step at wall time `now`, watchdog applied, and the
        stop/resume transitions. With `require_tick` (lockstep) a command is fresh if and only
        if it answers that tick, however long ago it came (the world waited for it)."""
        n = len(self.robot_ids)
        v = np.zeros(n)
        w = np.zeros(n)
        notices: list[Notice] = []
        for i, latest in enumerate(self._latest):
            if latest is None:
                fresh = False
            elif require_tick is None:
                fresh = now - latest.wall <= self.command_timeout
            else:  # lockstep: the wait for this tick's commands already bounded their age
                fresh = latest.tick == require_tick
            if fresh and latest is not None:
                v[i], w[i] = latest.v, latest.w
                if self._stopped[i]:
                    notices.append(Notice("robot_resumed", self.robot_ids[i], "commands back"))
                self._stopped[i] = False
            elif self._stopped[i] is not True:
                if i in self._held:
                    detail = "quarantined for flooding its cmd key"
                elif latest is None:
                    detail = "no command yet"
                elif require_tick is not None and latest.tick != require_tick:
                    detail = f"no command for tick {require_tick} (newest: {latest.tick})"
                else:
                    detail = f"newest command {now - latest.wall:.2f} s old (tick {latest.tick})"
                notices.append(Notice("robot_stopped", self.robot_ids[i], detail))
                self._stopped[i] = True
        return v, w, notices

    def start_clock(self, tick: int, now: float, live: set[str]) -> None:
        """The run starts stepping at wall time `now`, at `tick`: a command answering `tick`
        of a robot with a `live` agent counts as taken at `now` (one whose agent has gone
        keeps its age). While the world waited for the last agents to answer, the
        first ones' answers grew old: past the command timeout, every such robot would be
        stopped at the first step and resumed at the next (two events each)."""
        for rid, latest in zip(self.robot_ids, self._latest, strict=True):
            if latest is not None and latest.tick == tick and rid in live:
                latest.wall = now

    def stopped(self) -> list[str]:
        return [rid for rid, s in zip(self.robot_ids, self._stopped, strict=True) if s is True]

    def reports(self, now: float, *, flush: bool = False) -> list[Notice]:
        """command_rejected notices due at wall time `now` (all pending ones with `flush`)."""
        due, self._due = self._due, []
        due += self._counter.due(now, flush=flush)
        return [
            Notice(
                "command_rejected",
                r.subject,
                f"{r.reason}: {r.since_last} dropped (total {r.total}); last: {r.detail}",
            )
            for r in due
        ]

    def _reject(self, rid: str | None, reason: str, detail: str, wall: float) -> str:
        # Ids of unknown robots come from the sender: they are all counted under None.
        subject = rid if reason != "unknown_robot" else None
        if subject is not None and subject in self._by_robot:
            self._by_robot[subject][reason] += 1
        report = self._counter.count(subject, reason, detail, wall)
        if report is not None:
            self._due.append(report)
        return reason
