"""An agent host's intake of HostObservations (`AgentIO.accept_host`): a message that does not
decode or is out of range is dropped whole, a bad robot row alone, each counted under its
reason, and the sound rows of the same message are kept."""

from __future__ import annotations

import itertools
import json
import math
import time
from contextlib import ExitStack

import numpy as np
import pytest

from pursuit_msgs import keys
from pursuit_msgs.codec import decode, encode
from pursuit_msgs.models import CommandBatch, Event
from services.agent.core import AgentIO, Rejections, UnusableDecisionError
from services.agent.host import GATHER_S, AgentHostIO, gather
from services.guidance import BatchPursuer, Decision, GuidanceParams, RobotSpec
from services.runtime.mailbox import BoundedFifo, LatestByKey, Received
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session

W = "hostio"


def host_fields(tick: int, robots: list[str]) -> dict[str, object]:
    """A HostObservation of `robots`, none sensing anything."""
    n = len(robots)
    bodies = {"id": robots, "x": [float(k) for k in range(n)], "y": [0.0] * n,
              "theta": [0.0] * n, "v": [1.0] * n, "w": [0.0] * n, "radius": [0.3] * n}  # fmt: skip
    return {
        "tick": tick, "stamp": tick * 0.02, "bodies": bodies,
        "goal_x": [20.0] * n, "goal_y": [0.0] * n, "goal_speed": 0.0, "goal_heading": 0.0,
        "obstacles": {"id": [], "x": [], "y": [], "radius": []},
        "sensed_robots": [[] for _ in robots], "sensed_obstacles": [[] for _ in robots],
    }  # fmt: skip


def message(tick: int, *robots: str, **changes: object) -> Received:
    fields = {**host_fields(tick, list(robots)), **changes}
    return Received("k", json.dumps(fields).encode(), 0.0)


def test_a_message_keeps_its_sound_rows_and_counts_each_bad_one(endpoint: str) -> None:
    specs = [RobotSpec(id=r, law="vpgl", speed=1.25) for r in ("r0", "r1", "r2")]
    log = Rejections("test", quiet=True)
    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    with open_session(config) as session, AgentIO(session, W, specs, host="h0") as io:
        # r9 not the host's (wrong_robot)
        got = io.accept_host(message(4, "r0", "r1", "r9"), log)
        assert [(row.robot_id, row.k) for row in got] == [("r0", 0), ("r1", 1)]
        assert dict(log.counts) == {"wrong_robot": 1}
        huge = host_fields(4, ["r0", "r2"])
        huge["bodies"] = {**huge["bodies"], "v": [1.0, 1e9]}  # type: ignore[dict-item]
        non_finite = json.dumps(dict(host_fields(4, ["r0"]), stamp="@")).replace('"@"', "1e999")
        for whole in (
            Received("k", json.dumps(huge).encode(), 0.0),  # m/s: more than any world gives
            Received("k", non_finite.encode(), 0.0),
            Received("k", b'{"tick": 4}', 0.0),
            message(4, "r0", "r1", "r1"),  # a body twice: invalid
            Received("k", b"[1, 2]", 0.0),
            Received("k", b"", 0.0, oversized=10**7),
        ):
            assert io.accept_host(whole, log) == []
        assert dict(log.counts) == {
            "wrong_robot": 1, "out_of_range": 1, "non_finite": 1, "invalid": 3, "oversized": 1,
        }  # fmt: skip
        # A row older than the robot's last answer: stale.
        # Its commands of a round leave in one CommandBatch on its host key.
        heard: BoundedFifo[bytes] = BoundedFifo(10)
        with session.declare_subscriber(
            keys.host_cmd_key(W, "h0"), lambda s: heard.push(s.payload.to_bytes())
        ):
            for spec, row in zip(specs, got, strict=False):
                pursuing = Decision(1.0, 0.5, "pursuit", 0.0, None, None, 5.0, 0.1, 0.0, ())
                io.answer(spec, row.message.tick, row.message.stamp, pursuing)
            io.send_commands()
            (batch,) = heard.drain(timeout=5.0)
        assert io.accept_host(message(3, "r0", "r2"), log)[0].robot_id == "r2"
        assert log.counts["stale"] == 1
    commands = decode(CommandBatch, batch).commands
    assert [(c.robot_id, c.tick, c.v, c.w) for c in commands] == [
        ("r0", 4, 1.0, 0.5),
        ("r1", 4, 1.0, 0.5),
    ]


