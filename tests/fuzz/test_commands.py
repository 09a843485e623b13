"""Thousands of hostile command payloads over zenoh to a running real-time world.

Robots r0 and r1 have real agents; the test is the only sender on r2's key (and on unknown
robots' keys). Payloads: random bytes, non-objects, wrong JSON types and missing fields, NaN
and infinities (as JSON literals and as 1e999), huge finite values, unknown robot ids, ids that
do not match the key, stale and future ticks, payloads over the size limit. The world must keep
stepping, publish only finite states with speeds within the robots' limits, and count every
rejection under its reason: its summary and its `command_rejected` Events must agree with what
was sent.
"""

from __future__ import annotations

import json
import math
import re
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh
from hypothesis import HealthCheck, given, settings

from pursuit_msgs import keys
from pursuit_msgs.codec import MAX_PAYLOAD_BYTES, max_bytes
from pursuit_msgs.models import VelocityCommand
from tests.support.bus import Bus, watching
from tests.support.hostile import Hostile, hostile_commands, oversized
from tests.support.processes import REPO, Procs

SCENARIO = REPO / "tests" / "data" / "fuzz-world.yaml"
EXAMPLES = 3000
SPEED, TURN = 1.25, 3.0
"""r2's limits (m/s, rad/s): the scenario's speed and the default max_turn_rate"""
_TOTAL = re.compile(r"^(\w+): \d+ dropped \(total (\d+)\)")


def send_all(session: zenoh.Session, bus: Bus) -> Counter[str]:
    """Put EXAMPLES hostile payloads (plus a few oversized ones); what was sent, by reason."""
    sent: Counter[str] = Counter()
    known = frozenset({"r0", "r1", "r2"})

    def put(item: Hostile) -> None:
        state = bus.latest_state()
        tick = state.tick if state is not None else 0
        session.put(
            keys.cmd_key("default", item.robot),
            item.build(tick),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        sent[item.reason] += 1

    @settings(
        max_examples=EXAMPLES,
        database=None,
        derandomize=True,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(hostile_commands("r2", "r0", known))
    def fuzz(item: Hostile) -> None:
        put(item)

    fuzz()
    for size in (max_bytes(VelocityCommand), MAX_PAYLOAD_BYTES // 2, MAX_PAYLOAD_BYTES):
        put(oversized("r2", size))
    return sent


def reported_totals(bus: Bus) -> dict[str, int]:
    """The newest running total per reason in the world's command_rejected Events."""
    totals: dict[str, int] = {}
    for heard in bus.events_of("command_rejected"):
        match = _TOTAL.match(heard.message.detail)  # type: ignore[union-attr]
        if match:
            totals[match.group(1)] = max(totals.get(match.group(1), 0), int(match.group(2)))
    return totals


@pytest.mark.e2e
@pytest.mark.timeout(180)
def test_world_survives_and_counts_hostile_commands(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    summary = tmp_path / "summary.json"
    world = procs.start(
        "world", "world", str(SCENARIO), "--mode", "realtime", "--rate", "50",
        "--listen", endpoint, "--wait-agents", "0", "--summary", str(summary),
        # 500 hostile commands/s on r2's key are a flood by the quarantine's budget: here
        # every one of them must reach the gate and be counted.
        "--flood-budget", "0",
        stop_signal=signal.SIGINT,
    )  # fmt: skip
    for robot in ("r0", "r1"):
        procs.start(f"agent-{robot}", "agent", "--robot", robot, "--connect", endpoint)
    with watching(endpoint) as bus:
        assert bus.wait_state(min_tick=600, timeout=60)  # stale: ticks <= 200, procs.log("world")
        started = time.monotonic()
        sent = send_all(bus.session, bus)
        elapsed = time.monotonic() - started
        time.sleep(1.5)  # the last reports leave at most a second after their rejection
        assert world.poll() is None, procs.log("world")
        before = bus.latest_state()
        time.sleep(0.5)
        after = bus.latest_state()
        assert before is not None and after is not None and after.tick > before.tick
        world.signal_group(signal.SIGINT)
        procs.wait(world, 20)
        totals = reported_totals(bus)
        states = bus.states_since(0.0)
    print(f"sent {sum(sent.values())} hostile commands in {elapsed:.1f} s: {dict(sent)}")
    result = json.loads(summary.read_text())
    net = result["network"]
    rejected = net["commands_rejected"]
    assert "Traceback" not in procs.log("world")
    # Every rejection counted under its reason, in the summary and in the Events.
    assert not rejected.get("inbox_full"), rejected
    for reason in ("invalid", "non_finite", "oversized", "unknown_robot", "wrong_robot", "future"):
        assert rejected.get(reason, 0) == sent[reason], (reason, rejected, dict(sent))
        assert totals.get(reason, 0) == sent[reason], (reason, totals)
    # A huge command whose tick went stale on the way (a lag over the 0.5 s window) is stale.
    late = rejected.get("stale", 0) - sent["stale"]
    assert 0 <= late <= 0.05 * sent["accepted"] and totals.get("stale") == rejected["stale"]
    assert net["commands_by_robot"]["r2"] == sent["accepted"] - late
    # Nothing non-finite or beyond the limits ever came out of the physics.
    for state in states:
        for body in (state.goal, *state.robots):
            values = [body.pose.x, body.pose.y, body.pose.theta, body.twist.v, body.twist.w]
            assert all(math.isfinite(v) for v in values), state
        r2 = next(r for r in state.robots if r.id == "r2")
        assert abs(r2.twist.v) <= SPEED + 1e-9 and abs(r2.twist.w) <= TURN + 1e-9
        assert abs(r2.pose.x) < 1e4 and abs(r2.pose.y) < 1e4
    # The agents' robots kept closing in on the goal.
    final = states[-1]
    for robot in ("r0", "r1"):
        body = next(r for r in final.robots if r.id == robot)
        assert math.hypot(body.pose.x, body.pose.y) < 400 - 0.5 * SPEED * final.stamp
