"""An agent host's intake of ObservationBatches (`AgentIO.accept_batch`): each bad observation
is dropped alone, counted under its reason, and the sound ones of the same batch are kept."""

from __future__ import annotations

import itertools
import json
import time

from pursuit_msgs import keys
from pursuit_msgs.codec import decode
from pursuit_msgs.models import CommandBatch
from services.agent.core import AgentIO, Rejections
from services.agent.host import GATHER_S, AgentHostIO, gather
from services.guidance import Decision, RobotSpec
from services.runtime.mailbox import BoundedFifo, LatestByKey, Received
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session
from tests.support.hostile import observation_fields

W = "hostio"


def item(robot: str, tick: int, **changes: object) -> bytes:
    return json.dumps({**observation_fields(robot, tick), **changes}).encode()


def test_a_batch_keeps_its_sound_observations_and_counts_each_bad_one(endpoint: str) -> None:
    specs = [RobotSpec(id=r, law="vpgl", speed=1.25) for r in ("r0", "r1", "r2")]
    log = Rejections("test", quiet=True)
    huge = observation_fields("r2", 4)
    huge["robot"]["twist"]["v"] = 1e9  # m/s: more than any world gives
    non_finite = json.dumps(dict(observation_fields("r1", 4), stamp="@")).replace('"@"', "1e999")
    items = [
        item("r0", 4),
        item("r1", 4),
        item("r1", 4),  # twice in one batch: repeated
        item("r9", 4),  # not one of the host's robots: wrong_robot
        non_finite.encode(),  # its robot named: non_finite
        json.dumps(huge).encode(),  # out_of_range
        b'{"tick": 4}',  # invalid
    ]
    payload = b'{"observations":[' + b",".join(items) + b"]}"
    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    with open_session(config) as session, AgentIO(session, W, specs, host="h0") as io:
        got = io.accept_batch(Received("k", payload, 0.0), log)
        assert [o.robot.id for o in got] == ["r0", "r1"]
        assert dict(log.counts) == {
            "repeated": 1, "wrong_robot": 1, "non_finite": 1, "out_of_range": 1, "invalid": 1,
        }  # fmt: skip
        assert io.accept_batch(Received("k", b"[1, 2]", 0.0), log) == []
        assert io.accept_batch(Received("k", b"", 0.0, oversized=10**7), log) == []
        assert log.counts["invalid"] == 2 and log.counts["oversized"] == 1
        # Its commands of a round leave in one CommandBatch on its host key.
        heard: BoundedFifo[bytes] = BoundedFifo(10)
        with session.declare_subscriber(
            keys.host_cmd_key(W, "h0"), lambda s: heard.push(s.payload.to_bytes())
        ):
            for spec, obs in zip(specs, got, strict=False):
                io.answer(
                    spec, obs, Decision(1.0, 0.5, "pursuit", 0.0, None, None, 5.0, 0.1, 0.0, ())
                )
            io.send_commands()
            (batch,) = heard.drain(timeout=5.0)
    commands = decode(CommandBatch, batch).commands
    assert [(c.robot_id, c.tick, c.v, c.w) for c in commands] == [
        ("r0", 4, 1.0, 0.5),
        ("r1", 4, 1.0, 0.5),
    ]


def test_a_round_gathers_the_batches_of_a_tick_and_keeps_each_robots_newest(
    endpoint: str,
) -> None:
    specs = [RobotSpec(id=r, law="vpgl") for r in ("r0", "r1", "r2")]
    log = Rejections("test", quiet=True)

    def batch(*items: bytes) -> Received:
        return Received("k", b'{"observations":[' + b",".join(items) + b"]}", 0.0)

    config = build_config(ZenohOptions(mode="peer", listen=(endpoint,)))
    with (
        open_session(config) as session,
        AgentHostIO(session, W, specs, "h0", LatestByKey(), 0.1) as io,
    ):
        slots: LatestByKey[Received] = LatestByKey()
        # Two batches make the tick (a host's batch split at the byte limit): no wait.
        slots.push("00", batch(item("r0", 4), item("r1", 4)))
        slots.push("01", batch(item("r2", 4)))
        t0 = time.monotonic()
        got, waited = gather(slots, io, log, 3)
        assert sorted(got) == ["r0", "r1", "r2"] and waited == 0.0
        # A robot in two batches: the later one's observation.
        slots.push("02", batch(item("r0", 5), item("r1", 5)))
        slots.push("03", batch(item("r0", 6)))
        got, waited = gather(slots, io, log, 3)
        assert {r: o.tick for r, o in got.items()} == {"r0": 6, "r1": 5}
        assert GATHER_S * 0.9 <= waited < 1.0  # r2's did not come: the round waited for it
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
            payload = b'{"observations":[' + b",".join(item(r, tick) for r in robots) + b"]}"
            got = io.accept_batch(Received("k", payload, 0.0), log)
            for spec, obs in zip(specs, got, strict=True):
                io.answer(spec, obs, pursuing)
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