def test_a_round_gathers_the_messages_of_a_tick_and_keeps_each_robots_newest(
    endpoint: str,
) -> None:
    specs = [RobotSpec(id=r, law="vpgl") for r in ("r0", "r1", "r2")]
    log = Rejections("test", quiet=True)

    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    with (
        open_session(config) as session,
        AgentHostIO(session, W, specs, "h0", LatestByKey(), 0.1) as io,
    ):
        slots: LatestByKey[Received] = LatestByKey()
        # Two messages make the tick (a host's split at the byte limit): no wait.
        slots.push("00", message(4, "r0", "r1"))
        slots.push("01", message(4, "r2"))
        t0 = time.monotonic()
        got, waited = gather(slots, io, log, 3)
        assert sorted(got) == ["r0", "r1", "r2"] and waited == 0.0
        # A robot in two messages: the later one's observation.
        slots.push("02", message(5, "r0", "r1"))
        slots.push("03", message(6, "r0"))
        t1 = time.monotonic()
        got, waited = gather(slots, io, log, 3)
        took = time.monotonic() - t1
        assert {r: row.message.tick for r, row in got.items()} == {"r0": 6, "r1": 5}
        # r2's did not come: the round waited for it, to its deadline (GATHER_S after the
        # round began; the wait is that less the time taking the first messages)
        assert GATHER_S <= took < 1.0 and 0.0 < waited <= took
        assert time.monotonic() - t0 < 1.0
    assert dict(log.counts) == {}


