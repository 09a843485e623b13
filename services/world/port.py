"""`WorldPort`: what the world's loop needs of the network, and nothing more.

The runner (services/world/runner.py) depends on this protocol; `WorldLink`
(services/world/link.py) implements it over zenoh, and the unit tests over plain lists. Every
payload is already encoded: the port only moves bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, TypeVar

from services.runtime.mailbox import Received

T_co = TypeVar("T_co", covariant=True)

SUBSCRIBER_OVERLAP_S = 1.0
"""wall s after a change of the cmd subscribers (`WorldPort.hear_commands_except`) during
which a command handed over by both the old and the new one is kept once (samples still
queued in the old one's hand-over), and one that comes after a newer one of its robot's is
superseded, not stale (`CommandGate.expect_reordering`)"""


class Inbox(Protocol[T_co]):
    """Items handed over by the network (a `BoundedFifo`)."""

    @property
    def dropped(self) -> int:
        """Items dropped so far because the inbox was full."""
        ...

    def drain(self, timeout: float = 0.0, at_least: int = 1) -> Sequence[T_co]:
        """Everything queued; waits up to `timeout` s for `at_least` items when fewer are."""
        ...


class CommandInbox(Protocol):
    """Commands handed over by the network, one bounded FIFO per robot key (a `FairInbox`):
    drops are counted per key (None: any other key)."""

    @property
    def dropped(self) -> Mapping[str | None, int]:
        """Commands dropped because their key's FIFO was full."""
        ...

    @property
    def oversized(self) -> Mapping[str | None, int]:
        """Commands dropped unread because their payload was over the limit."""
        ...

    @property
    def arrived(self) -> Mapping[str | None, int]:
        """Commands handed over per key, whatever became of them."""
        ...

    @property
    def losses(self) -> int:
        """Commands dropped so far, full FIFOs and oversized alike (one int to read each
        intake: `dropped` and `oversized` are copies taken under the inbox's lock)."""
        ...

    def drain(self, timeout: float = 0.0, at_least: int = 1) -> Sequence[Received]:
        """Everything queued; waits up to `timeout` s for `at_least` items when fewer are."""
        ...


class WorldPort(Protocol):
    """The world's puts, and the inboxes of what it hears."""

    @property
    def commands(self) -> CommandInbox:
        """Every robot's velocity commands, in arrival order within a robot."""
        ...

    @property
    def liveliness(self) -> Inbox[Received]:
        """Liveliness tokens of every process, appearing (PUT) and going (DELETE)."""
        ...

    def hear_commands_except(self, robot_ids: frozenset[str]) -> None:
        """Hear the commands of every robot but `robot_ids` (quarantined: their keys unheard)."""
        ...

    def put_map(self, payload: bytes) -> None:
        """Put the Map, and answer later map queries with it."""
        ...

    def answer_queries(self) -> int:
        """Answer pending map queries; how many."""
        ...

    def put_obs(self, robot_id: str, payload: bytes) -> None:
        """Put robot `robot_id`'s Observation."""
        ...

    def add_host(self, host: str) -> None:
        """Agent host `host` drives robots: its CommandBatches get a FIFO of their own in
        `commands` and its HostObservations a publisher."""
        ...

    def drop_host(self, host: str) -> None:
        """Agent host `host` drives no robot any more: its FIFO (once drained) and publisher
        go, so that the hosts' FIFOs are never more than the robots."""
        ...

    def put_host_obs(self, host: str, payload: bytes) -> None:
        """Put a HostObservation for agent host `host` (after `add_host`)."""
        ...

    def put_state(self, payload: bytes) -> None: ...

    def put_event(self, payload: bytes, *, notice: bool = False) -> None:
        """An Event; a `notice` (`keys.NOTICE_KINDS`) is put on the notices key too."""
