"""Who is alive: liveliness tokens under `pursuit/{w}/alive/` (docs/INTERFACES.md §1).

Every process holds one token for its role: `alive/{role}/{id}`. The world's id is its run id
(`alive/world/{run}`), so a restarted world is a new token. A robot is driven when a claim
`alive/agent/{robot_id}/{holder}` exists: a single agent holds the one of its robot, an agent
host one per robot it serves (plus `alive/agents/{host}` for itself). The holder in the key
makes two processes' claims on one robot two tokens, so the tracker judges on the set of live
tokens: the first claim drives the robot, a second one is a duplicate (the world refuses it),
and the withdrawal of a duplicate is not the loss of the robot's agent.

A killed process's tokens vanish as soon as its TCP link closes; a link that goes silent is
closed after the lease (services/runtime/zenoh_config.py), so the world sees either within
about a second.
"""

from __future__ import annotations

import os
import re
import socket
from typing import Literal, NamedTuple

from pursuit_msgs import keys
from pursuit_msgs.keys import AliveToken
from services.runtime.mailbox import Received

AGENT_ROLE = "agent"
"""The role whose token id is a robot id."""
HOST_ROLE = "agents"
"""The role of an agent host (`alive/agents/{host}`): the holder id of its robots' claims."""

ChangeKind = Literal["joined", "lost", "duplicate"]


class Change(NamedTuple):
    """What one liveliness sample changed.

    joined/lost: a process of `role` with id `ident` came or went (for an agent: the robot
    `ident` got or lost its driving claim, held by `holder`). duplicate: `holder` claimed the
    robot `ident` that `other` already drives."""

    kind: ChangeKind
    role: str
    ident: str
    holder: str = ""
    other: str = ""

    @property
    def joined(self) -> bool:
        return self.kind == "joined"


def process_ident(prefix: str = "") -> str:
    """`{prefix}{host}-{pid}`, cut to a valid key chunk: the id of a process in its token."""
    raw = f"{prefix}{socket.gethostname()}-{os.getpid()}"
    return re.sub(r"[^A-Za-z0-9_\-]", "_", raw)[-64:]


class AliveTracker:
    """The set of live tokens, updated from liveliness samples, and who drives each robot."""

    def __init__(self) -> None:
        self._tokens: set[AliveToken] = set()
        self._driver: dict[str, str] = {}
        """robot id -> holder of its driving claim (the first one seen)"""
        self._claims: dict[str, list[str]] = {}
        """robot id -> holders of its live claims, in the order they came"""

    def update(self, sample: Received) -> list[Change]:
        """Apply one liveliness sample; the changes it makes (none: a repeat, another key)."""
        token = keys.alive_parts(sample.key)
        if token is None:
            return []
        if sample.put:
            if token in self._tokens:
                return []
            self._tokens.add(token)
            return self._claim(token) if token.role == AGENT_ROLE else [Change("joined", *token)]
        if token not in self._tokens:
            return []
        self._tokens.discard(token)
        return self._release(token) if token.role == AGENT_ROLE else [Change("lost", *token)]

    def _claim(self, token: AliveToken) -> list[Change]:
        robot = token.ident
        claims = self._claims.setdefault(robot, [])
        claims.append(token.holder)
        driver = self._driver.get(robot)
        if driver is None:
            self._driver[robot] = token.holder
            return [Change("joined", AGENT_ROLE, robot, token.holder)]
        return [Change("duplicate", AGENT_ROLE, robot, token.holder, driver)]

    def _release(self, token: AliveToken) -> list[Change]:
        robot = token.ident
        claims = self._claims.get(robot, [])
        if token.holder in claims:
            claims.remove(token.holder)
        if self._driver.get(robot) != token.holder:
            return []  # a duplicate claim withdrawn: the robot's agent is still there
        del self._driver[robot]
        changes = [Change("lost", AGENT_ROLE, robot, token.holder)]
        if claims:  # a claim that outlived the driver now drives the robot
            self._driver[robot] = claims[0]
            changes.append(Change("joined", AGENT_ROLE, robot, claims[0]))
        else:
            self._claims.pop(robot, None)
        return changes

    def ids(self, role: str) -> set[str]:
        return {t.ident for t in self._tokens if t.role == role}

    def driven_robots(self) -> set[str]:
        """Robot ids with a live agent claim."""
        return set(self._driver)

    def driver(self, robot_id: str) -> str | None:
        """The holder whose claim drives `robot_id`, or None."""
        return self._driver.get(robot_id)

    def has_role(self, role: str) -> bool:
        return any(t.role == role for t in self._tokens)


def refusal_detail(change: Change) -> str:
    """The detail of the world's `agent_refused` Event for a duplicate claim: it starts with
    the refused holder's id (`refused_holder` reads it back)."""
    return (
        f"{change.holder} refused: robot {change.ident} already has an agent ({change.other}); "
        "one agent per robot"
    )


def refused_holder(detail: str) -> str | None:
    """The holder an `agent_refused` detail names, or None for another text."""
    head, sep, _ = detail.partition(" refused: ")
    return head if sep and " " not in head else None