def test_a_hosts_statuses_come_every_period_for_each_robot_spread_over_its_ticks(
    endpoint: str,
) -> None:
    """A status is a full Decision (a polar diagram a row): a host's robots put theirs on
    different ticks of the period, not all on one, and each robot still gets one a period."""
    robots = ("r0", "r1", "r2", "r3")
    specs = [RobotSpec(id=r, law="vpgl", speed=1.25) for r in robots]
    log = Rejections("test", quiet=True)
    pursuing = Decision(1.0, 0.5, "pursuit", 0.0, None, None, 5.0, 0.1, 0.0, ())
    heard: BoundedFifo[bytes] = BoundedFifo(1000)
    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    ticks = 26  # 0.02 s apart: a status period of 0.1 s is 5 ticks
    with (
        open_session(config) as session,
        AgentIO(session, W, specs, host="h0", status_period=0.1) as io,
        session.declare_subscriber(
            keys.all_status_keys(W), lambda s: heard.push(s.payload.to_bytes())
        ),
    ):
        for tick in range(ticks):
            got = io.accept_host(message(tick, *robots), log)
            for spec, row in zip(specs, got, strict=True):
                io.answer(spec, tick, row.message.stamp, pursuing)
            io.send_commands()
            io.send_statuses()
        expected = len(robots) * (1 + (ticks - 1) // 5)  # one at once, then one a period
        statuses: list[dict[str, object]] = []
        deadline = time.monotonic() + 5.0
        while len(statuses) < expected and time.monotonic() < deadline:
            statuses += [json.loads(b) for b in heard.drain(timeout=0.2)]
    assert len(statuses) == expected
    by_tick: dict[int, list[str]] = {}
    for status in statuses:
        by_tick.setdefault(int(str(status["tick"])), []).append(str(status["robot_id"]))
    assert sorted(by_tick.pop(0)) == list(robots)  # each robot's first status at once
    assert all(len(ids) == 1 for ids in by_tick.values()), by_tick  # then spread out
    for rid in robots:
        mine = [0, *sorted(t for t, ids in by_tick.items() if rid in ids)]
        assert all(0 < b - a <= 5 for a, b in itertools.pairwise(mine)), (rid, mine)
        assert ticks - 1 - mine[-1] < 5, (rid, mine)
    assert dict(log.counts) == {}


def test_a_batch_steps_rows_answered_at_once_put_what_each_answered_alone_puts(
    endpoint: str,
) -> None:
    """`answer_rows` (a host's batch path) puts the same commands and statuses as `answer` of
    each row's brief decision with its full one deferred; a row that is not finite answers
    none of them."""
    rng = np.random.default_rng(7)
    n = 12
    specs = [RobotSpec(id=f"r{i}", law="dpgl", alpha=0.1 * (i % 3)) for i in range(n)]
    poses = np.column_stack([rng.uniform(-6, 6, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    obstacles = np.column_stack([rng.uniform(-6, 6, (8, 2)), rng.uniform(0.3, 1.5, 8)])
    others = np.column_stack([poses[:, :2], np.full(n, 0.3)])
    batch = BatchPursuer(specs, GuidanceParams(sensing_range=6.0))
    steps = []
    for t in range(12):  # the robots jostled: modes and detour sides change
        moved = poses + rng.normal(0.0, 0.4, poses.shape)
        goals = np.tile([20.0, 3.0], (n, 1))
        steps.append(batch.step(0.02 * t, moved, goals, obstacles, others, np.arange(n)))
    rows = [3, 0, 11, 7, 5]  # a round's robots, in the order it answers them
    briefs = [[(d.mode, d.detour) for d in map(out.brief, rows)] for out in steps]
    flips = sum(
        a[0] == b[0] == "avoidance" and a[1] != b[1]
        for before, after in itertools.pairwise(briefs)
        for a, b in zip(before, after, strict=True)
    )
    assert flips > 0  # a side changed within avoidance: a status at once
    heard: dict[str, BoundedFifo[tuple[str, bytes]]] = {
        "rows": BoundedFifo(1000),
        "each": BoundedFifo(1000),
    }
    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    with open_session(config) as session, ExitStack() as stack:
        ios = {}
        for way in heard:
            ios[way] = stack.enter_context(
                AgentIO(session, way, specs, host="h0", status_period=0.06)
            )
            # one subscriber for both keys, so that the mark put last comes last
            stack.enter_context(
                session.declare_subscriber(
                    f"{keys.PREFIX}/{way}/**",
                    lambda s, q=heard[way]: q.push(
                        (str(s.key_expr).split("/", 2)[2], s.payload.to_bytes())
                    ),
                )
            )
        for t, out in enumerate(steps):
            ios["rows"].answer_rows([(specs[i], t, 0.02 * t, i) for i in rows], out)
            for i in rows:
                ios["each"].answer(specs[i], t, 0.02 * t, out.brief(i), full=out.deferred(i))
            for io in ios.values():
                io.send_commands()
                io.send_statuses()
        got = {}
        for way, fifo in heard.items():
            session.put(f"{keys.PREFIX}/{way}/end", b"")
            deadline = time.monotonic() + 10.0
            items: list[tuple[str, bytes]] = []
            while ("end", b"") not in items and time.monotonic() < deadline:
                items += fifo.drain(timeout=0.2)
            assert items.pop() == ("end", b""), way
            got[way] = sorted(items)
        assert got["rows"] == got["each"]
        assert sum(1 for key, _ in got["rows"] if key.endswith("/cmd")) == len(steps)
        assert sum(1 for key, _ in got["rows"] if key.endswith("/status")) > len(rows)
        # a non-finite row: nothing of the round is noted
        bad = steps[-1]
        bad.v[7] = math.nan
        io = ios["rows"]
        with pytest.raises(UnusableDecisionError, match="r7"):
            io.answer_rows([(specs[i], 99, 2.0, i) for i in rows], bad)
        assert all(io.last_tick[specs[i].id] == len(steps) - 1 for i in rows)


def test_an_agent_hears_the_notices_not_every_event(endpoint: str) -> None:
    """A capture or a robot stopping is put on the events key only: it does not wake an agent
    process. The events an agent acts on (a run's end, a refusal) come on the notices key."""
    specs = [RobotSpec(id="r0", law="vpgl")]
    log = Rejections("test", quiet=True)
    woken: list[float] = []
    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    world_side = build_config(ZenohOptions(mode="peer", connect=(endpoint,)))
    with (
        open_session(config) as session,
        AgentIO(session, W, specs, host=None, wake=lambda: woken.append(time.monotonic())) as io,
        open_session(world_side) as world,
    ):

        def event(kind: str) -> bytes:
            return encode(Event(tick=1, stamp=0.01, kind=kind, robot_id="r0", detail="d"))

        token = world.liveliness().declare_token(keys.alive_key(W, "world", "run1"))
        deadline = time.monotonic() + 5.0
        while io.run_id is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert io.run_id == "run1"
        for kind in ("captured", "robot_stopped", "end"):
            world.put(keys.events_key(W), event(kind))
        time.sleep(0.5)
        io.housekeeping(log)
        assert woken == [] and not io.finished
        world.put(keys.notices_key(W), event("end"))
        deadline = time.monotonic() + 5.0
        while not woken and time.monotonic() < deadline:
            time.sleep(0.02)
        assert woken, "the end on the notices key did not wake the agent"
        io.housekeeping(log)
        token.undeclare()
