"""The world's zenoh endpoints (docs/INTERFACES.md §1), opened and closed together.

Puts: the Map (and a queryable on its key, for agents that join late), WorldState, one
Observation per robot of a single agent and one HostObservation per agent host, Events.
Takes: every robot's commands and every agent host's CommandBatches (into a FairInbox: a small
FIFO per robot and per agent host, bounded in items and bytes, so a flood on one key cannot
drop another key's commands, and one shared FIFO for keys of no robot or host) and the
liveliness of every process under `pursuit/{w}/alive/**` (history included, so processes that
were up before the world are seen too). Callbacks only copy bytes into mailboxes; queries are
answered by the main loop.

Under access control (the secure profile, services/launch/secure.py) an agent hears of the
subscribers on its own keys only, and the world's wildcard ones are not among them: the world
then declares a *beacon* on each key an agent puts on (every robot's cmd and status keys,
each agent host's cmd key), a subscriber whose one-sample ring nobody reads, so that the
agent's zenoh knows someone listens there and sends. The samples are taken by the wildcard
subscribers as ever (the recorder's included); a beacon costs zenoh one copy into its ring.
A quarantined robot's cmd beacon goes with its key's subscriber.
"""

from __future__ import annotations

from collections.abc import Iterable
from contextlib import ExitStack

import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import ENCODING, MAX_PAYLOAD_BYTES, max_bytes_for_key
from services.runtime.closing import ClosedOnExit
from services.runtime.mailbox import BoundedFifo, FairInbox, Received, received
from services.world.port import SUBSCRIBER_OVERLAP_S

QUERY_BACKLOG = 256
COMMANDS_PER_ROBOT = 256
"""commands one robot's FIFO holds between two drains of the world's loop: a lockstep agent
sends one a tick (and one per re-send), a real-time one one a period; 256 between two drains
(a quarter of a second of a stalled loop at 1000 commands/s) is a flood: the oldest go."""
BYTES_PER_ROBOT = 64 * 1024
"""payload bytes one robot's FIFO holds: 256 commands of 256 bytes (a real one is about 110).
With every robot's key flooded (no access control) the inbox holds at most 1000 x 64 KiB =
64 MB; with one agent's login, 64 KiB."""
BATCHES_PER_HOST = 64
"""CommandBatches one agent host's FIFO holds between two drains (a host puts one a round)"""
BYTES_PER_HOST = 2 * MAX_PAYLOAD_BYTES
"""payload bytes one agent host's FIFO holds: two batches of the largest size. Only a host
that drives robots has one (the runner adds and drops them), so with every key flooded the
hosts' FIFOs hold at most one per robot."""
OTHER_KEYS_BACKLOG = 64
"""commands on cmd keys of no robot held for the gate to count (as unknown_robot)"""

Beacon = zenoh.Subscriber[zenoh.handlers.Handler[zenoh.Sample]]
"""a subscriber declared only to be known (the module docstring)"""


