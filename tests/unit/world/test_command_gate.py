"""The world's command inbox: every kind of bad command is dropped and counted, good ones are
kept as sent for the world to saturate (one clamp rule), the watchdog stops and resumes
robots, reports are rate-limited, and a flood on one robot's key drops no other robot's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_msgs import keys
from pursuit_msgs.codec import max_bytes_for_key
from services.runtime.mailbox import BoundedFifo, FairInbox, LatestByKey, LatestSlot, Received
from services.world.command_gate import CommandGate
from sim_world.scenario import Scenario
from sim_world.world import World


def gate(timeout: float = 0.5) -> CommandGate:
    return CommandGate(robot_ids=["r0", "r1"], command_timeout=timeout)


def two_robot_world() -> World:
    scenario = Scenario.model_validate(
        {
            "name": "two",
            "goal": {"start": [0, 0]},
            "robots": [
                {"id": "r0", "start": [-5, 0], "speed": 1.25, "max_turn_rate": 3.0, "law": "vpgl"},
                {"id": "r1", "start": [5, 0], "speed": 2.0, "max_turn_rate": 1.0, "law": "vpgl"},
            ],
        }
    )
    return World(scenario)


def cmd(
    robot: str,
    tick: int,
    v: float = 1.0,
    w: float = 0.1,
    *,
    key_robot: str | None = None,
    wall: float = 0.0,
    **extra: object,
) -> Received:
    body = {"robot_id": robot, "tick": tick, "stamp": tick * 0.01, "v": v, "w": w, **extra}
    return Received(keys.cmd_key("default", key_robot or robot), json.dumps(body).encode(), wall)


def raw(robot: str, payload: bytes, wall: float = 0.0) -> Received:
    return Received(keys.cmd_key("default", robot), payload, wall)


@pytest.mark.parametrize(
    ("sample", "reason"),
    [
        (raw("r0", b"not json"), "invalid"),
        (raw("r0", b'{"robot_id": "r0", "tick": 3}'), "invalid"),
        (raw("r0", b'{"robot_id":"r0","tick":3,"stamp":0,"v":NaN,"w":0}'), "non_finite"),
        (raw("r0", b'{"robot_id":"r0","tick":3,"stamp":0,"v":1e999,"w":0}'), "non_finite"),
        (cmd("r9", 3), "unknown_robot"),
        (cmd("r1", 3, key_robot="r0"), "wrong_robot"),
        (cmd("r0", 2), "stale"),
        (cmd("r0", 4), "future"),
        (raw("r0", b"\xff\xfe" * 10), "invalid"),
        (raw("r0", b" " * 1025), "oversized"),
    ],
)
def test_bad_commands_are_dropped_with_their_reason(sample: Received, reason: str) -> None:
    g = gate()
    assert g.offer(sample, newest_tick=3, oldest_tick=3) == reason
    assert g.rejected[reason] == 1
    assert g.accepted == 0
    v, w, _ = g.velocities(0.0)
    assert not v.any() and not w.any()


def test_one_clamp_rule_the_worlds() -> None:
    """The gate keeps a command as sent; `World.step` saturates it: 0 <= v <= speed (a robot
    never reverses, whatever a command says) and |w| <= max_turn_rate."""
    g = gate()
    assert g.offer(cmd("r0", 0, v=50.0, w=-9.0), newest_tick=0, oldest_tick=0) is None
    assert g.offer(cmd("r1", 0, v=-50.0, w=9.0), newest_tick=0, oldest_tick=0) is None
    v, w, notices = g.velocities(0.1)
    assert v.tolist() == [50.0, -50.0] and w.tolist() == [-9.0, 9.0]
    assert notices == []
    world = two_robot_world()
    world.step(v, w)
    assert world.robot_velocities().tolist() == [[1.25, -3.0], [0.0, 1.0]]


def test_an_older_tick_than_the_newest_taken_is_stale() -> None:
    g = gate()
    assert g.offer(cmd("r0", 10), newest_tick=10, oldest_tick=0) is None
    assert g.offer(cmd("r0", 9), newest_tick=10, oldest_tick=0) == "stale"
    assert g.offer(cmd("r0", 10, v=0.5), newest_tick=10, oldest_tick=0) is None  # a repeat
    assert g.velocities(0.0)[0][0] == 0.5


def test_a_late_repeat_of_a_stepped_answer_is_a_duplicate_not_a_rejection() -> None:
    g = gate()
    assert g.offer(cmd("r0", 4), newest_tick=4, oldest_tick=4) is None
    assert g.offer(cmd("r0", 4), newest_tick=5, oldest_tick=5) == "duplicate"
    assert g.offer(cmd("r0", 3), newest_tick=5, oldest_tick=5) == "stale"
    assert g.duplicates == 1 and g.rejected == {"stale": 1}
    assert next(n.detail for n in g.reports(0.0)).startswith("stale")


def test_while_subscribers_overlap_an_older_command_is_superseded_not_stale() -> None:
    # After a change of the world's cmd subscribers, the old one may hand a robot's command
    # over after the new one handed over a newer command of the same robot.
    g = gate()
    assert g.offer(cmd("r0", 10, wall=5.0), newest_tick=10, oldest_tick=0) is None
    g.expect_reordering(6.0)
    assert g.offer(cmd("r0", 9, wall=5.5), newest_tick=10, oldest_tick=0) == "duplicate"
    assert g.duplicates == 1 and g.rejected == {}
    assert g.offer(cmd("r0", 8, wall=6.5), newest_tick=10, oldest_tick=0) == "stale"  # after it
    assert g.velocities(5.2)[0][0] == 1.0  # tick 10's command stands


def test_watchdog_stops_and_resumes_with_one_notice_each() -> None:
    g = gate(timeout=0.5)
    g.offer(cmd("r0", 0, wall=0.0), newest_tick=0, oldest_tick=0)
    g.offer(cmd("r1", 0, wall=0.0), newest_tick=0, oldest_tick=0)
    assert g.velocities(0.4)[2] == []
    v, _, notices = g.velocities(0.6)
    assert v.tolist() == [0.0, 0.0]
    assert [(n.kind, n.robot_id) for n in notices] == [
        ("robot_stopped", "r0"),
        ("robot_stopped", "r1"),
    ]
    assert g.velocities(0.7)[2] == []  # said once
    g.offer(cmd("r0", 5, wall=0.8), newest_tick=5, oldest_tick=0)
    v, _, notices = g.velocities(0.9)
    assert v[0] == 1.0
    assert [(n.kind, n.robot_id) for n in notices] == [("robot_resumed", "r0")]
    assert g.stopped() == ["r1"]


def test_a_robot_never_commanded_is_reported_stopped_once() -> None:
    g = gate()
    g.offer(cmd("r0", 0), newest_tick=0, oldest_tick=0)
    notices = g.velocities(0.0)[2]
    assert [(n.kind, n.robot_id, n.detail) for n in notices] == [
        ("robot_stopped", "r1", "no command yet")
    ]
    assert g.velocities(0.1)[2] == []


def test_at_the_start_an_answer_to_the_first_tick_counts_from_the_start() -> None:
    """r0 answered tick 0 while the world waited 3 s for r1: at the start its command is not
    old (no stop, no resume); r1's older answer, to another tick, still is."""
    g = gate(timeout=0.5)
    g.offer(cmd("r0", 0, wall=0.0), newest_tick=0, oldest_tick=0)
    g.offer(cmd("r1", 0, wall=2.9), newest_tick=0, oldest_tick=0)
    g.start_clock(0, 3.0, {"r0", "r1"})
    v, _, notices = g.velocities(3.2)
    assert v.tolist() == [1.0, 1.0] and notices == []
    gone = gate(timeout=0.5)  # r0's agent answered, then went away before the start
    gone.offer(cmd("r0", 0, wall=0.0), newest_tick=0, oldest_tick=0)
    gone.offer(cmd("r1", 0, wall=2.9), newest_tick=0, oldest_tick=0)
    gone.start_clock(0, 3.0, {"r1"})
    notices = gone.velocities(3.2)[2]
    assert [(n.kind, n.robot_id) for n in notices] == [("robot_stopped", "r0")]
    late = gate(timeout=0.5)
    late.offer(cmd("r0", 0, wall=0.0), newest_tick=5, oldest_tick=0)
    late.start_clock(
        5, 3.0, {"r0", "r1"}
    )  # r0's command answers tick 0, not the tick the run starts at
    notices = late.velocities(3.2)[2]
    assert [(n.kind, n.robot_id) for n in notices] == [
        ("robot_stopped", "r0"),
        ("robot_stopped", "r1"),  # never commanded
    ]


