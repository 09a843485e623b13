"""The world's zenoh endpoints (docs/INTERFACES.md §1), opened and closed together.

Puts: the Map (and a queryable on its key, for agents that join late), WorldState, one
Observation per robot, Events. Takes: every robot's commands (into a bounded FIFO) and the
liveliness of every process under `pursuit/{w}/alive/**` (history included, so processes that
were up before the world are seen too). Callbacks only copy bytes into mailboxes; queries are
answered by the main loop.
"""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import ExitStack
from types import TracebackType

import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import ENCODING
from services.runtime.mailbox import BoundedFifo, Received, received

QUERY_BACKLOG = 256


class WorldLink:
    def __init__(
        self,
        session: zenoh.Session,
        world: str,
        robot_ids: Iterable[str],
        *,
        inbox_capacity: int,
        drop_stale_observations: bool = False,
        run_id: str | None = None,
    ) -> None:
        self.session = session
        self.world = world
        self.commands: BoundedFifo[Received] = BoundedFifo(inbox_capacity)
        self.liveliness: BoundedFifo[Received] = BoundedFifo(4096)
        self.queries: BoundedFifo[zenoh.Query] = BoundedFifo(QUERY_BACKLOG)
        self._map_payload: bytes | None = None
        self._stack = ExitStack()
        enter = self._stack.enter_context
        block = zenoh.CongestionControl.BLOCK
        # Observations are express (sent at once, not batched): they are the control loop.
        # In lockstep they block rather than drop when a link's queue is full (a burst of one
        # per robot overflows it, and a lost one costs a re-send interval); in real time a
        # newer one follows within a period, and a frozen agent must not stall the world:
        # they drop. Events and the map must reach the recorder: they block. The state follows
        # the observations: in lockstep nothing waits on the clock, so it blocks and the log
        # has every tick; in real time it drops under congestion, so that the loop keeps its
        # pace (a slow remote recorder must not slow the robots) and the log loses a sample.
        obs_congestion = zenoh.CongestionControl.DROP if drop_stale_observations else block
        self._obs = {
            rid: enter(
                session.declare_publisher(
                    keys.obs_key(world, rid),
                    encoding=ENCODING,
                    express=True,
                    congestion_control=obs_congestion,
                )
            )
            for rid in robot_ids
        }
        self._state = enter(
            session.declare_publisher(
                keys.state_key(world), encoding=ENCODING, congestion_control=obs_congestion
            )
        )
        self._events = enter(
            session.declare_publisher(
                keys.events_key(world), encoding=ENCODING, congestion_control=block
            )
        )
        self._map = enter(
            session.declare_publisher(
                keys.map_key(world), encoding=ENCODING, congestion_control=block
            )
        )
        commands = self.commands
        enter(
            session.declare_subscriber(
                keys.all_cmd_keys(world),
                lambda s: commands.push(received(s)),
            )
        )
        alive = self.liveliness
        enter(
            session.liveliness().declare_subscriber(
                keys.alive_tree(world),
                lambda s: alive.push(received(s)),
                history=True,
            )
        )
        queries = self.queries
        enter(session.declare_queryable(keys.map_key(world), queries.push, complete=True))
        # The token names the run: an agent or recorder tells a new run by a new token.
        token = keys.world_token_key(world, run_id or world)
        enter(session.liveliness().declare_token(token))

    def put_map(self, payload: bytes) -> None:
        self._map_payload = payload
        self._map.put(payload)

    def answer_queries(self) -> int:
        """Reply to pending map queries with the map; returns how many were answered."""
        pending = self.queries.drain()
        for query in pending:
            with query:
                if self._map_payload is not None:
                    query.reply(keys.map_key(self.world), self._map_payload, encoding=ENCODING)
        return len(pending)

    def put_obs(self, robot_id: str, payload: bytes) -> None:
        self._obs[robot_id].put(payload)

    def put_state(self, payload: bytes) -> None:
        self._state.put(payload)

    def put_event(self, payload: bytes) -> None:
        self._events.put(payload)

    def close(self) -> None:
        self._stack.close()
        for query in self.queries.drain():
            query.drop()

    def __enter__(self) -> WorldLink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
