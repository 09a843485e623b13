"""Which live agents the lockstep world waits for.

A lockstep tick waits for every robot whose agent holds its liveliness token. An agent that
holds its token and never answers (frozen, broken or hostile) would make every tick wait the
whole command timeout. So a robot whose agent let one wait time out is *absent*: the world
stops it, says so (`agent_unresponsive`) and waits for it no more. It is waited for again
(`agent_responsive`) once its agent has been heard from again (any command that names its
robot, of whatever tick) and its probation is over: `PROBATION_TIMEOUTS` command timeouts the
first time, twice as long at each new absence. An agent that answers once and falls silent
again, over and over, so costs one timeout per probation, less and less often: at most one
timeout in `PROBATION_TIMEOUTS + 1` of wall time. Agents that always answer in time are never
absent, and their runs stay deterministic.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

PROBATION_TIMEOUTS = 20.0
"""an absent agent's first probation, in command timeouts"""
MAX_PROBATION_S = 3600.0


@dataclass
class _Absence:
    since: float
    """wall s (monotonic) when it became absent"""
    until: float
    """wall s before which it is not waited for again, whatever it sends"""


@dataclass
class Responsiveness:
    command_timeout: float
    """wall s"""
    absences: Counter[str] = field(default_factory=Counter)
    """times each robot's agent became absent"""

    def __post_init__(self) -> None:
        self._absent: dict[str, _Absence] = {}

    def waited_for(self, robot_id: str) -> bool:
        return robot_id not in self._absent

    def absent(self) -> list[str]:
        return list(self._absent)

    def missed(self, robot_ids: Iterable[str], now: float) -> list[str]:
        """The agents of `robot_ids` let a wait time out at wall time `now`: absent from now
        on. Returns those that were not absent already."""
        out = []
        for rid in robot_ids:
            if rid in self._absent:
                continue
            self.absences[rid] += 1
            probation = self.command_timeout * PROBATION_TIMEOUTS * 2 ** (self.absences[rid] - 1)
            self._absent[rid] = _Absence(now, now + min(probation, MAX_PROBATION_S))
            out.append(rid)
        return out

    def returning(self, heard: dict[str, float], now: float) -> list[str]:
        """Absent robots to wait for again at wall time `now`, given when each was last heard
        from (`heard`: robot id -> wall s of its newest command that named it)."""
        back = [
            rid
            for rid, absence in self._absent.items()
            if now >= absence.until and heard.get(rid, float("-inf")) > absence.since
        ]
        for rid in back:
            del self._absent[rid]
        return back
