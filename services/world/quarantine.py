"""Which robots' cmd keys the world stops hearing: a budget of commands per observation.

A well-behaved agent sends one command per observation it takes (it keeps only the newest), so
over a window of `WINDOW_S` wall seconds a robot's agent sends at most as many commands as the
world put observations to that robot. A robot whose cmd key carries more than
`PER_OBSERVATION` commands per observation put to it, plus `SLACK` a window, is
*quarantined*: the world stops it, says so (`agent_quarantined`, reason `flood`), and stops
subscribing to its cmd key, so that zenoh does not route its flood to the world at all (and,
when no one else subscribes, a client's zenoh does not even send it). Every flood message
would otherwise cost CPU at each step of the way: the router, the hand-over into Python, the
decode; with the key unheard, it costs the world nothing.

A flood does not wait for its window's end: a robot that has already sent `EARLY` times what
its window would allow were no further observation put to it (`PER_OBSERVATION` per
observation put so far, plus the whole `SLACK`) is quarantined at the next judgement, within
a quarter of a window (a flood of 20 000 commands/s passes that bound within 20 ms of a
window's start, and would otherwise reach the world's Python for a whole window). The factor
keeps the early verdict at least as lenient as the end's for an honest agent whose late
answers arrive in one burst.

After its probation (`PROBATION_S` the first time, twice as long at each new quarantine, at
most `MAX_PROBATION_S`) the world hears the key again: the *probe*. A robot over budget in the
probe's first window is quarantined again at once, with the longer probation; one within it is
readmitted (`agent_readmitted`). Its commands count again from the next observation; in
lockstep it is waited for once it answers (services/world/responsiveness.py does the rest).
Commands the world hears from a quarantined robot before its key is unheard are dropped and
counted (`flood`); the ones it no longer hears cannot be counted: the quarantine's span is
what is reported.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field

WINDOW_S = 0.25
"""wall s over which a robot's commands are held against its budget"""
PER_OBSERVATION = 4.0
"""commands a window may carry per observation put to the robot in it (an honest agent: 1)"""
SLACK = 25
"""commands a window may carry beyond that: an agent that just joined, or a burst of late
answers"""
EARLY = 2.0
"""within a window, a robot over this many times its budget so far is quarantined at once"""
PROBATION_S = 5.0
"""wall s a robot stays quarantined the first time"""
MAX_PROBATION_S = 300.0


@dataclass(frozen=True)
class Verdict:
    robot_id: str
    commands: int
    """commands on its key in the window"""
    budget: float
    """commands the window allowed"""
    window_s: float
    probation_s: float
    early: bool = False
    """judged before its window's end: over `EARLY` times `budget`"""

    def detail(self) -> str:
        budget = f"budget {self.budget:.0f}"
        over = f"{EARLY:g} x {budget} so far" if self.early else budget
        return (
            f"flood: {self.commands} commands in {self.window_s:.2f} s, over {over}; its cmd "
            f"key is not heard for {self.probation_s:g} s"
        )


@dataclass
class Quarantine:
    robot_ids: list[str]
    window_s: float = WINDOW_S
    per_observation: float = PER_OBSERVATION
    slack: int = SLACK
    probation_s: float = PROBATION_S
    times: Counter[str] = field(default_factory=Counter)
    """quarantines per robot"""

    def __post_init__(self) -> None:
        self._until: dict[str, float] = {}
        """quarantined robots: wall s when their probation ends"""
        self._quarantined: frozenset[str] = frozenset()
        self._probing: set[str] = set()
        """robots heard again whose probe window is under way"""
        self._known = frozenset(self.robot_ids)
        self._window_start: float | None = None
        self._commands_at_start: dict[str, int] = {}
        self._observations_at_start: dict[str, int] = {}

    @property
    def quarantined(self) -> frozenset[str]:
        """Robots whose cmd key is not heard now."""
        return self._quarantined

    def judge(
        self, commands: Mapping[str, int], observations: Mapping[str, int], now: float
    ) -> tuple[list[Verdict], list[str]]:
        """At wall time `now`, given each robot's running totals of commands heard on its key
        and of observations put to it: the robots quarantined now, and the probed ones
        readmitted now (readmissions once a window; within one, only the `EARLY` verdicts)."""
        if self._window_start is None:
            self._start_window(commands, observations, now)
            return [], []
        elapsed = now - self._window_start
        over = self.window_over(now)
        verdicts = []
        # Only a robot heard on its own key can be over its budget (never below `slack`): the
        # others are not looked at (a host's robots, 1000 of them, answer on the host's key).
        for rid in [r for r in commands if r in self._known]:
            if rid in self._until:
                continue
            sent = commands[rid] - self._commands_at_start.get(rid, 0)
            put = observations.get(rid, 0) - self._observations_at_start.get(rid, 0)
            if over:
                budget = self.per_observation * put + self.slack * elapsed / self.window_s
                flooding = sent > budget
            else:
                budget = self.per_observation * put + self.slack
                flooding = sent > EARLY * budget
            if flooding:
                self.times[rid] += 1
                probation = min(self.probation_s * 2 ** (self.times[rid] - 1), MAX_PROBATION_S)
                self._until[rid] = now + probation
                verdicts.append(Verdict(rid, sent, budget, elapsed, probation, early=not over))
        self._quarantined = frozenset(self._until)
        if not over:
            return verdicts, []
        readmitted = [rid for rid in self._probing if rid not in self._until]
        self._probing.clear()
        self._start_window(commands, observations, now)
        return verdicts, readmitted

    def window_over(self, now: float) -> bool:
        """Whether `judge` at `now` would hold a whole window against the budgets, and start
        the next (if not, it gives only the `EARLY` verdicts)."""
        return self._window_start is None or now - self._window_start >= self.window_s

    def probes_due(self, now: float) -> list[str]:
        """Quarantined robots whose probation is over at wall time `now`: heard again from
        now on, judged at the end of the window under way (a new quarantine doubles it)."""
        due = [rid for rid, until in self._until.items() if now >= until]
        for rid in due:
            del self._until[rid]
            self._probing.add(rid)
        self._quarantined = frozenset(self._until)
        return due

    def _start_window(
        self, commands: Mapping[str, int], observations: Mapping[str, int], now: float
    ) -> None:
        self._window_start = now
        self._commands_at_start = dict(commands)
        self._observations_at_start = dict(observations)


def by_robot(totals: Mapping[str | None, int], robot_of: Mapping[str, str]) -> dict[str, int]:
    """Running totals per cmd key (`FairInbox.arrived`) as totals per robot id."""
    return {robot_of[key]: n for key, n in totals.items() if key is not None and key in robot_of}
