"""Counting rejections, reporting them at a bounded rate: the one rule every process uses.

A receiver that drops hostile or broken input counts every drop under a reason, and reports
each (subject, reason) at most once per `interval_s`, with how many came since the last report
and the running total. A flood of a million bad messages so costs a million counter updates
and about one report a second, never a million log lines or Events.

The subject (a robot id, a user, None) often comes from the sender: at most `max_subjects`
are kept apart, the rest are counted under None, so a sender inventing names cannot grow it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple


class Report(NamedTuple):
    """One due report of (subject, reason)."""

    subject: str | None
    reason: str
    since_last: int
    """drops since the previous report of this (subject, reason)"""
    total: int
    """drops of `reason` so far, all subjects"""
    detail: str
    """what the newest drop said"""


@dataclass
class _Pending:
    since_last: int = 0
    last_report: float = float("-inf")
    detail: str = ""


MAX_DETAIL = 200
"""characters of a drop's detail that are kept"""


@dataclass
class RateLimitedCounter:
    interval_s: float = 1.0
    """at most one report per (subject, reason) per this many wall seconds"""
    max_subjects: int = 1024
    totals: Counter[str] = field(default_factory=Counter)
    """drops per reason"""

    def __post_init__(self) -> None:
        self._pending: dict[tuple[str | None, str], _Pending] = {}
        self._subjects: set[str] = set()

    def count(
        self, subject: str | None, reason: str, detail: str, now: float, n: int = 1
    ) -> Report | None:
        """Count `n` drops at wall time `now` (s); their report if one is due at once (the
        first of its kind, or `interval_s` after the previous), else None (it waits for
        `due`)."""
        self.totals[reason] += n
        if subject is not None and subject not in self._subjects:
            if len(self._subjects) >= self.max_subjects:
                subject = None
            else:
                self._subjects.add(subject)
        pending = self._pending.setdefault((subject, reason), _Pending())
        pending.since_last += n
        pending.detail = detail[:MAX_DETAIL]
        if now - pending.last_report >= self.interval_s:
            return self._report(subject, reason, pending, now)
        return None

    def due(self, now: float, *, flush: bool = False) -> list[Report]:
        """Reports of drops not yet reported whose interval has passed at `now` (every one of
        them with `flush`, e.g. at the end of a run)."""
        return [
            self._report(subject, reason, pending, now)
            for (subject, reason), pending in self._pending.items()
            if pending.since_last and (flush or now - pending.last_report >= self.interval_s)
        ]

    def _report(self, subject: str | None, reason: str, pending: _Pending, now: float) -> Report:
        report = Report(subject, reason, pending.since_last, self.totals[reason], pending.detail)
        pending.since_last = 0
        pending.last_report = now
        return report