def test_lockstep_counts_only_the_current_tick() -> None:
    g = gate()
    g.offer(cmd("r0", 7), newest_tick=7, oldest_tick=7)
    g.offer(cmd("r1", 6), newest_tick=7, oldest_tick=6)
    v, _, notices = g.velocities(0.0, require_tick=7)
    assert v.tolist() == [1.0, 0.0]
    assert [n.robot_id for n in notices] == ["r1"]
    assert g.answered(0, 7) and not g.answered(1, 7)


def test_a_flood_is_counted_in_full_but_reported_at_most_once_a_second() -> None:
    g = gate()
    for k in range(10_000):
        g.offer(raw("r0", b"junk", wall=k * 1e-4), newest_tick=0, oldest_tick=0)
    assert g.rejected["invalid"] == 10_000
    first = g.reports(0.0)  # the first drop is reported at once, the rest wait a second
    assert len(first) == 1 and "1 dropped (total 1)" in first[0].detail
    assert g.reports(0.5) == []
    g.offer(raw("r0", b"junk"), newest_tick=0, oldest_tick=0)
    assert g.reports(0.9) == []
    later = g.reports(1.0)
    assert len(later) == 1 and "10000 dropped (total 10001)" in later[0].detail


def test_unknown_robot_ids_do_not_grow_the_report_table() -> None:
    g = gate()
    for k in range(1000):
        g.offer(cmd(f"x{k}", 0), newest_tick=0, oldest_tick=0)
    reports = g.reports(0.0)
    assert len(reports) == 1 and reports[0].robot_id is None


