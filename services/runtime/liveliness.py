"""Who is alive: liveliness tokens `pursuit/{w}/alive/{role}/{id}` (docs/INTERFACES.md §1).

Every process holds one token for its role. A robot is driven when a token
`alive/agent/{robot_id}` exists: a single agent holds the one of its robot, an agent host holds
one per robot it serves (plus `alive/agents/{host}` for itself). A killed process's tokens
vanish as soon as its TCP link closes; a link that goes silent is closed after the lease
(services/runtime/zenoh_config.py), so the world sees either within about a second.
"""

from __future__ import annotations

import os
import re
import socket
from typing import NamedTuple

from pursuit_msgs import keys
from services.runtime.mailbox import Received

AGENT_ROLE = "agent"
"""The role whose token id is a robot id."""


class Change(NamedTuple):
    role: str
    ident: str
    joined: bool


def process_ident(prefix: str = "") -> str:
    """`{prefix}{host}-{pid}`, cut to a valid key chunk: the id of a process in its token."""
    raw = f"{prefix}{socket.gethostname()}-{os.getpid()}"
    return re.sub(r"[^A-Za-z0-9_\-]", "_", raw)[-64:]


class AliveTracker:
    """The set of live (role, id) pairs, updated from liveliness samples."""

    def __init__(self) -> None:
        self._alive: set[tuple[str, str]] = set()

    def update(self, sample: Received) -> Change | None:
        """Apply one liveliness sample; the change it makes, or None (no change, other key)."""
        parts = keys.alive_parts(sample.key)
        if parts is None:
            return None
        if sample.put and parts not in self._alive:
            self._alive.add(parts)
            return Change(parts[0], parts[1], True)
        if not sample.put and parts in self._alive:
            self._alive.discard(parts)
            return Change(parts[0], parts[1], False)
        return None

    def ids(self, role: str) -> set[str]:
        return {ident for r, ident in self._alive if r == role}

    def driven_robots(self) -> set[str]:
        """Robot ids with a live agent token."""
        return self.ids(AGENT_ROLE)

    def has_role(self, role: str) -> bool:
        return any(r == role for r, _ in self._alive)
