"""The one rate-limited counter, the lockstep world's rule for silent agents, and the
access-control watch's reading of zenoh's log (canned lines)."""

from __future__ import annotations

import os
import time

import pytest

from services.runtime.acl_log import READ_BYTES, DenialWatch
from services.runtime.rate_limit import RateLimitedCounter
from services.world.responsiveness import PROBATION_TIMEOUTS, Responsiveness


def test_counter_reports_at_once_then_at_most_once_an_interval() -> None:
    counter = RateLimitedCounter(interval_s=1.0)
    first = counter.count("r0", "invalid", "bad", 0.0)
    assert first is not None and (first.since_last, first.total) == (1, 1)
    assert counter.count("r0", "invalid", "bad again", 0.5, n=9) is None
    assert counter.count("r1", "invalid", "other robot", 0.6) is not None  # its own subject
    assert counter.due(0.9) == []
    (late,) = counter.due(1.0)
    assert (late.subject, late.since_last, late.total, late.detail) == ("r0", 9, 11, "bad again")
    assert counter.due(5.0) == [] and counter.totals == {"invalid": 11}


def test_counter_bounds_its_subjects() -> None:
    counter = RateLimitedCounter(interval_s=1.0, max_subjects=2)
    for k in range(100):
        counter.count(f"x{k}", "unknown", "", 0.0)
    assert {r.subject for r in counter.due(2.0, flush=True)} <= {"x0", "x1", None}


def test_a_silent_agent_is_absent_until_heard_and_its_probation_is_over() -> None:
    watch = Responsiveness(command_timeout=0.5)
    probation = 0.5 * PROBATION_TIMEOUTS
    assert watch.missed(["r0"], now=10.0) == ["r0"]
    assert watch.missed(["r0"], now=10.5) == []  # once absent, no more timeouts for it
    assert not watch.waited_for("r0") and watch.waited_for("r1")
    assert watch.returning({"r0": 11.0}, now=11.0) == []  # heard, but on probation
    assert watch.returning({}, now=10.0 + probation) == []  # over, but not heard
    assert watch.returning({"r0": 12.0}, now=10.0 + probation) == ["r0"]
    assert watch.waited_for("r0")
    # A second absence doubles the probation: a flapping agent costs less and less.
    watch.missed(["r0"], now=100.0)
    assert watch.returning({"r0": 101.0}, now=100.0 + probation) == []
    assert watch.returning({"r0": 101.0}, now=100.0 + 2 * probation) == ["r0"]
    assert watch.absences == {"r0": 2}


ZID = b"\x1b[2m2026-12-15T05:14:03Z\x1b[0m \x1b[35mTRACE\x1b[0m zenoh::net::routing::interceptor"


def decision(allowed: bool, what: str, key: str, cached: bool = False) -> bytes:
    verdict = "is authorized to" if allowed else "is unauthorized to"
    head = "Using cached result: 1a2b" if cached else "1a2b on agent-r2"
    return ZID + f" {head} {verdict} {what} on {key}\n".encode()


def test_the_watch_counts_refusals_and_not_permission_caching() -> None:
    watch = DenialWatch(report_interval_s=1.0)
    caching = ZID + b" ACL (ingress): caching permissions for `pursuit/default/robot/r0/cmd` ...\n"
    key = "pursuit/default/robot/r0/cmd"
    lines = caching + b"".join(
        decision(k == "Put (ingress)", k, key)
        for k in ("Query (ingress)", "Reply (ingress)", "Put (ingress)", "Delete (ingress)")
    )
    watch._take(lines)
    assert watch.by_kind() == {}  # what zenoh works out for a new key is no refusal
    watch._take(b"".join(decision(False, "Put (ingress)", key, cached=True) for _ in range(5)))
    watch._take(decision(True, "Put (ingress)", "pursuit/default/robot/r2/cmd", cached=True))
    assert watch.by_kind() == {"Put (ingress)": 5}
    (report,) = watch.reports(0.0, flush=True)
    assert "Put (ingress)" in report and key in report and "(total 5)" in report


def test_the_watch_counts_each_kind_of_refusal_and_keeps_the_last_key() -> None:
    watch = DenialWatch(report_interval_s=1.0)
    lines = b"".join(
        [
            decision(True, "Put (ingress)", "pursuit/default/robot/r0/cmd", cached=True) * 50,
            decision(False, "Put (ingress)", "pursuit/default/robot/r1/cmd", cached=True),
            decision(False, "Query (egress)", "pursuit/default/map"),
            decision(False, "Put (ingress)", "pursuit/default/robot/r2/cmd"),
            decision(True, "Put (egress)", "pursuit/default/state") * 50,
        ]
    )
    watch._take(lines)
    assert watch.denied == 3
    assert watch.by_kind() == {"Put (ingress)": 2, "Query (egress)": 1}
    reports = watch.reports(0.0, flush=True)
    assert any("Put (ingress)" in r and r.endswith("pursuit/default/robot/r2/cmd") for r in reports)


def test_the_watch_reads_what_is_written_to_descriptor_1_and_frees_it(
    capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """zenoh writes its log to descriptor 1: the watch reads it from its file in memory, frees
    what it has read, and leaves the process's own output where it was."""
    monkeypatch.setenv("RUST_LOG", "error")  # the watch adds its target; undone after
    line = decision(False, "Put (ingress)", "pursuit/default/robot/r1/cmd", cached=True)
    n = 30_000  # some 4 MB: more than one read
    with DenialWatch() as watch:
        for _ in range(n // 100):
            os.write(1, line * 100)
        os.write(1, b"a warning of zenoh's own\n")
        print("the process's own output")
        deadline = time.monotonic() + 10
        while watch.denied < n and time.monotonic() < deadline:
            time.sleep(0.01)
        held = os.fstat(watch._log_fd).st_blocks * 512  # bytes the file still holds
        assert watch.denied == n
    assert held <= 2 * READ_BYTES, held
    out, err = capfd.readouterr()
    assert "the process's own output" in out and b"unauthorized" not in out.encode()
    assert "a warning of zenoh's own" in err