def fair_inbox(per_key: int = 4) -> FairInbox:
    return FairInbox(
        [keys.cmd_key("default", r) for r in ("r0", "r1")],
        per_key=per_key,
        per_key_bytes=per_key * 1024,
        other_capacity=8,
        max_payload=max_bytes_for_key,
    )


def test_inbox_drops_are_counted_as_rejections_of_their_robot() -> None:
    g = gate()
    inbox = fair_inbox(per_key=3)
    for k in range(10):
        inbox.push(cmd("r0", k))
    inbox.push(cmd("r1", 9))
    drained = inbox.drain()
    # r0 keeps its newest three, r1 its one.
    assert [(keys.robot_id_of(s.key), json.loads(s.payload)["tick"]) for s in drained] == [
        ("r0", 7), ("r0", 8), ("r0", 9), ("r1", 9),
    ]  # fmt: skip
    g.note_inbox_drops(inbox.dropped, inbox.oversized, 0.0)
    g.note_inbox_drops(inbox.dropped, inbox.oversized, 0.0)  # totals, not increments
    assert g.rejected["inbox_full"] == 7
    assert [(n.robot_id, n.detail.split(":")[0]) for n in g.reports(0.0)] == [("r0", "inbox_full")]


def test_a_flood_on_one_key_drops_no_command_of_another() -> None:
    inbox = fair_inbox()
    for k in range(5000):
        inbox.push(cmd("r0", k))
        if k % 1250 == 0:
            inbox.push(cmd("r1", k))
        inbox.push(cmd(f"x{k}", k))  # keys of no robot share one small FIFO
    assert inbox.dropped[keys.cmd_key("default", "r1")] == 0
    assert inbox.dropped[keys.cmd_key("default", "r0")] == 5000 - 4
    assert inbox.dropped[None] == 5000 - 8
    assert inbox.losses == (5000 - 4) + (5000 - 8)  # one int the world reads each intake
    assert inbox.queued_bytes() < 16 * 1024
    r1 = [s for s in inbox.drain() if s.key.endswith("/r1/cmd")]
    assert len(r1) == 4  # every one of its commands


def test_byte_bounds() -> None:
    inbox = fair_inbox(per_key=4)
    big = raw("r0", b"x" * 3000)
    inbox.push(big)
    inbox.push(big)  # 6000 bytes > 4096: the older one goes
    assert [len(s.payload) for s in inbox.drain()] == [3000]
    inbox.push(raw("r0", b"x" * 5000))  # alone over the bound: dropped
    assert inbox.drain() == [] and inbox.dropped[keys.cmd_key("default", "r0")] == 2
    assert inbox.losses == 2
    fifo: BoundedFifo[bytes] = BoundedFifo(100, max_bytes=10, size=len)
    assert fifo.push(b"12345") and fifo.push(b"12345") and not fifo.push(b"1")
    assert fifo.dropped == 1 and fifo.bytes == 10
    assert fifo.drain() == [b"12345", b"12345"] and fifo.bytes == 0


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_reach_the_physics(payload: bytes) -> None:
    g = gate()
    reason = g.offer(raw("r0", payload), newest_tick=5, oldest_tick=0)
    v, w, _ = g.velocities(0.0)
    assert reason is not None
    assert np.isfinite(v).all() and np.isfinite(w).all()


@settings(max_examples=300, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-5, 20),
)
def test_whatever_is_accepted_is_finite_and_within_limits(v: float, w: float, tick: int) -> None:
    g = gate()
    body = json.dumps({"robot_id": "r1", "tick": tick, "stamp": 0.0, "v": v, "w": w})
    g.offer(raw("r1", body.encode()), newest_tick=10, oldest_tick=0)
    out_v, out_w, _ = g.velocities(0.0)
    assert np.isfinite(out_v).all() and np.isfinite(out_w).all()
    world = two_robot_world()
    world.step(out_v, out_w)
    _, (v1, w1) = world.robot_velocities().tolist()
    assert 0.0 <= v1 <= 2.0 and abs(w1) <= 1.0


def test_latest_slot_keeps_only_the_newest() -> None:
    slot: LatestSlot[int] = LatestSlot()
    assert slot.take(0.0) is None
    for k in range(5):
        slot.push(k)
    assert slot.take(0.0) == 4
    assert slot.overwritten == 4
    assert slot.take(0.01) is None


def test_latest_by_key_keeps_the_newest_of_each_key() -> None:
    slots: LatestByKey[int] = LatestByKey()
    assert not slots.wait_any(0.0)
    slots.push("a", 1)
    slots.push("b", 2)
    slots.push("a", 3)
    assert slots.wait_any(0.0)
    assert slots.take_all(0.0) == {"a": 3, "b": 2}
    assert slots.take_all(0.0) == {}