class WorldLink(ClosedOnExit):
    """`WorldPort` over a zenoh session."""

    def __init__(
        self,
        session: zenoh.Session,
        world: str,
        robot_ids: Iterable[str],
        *,
        drop_stale_observations: bool = False,
        run_id: str | None = None,
        beacons: bool = False,
    ) -> None:
        self.session = session
        self.world = world
        robot_ids = list(robot_ids)
        self.commands = FairInbox(
            [keys.cmd_key(world, rid) for rid in robot_ids],
            per_key=COMMANDS_PER_ROBOT,
            per_key_bytes=BYTES_PER_ROBOT,
            other_capacity=OTHER_KEYS_BACKLOG,
            max_payload=max_bytes_for_key,
        )
        self.liveliness: BoundedFifo[Received] = BoundedFifo(4096)
        self.queries: BoundedFifo[zenoh.Query] = BoundedFifo(QUERY_BACKLOG)
        self._map_payload: bytes | None = None
        self._stack = ExitStack()
        enter = self._stack.enter_context
        block = zenoh.CongestionControl.BLOCK
        # Observations are not `express`: zenoh then packs the puts of one tick into a few
        # batches instead of one send each (with 100 robots a put cost the world's loop 140 us
        # as express, 12 us batched); zenoh sends a batch as soon as its link is free, so this
        # adds no wait on an idle link. In lockstep they block rather than drop when a link's
        # queue is full (a burst of one per robot overflows it, and a lost one costs a re-send
        # interval); in real time a newer one follows within a period, and a frozen agent
        # must not stall the world: they drop. Events and the map must reach the recorder:
        # they block. The state follows the observations: in lockstep nothing waits on the
        # clock, so it blocks and the log has every tick; in real time it drops under
        # congestion, so that the loop keeps its pace (a slow remote recorder must not slow
        # the robots) and the log loses a sample.
        obs_congestion = zenoh.CongestionControl.DROP if drop_stale_observations else block
        self._obs_congestion = obs_congestion
        self._hosts: dict[str, zenoh.Publisher] = {}
        self._obs = {
            rid: enter(
                session.declare_publisher(
                    keys.obs_key(world, rid),
                    encoding=ENCODING,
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
        self._notices = enter(
            session.declare_publisher(
                keys.notices_key(world), encoding=ENCODING, congestion_control=block
            )
        )
        self._map = enter(
            session.declare_publisher(
                keys.map_key(world), encoding=ENCODING, congestion_control=block
            )
        )
        self._robot_ids = robot_ids
        self._unheard: frozenset[str] = frozenset()
        self._cmd_subscribers = [
            session.declare_subscriber(keys.all_cmd_keys(world), self.commands.push_sample)
        ]
        self._stack.callback(self._undeclare_commands)
        self._beacons: dict[str, Beacon] | None = None
        if beacons:
            self._beacons = {}
            for rid in robot_ids:
                self._beacon(keys.cmd_key(world, rid))
                self._beacon(keys.status_key(world, rid))
            self._stack.callback(self._undeclare_beacons)
        # Agent hosts' batches: never quarantined (the budget counts robots' keys).
        enter(session.declare_subscriber(keys.all_host_cmd_keys(world), self.commands.push_sample))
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

    def hear_commands_except(self, robot_ids: frozenset[str]) -> None:
        """Subscribe to the cmd keys of every robot but `robot_ids` (all of them: one
        subscriber on `robot/*/cmd`; else one per chunk of `keys.cmd_keys_except`, a few even
        for 1000 robots). The new subscribers are declared before the old ones go, so that no
        command is missed; the inbox keeps one of a command both hand over (`HandedOverTwice`)."""
        if robot_ids == self._unheard:
            return
        world = self.world
        exprs = (
            [keys.all_cmd_keys(world)]
            if not robot_ids
            else keys.cmd_keys_except(world, self._robot_ids, robot_ids)
        )
        self.commands.twice.expect(SUBSCRIBER_OVERLAP_S)
        old = self._cmd_subscribers
        self._cmd_subscribers = [
            self.session.declare_subscriber(e, self.commands.push_sample) for e in exprs
        ]
        for subscriber in old:
            subscriber.undeclare()
        for rid in robot_ids - self._unheard:
            self._no_beacon(keys.cmd_key(world, rid))
        for rid in self._unheard - robot_ids:
            self._beacon(keys.cmd_key(world, rid))
        self._unheard = robot_ids

    def _undeclare_commands(self) -> None:
        for subscriber in self._cmd_subscribers:
            subscriber.undeclare()
        self._cmd_subscribers = []

    def _beacon(self, key: str) -> None:
        if self._beacons is not None and key not in self._beacons:
            ring: zenoh.handlers.RingChannel[zenoh.Sample] = zenoh.handlers.RingChannel(1)
            self._beacons[key] = self.session.declare_subscriber(key, ring)

    def _no_beacon(self, key: str) -> None:
        beacon = None if self._beacons is None else self._beacons.pop(key, None)
        if beacon is not None:
            beacon.undeclare()

    def _undeclare_beacons(self) -> None:
        for key in list(self._beacons or ()):
            self._no_beacon(key)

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

    def add_host(self, host: str) -> None:
        if host in self._hosts:
            return
        cmd_key = keys.host_cmd_key(self.world, host)
        self.commands.open_key(cmd_key, BATCHES_PER_HOST, BYTES_PER_HOST)
        self._beacon(cmd_key)
        self._hosts[host] = self.session.declare_publisher(
            keys.host_obs_key(self.world, host),
            encoding=ENCODING,
            congestion_control=self._obs_congestion,
        )

    def drop_host(self, host: str) -> None:
        publisher = self._hosts.pop(host, None)
        if publisher is not None:
            publisher.undeclare()
            self.commands.close_key(keys.host_cmd_key(self.world, host))
            self._no_beacon(keys.host_cmd_key(self.world, host))

    def put_host_obs(self, host: str, payload: bytes) -> None:
        self._hosts[host].put(payload)

    def put_state(self, payload: bytes) -> None:
        self._state.put(payload)

    def put_event(self, payload: bytes, *, notice: bool = False) -> None:
        """An Event on the events key; a `notice` (`keys.NOTICE_KINDS`) on the notices key
        too, after it."""
        self._events.put(payload)
        if notice:
            self._notices.put(payload)

    def close(self) -> None:
        for host in list(self._hosts):
            self.drop_host(host)
        self._stack.close()
        for query in self.queries.drain():
            query.drop()
