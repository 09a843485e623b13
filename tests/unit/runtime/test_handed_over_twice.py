"""Two zenoh subscribers that both match a key, as while the world's cmd subscribers change:
the inbox keeps each command once, and nothing is lost."""

from __future__ import annotations

import time

import zenoh

from pursuit_msgs import keys
from services.runtime.mailbox import FairInbox
from services.runtime.zenoh_config import ZenohOptions, build_config
from tests.support.processes import wait_until

W = keys.DEFAULT_WORLD


def test_a_command_both_subscribers_hand_over_is_kept_once() -> None:
    robots = ["r0", "r1", "r2"]
    inbox = FairInbox(
        [keys.cmd_key(W, r) for r in robots],
        per_key=1000,
        per_key_bytes=1 << 20,
        other_capacity=10,
        max_payload=lambda key: 1024,
    )
    config = build_config(ZenohOptions(mode="peer", listen=("tcp/127.0.0.1:0",)))
    with zenoh.open(config) as session:
        old = session.declare_subscriber(keys.all_cmd_keys(W), inbox.push_sample)
        inbox.twice.expect(5.0)
        new = [
            session.declare_subscriber(e, inbox.push_sample)
            for e in keys.cmd_keys_except(W, robots, {"r0"})
        ]
        for tick in range(50):  # while both are declared: r1's and r2's twice, r0's once
            for rid in robots:
                session.put(keys.cmd_key(W, rid), f'{{"robot_id": "{rid}", "tick": {tick}}}')
        old.undeclare()
        for tick in range(50, 60):  # r0 is no longer heard at all
            for rid in robots:
                session.put(keys.cmd_key(W, rid), f'{{"robot_id": "{rid}", "tick": {tick}}}')
        assert wait_until(lambda: sum(inbox.arrived.values()) >= 170, 10.0)
        time.sleep(0.2)  # anything else still on its way
        for subscriber in new:
            subscriber.undeclare()
    items = inbox.drain()
    by_key = {r: [i.payload for i in items if i.key == keys.cmd_key(W, r)] for r in robots}
    assert len(by_key["r0"]) == 50
    assert len(by_key["r1"]) == len(by_key["r2"]) == 60
    assert len(set(by_key["r1"])) == 60  # each once, none lost
    assert inbox.twice.count == 100
