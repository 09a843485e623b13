"""The liveliness tracker against fake samples: who drives each robot, judged on the set of
live tokens (a second claim is a duplicate; its withdrawal is not the loss of the robot's
agent)."""

from __future__ import annotations

from pursuit_msgs import keys
from services.runtime.liveliness import (
    AliveTracker,
    Change,
    refusal_detail,
    refused_holder,
)
from services.runtime.mailbox import Received

W = "w"


def put(key: str) -> Received:
    return Received(key, b"", 0.0, True)


def gone(key: str) -> Received:
    return Received(key, b"", 0.0, False)


def claim(robot: str, holder: str) -> str:
    return keys.agent_token_key(W, robot, holder)


def test_a_first_claim_joins_and_its_withdrawal_is_a_loss() -> None:
    alive = AliveTracker()
    assert alive.update(put(claim("r0", "a"))) == [Change("joined", "agent", "r0", "a")]
    assert alive.update(put(claim("r0", "a"))) == []  # a repeat changes nothing
    assert alive.driven_robots() == {"r0"} and alive.driver("r0") == "a"
    assert alive.update(gone(claim("r0", "a"))) == [Change("lost", "agent", "r0", "a")]
    assert alive.driven_robots() == set() and alive.driver("r0") is None
    assert alive.update(gone(claim("r0", "a"))) == []


def test_a_second_claim_is_a_duplicate_and_its_withdrawal_costs_nothing() -> None:
    alive = AliveTracker()
    alive.update(put(claim("r0", "a")))
    assert alive.update(put(claim("r0", "b"))) == [Change("duplicate", "agent", "r0", "b", "a")]
    assert alive.driver("r0") == "a"
    assert alive.update(gone(claim("r0", "b"))) == []  # r0's agent a is still there
    assert alive.driven_robots() == {"r0"} and alive.driver("r0") == "a"


def test_a_claim_that_outlives_the_driver_takes_the_robot_over() -> None:
    alive = AliveTracker()
    alive.update(put(claim("r0", "a")))
    alive.update(put(claim("r0", "b")))
    assert alive.update(gone(claim("r0", "a"))) == [
        Change("lost", "agent", "r0", "a"),
        Change("joined", "agent", "r0", "b"),
    ]
    assert alive.driver("r0") == "b"


def test_claims_on_different_robots_are_independent() -> None:
    alive = AliveTracker()
    alive.update(put(claim("r0", "host")))
    alive.update(put(claim("r1", "host")))
    alive.update(gone(claim("r0", "host")))
    assert alive.driven_robots() == {"r1"}


def test_other_roles_and_other_keys() -> None:
    alive = AliveTracker()
    recorder = keys.alive_key(W, "recorder", "rec-1")
    assert alive.update(put(recorder)) == [Change("joined", "recorder", "rec-1")]
    assert alive.has_role("recorder") and alive.ids("recorder") == {"rec-1"}
    assert alive.update(put(keys.world_token_key(W, "run-1"))) == [
        Change("joined", "world", "run-1")
    ]
    assert alive.update(gone(recorder)) == [Change("lost", "recorder", "rec-1")]
    assert not alive.has_role("recorder")
    for key in ("pursuit/w/state", "other/w/alive/agent/r0", "pursuit/w/alive/world/a/b"):
        assert alive.update(put(key)) == []
    assert alive.driven_robots() == set()


def test_a_claim_without_a_holder_still_drives_its_robot() -> None:
    """A token `alive/agent/{robot}` (no holder chunk) counts as one claim."""
    alive = AliveTracker()
    plain = keys.alive_key(W, "agent", "r0")
    assert alive.update(put(plain)) == [Change("joined", "agent", "r0", "")]
    assert alive.update(put(claim("r0", "b")))[0].kind == "duplicate"
    assert alive.update(gone(claim("r0", "b"))) == []
    assert alive.driven_robots() == {"r0"}


def test_the_refusal_names_its_holder() -> None:
    change = Change("duplicate", "agent", "r0", "agent-h-12", "agents-h-7")
    detail = refusal_detail(change)
    assert refused_holder(detail) == "agent-h-12"
    assert "robot r0 already has an agent (agents-h-7)" in detail
    assert refused_holder("something else: refused: x") is None
    assert refused_holder("") is None
