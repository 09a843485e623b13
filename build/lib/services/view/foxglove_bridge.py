"""The Foxglove WebSocket server of `pursuit view` (the `foxglove-sdk` package).

Channels, named by their zenoh keys as in an MCAP log of the run, so that one Foxglove layout
serves both: `pursuit/{w}/scene` (`foxglove.SceneUpdate`, services/log/scene.py: robots
coloured by law and mode, trails, goal, obstacles, capture radius, point A and blocked
sectors), and `pursuit/{w}/map`, `.../state`, `.../events` and `.../robot/{id}/status` with the
messages' own JSON Schemas (`pursuit_msgs.WorldState`, ...), for the Plot and Raw Messages
panels (range, λ̇, mode). The wire payloads are passed on as they came, not re-encoded.

Load: a state or status is passed on at most `fps` times a second per channel, and only to a
channel somebody subscribed to; the scene is built at `scene_rate_hz` on its own thread, only
while somebody subscribes to it, and slower when building it takes more than a quarter of the
time. Foxglove's server keeps at most `backlog` messages per client
and drops the oldest for a slow one. The server offers no client-publish capability: a Foxglove
client cannot send anything on to zenoh. A new subscriber to the map or the scene gets the map
(and the scene its static entities) with the next scene round.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import foxglove
from foxglove.websocket import ChannelView, Client

from pursuit_msgs import keys
from services.log import scene
from services.log.profile import schema_for_topic
from services.view.live import LiveRun

SCENE_TRAIL_BUDGET = 4_000
"""Trail points in one scene, shared among the trails (20 robots: 190 each; 1000 robots: 4):
about 45 bytes a point, so trails add at most 180 kB to a scene."""
SCENE_BUSY_FACTOR = 4.0
BACKLOG = 32
"""Messages Foxglove's server holds per client before it drops the oldest: a scene of 1000
robots is about 1 MB, so a stalled client costs at most about 40 MB."""


@dataclass(frozen=True)
class FoxgloveOptions:
    host: str = "127.0.0.1"
    port: int = 8765
    """0: a free port"""
    fps: float = 30.0
    """messages a second per state or status channel, at most"""
    scene_rate_hz: float = 1.0 / scene.PERIOD_S


class _Listener(foxglove.websocket.ServerListener):
    def __init__(self, bridge: FoxgloveBridge) -> None:
        self._bridge = bridge

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        # Called on the server's thread: only note it; the scene thread acts on it.
        if channel.topic in (self._bridge.map_topic, self._bridge.scene_topic):
            self._bridge.map_wanted.set()


def _channel(topic: str, context: foxglove.Context) -> foxglove.Channel:
    found = schema_for_topic(topic)
    if found is None:
        raise ValueError(f"no schema for {topic}")
    schema = foxglove.Schema(name=found.name, encoding=found.encoding, data=found.data)
    return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)


class FoxgloveBridge:
    """Owns the server and its channels; `forward_*` are called on zenoh's threads."""

    def __init__(self, live: LiveRun, world: str, options: FoxgloveOptions) -> None:
        self.live = live
        self.world = world
        self.options = options
        self._min_gap_ns = round(1e9 / options.fps)
        self.context = foxglove.Context()
        self.map_topic = keys.map_key(world)
        self.scene_topic = keys.scene_key(world)
        self.map_wanted = threading.Event()
        self._lock = threading.Lock()
        self._last_ns: dict[str, int] = {}
        self._map_payload: bytes | None = None
        self._statuses: dict[str, foxglove.Channel] = {}
        self.scenes = 0
        self.server = foxglove.start_server(
            name=f"pursuit view ({world})",
            host=options.host,
            port=options.port,
            capabilities=[],
            server_listener=_Listener(self),
            context=self.context,
            message_backlog_size=BACKLOG,
        )
        self._map = _channel(self.map_topic, self.context)
        self._state = _channel(keys.state_key(world), self.context)
        self._events = _channel(keys.events_key(world), self.context)
        schema = foxglove.Schema(
            name=scene.SCHEMA_NAME, encoding="jsonschema", data=scene.schema_bytes()
        )
        self._scene = foxglove.Channel(
            self.scene_topic, schema=schema, message_encoding="json", context=self.context
        )

    @property
    def port(self) -> int:
        return int(self.server.port)

    def _due(self, topic: str, now_ns: int) -> bool:
        with self._lock:
            if now_ns - self._last_ns.get(topic, -(2**62)) < self._min_gap_ns:
                return False
            self._last_ns[topic] = now_ns
            return True

    def forward_map(self, payload: bytes) -> None:
        self._map_payload = payload
        self._map.log(payload)

    def forward_state(self, payload: bytes) -> None:
        if self._state.has_sinks() and self._due("state", time.monotonic_ns()):
            self._state.log(payload)

    def forward_event(self, payload: bytes) -> None:
        self._events.log(payload)

    def forward_status(self, robot_id: str, payload: bytes) -> None:
        channel = self._statuses.get(robot_id)
        if channel is None:
            with self._lock:
                channel = self._statuses.get(robot_id)
                if channel is None:
                    channel = _channel(keys.status_key(self.world, robot_id), self.context)
                    self._statuses[robot_id] = channel
        if channel.has_sinks() and self._due(robot_id, time.monotonic_ns()):
            channel.log(payload)

    def run_scenes(self, stop: threading.Event) -> None:
        """The scene thread: a SceneUpdate at the scene rate while somebody subscribes."""
        period = 1.0 / self.options.scene_rate_hz
        last_version, last_gen, last_map_at = -1, -1, -1e18
        pause = period
        while not stop.wait(pause):
            pause = period
            map_wanted = self.map_wanted.is_set()
            if map_wanted:
                self.map_wanted.clear()
                if self._map_payload is not None:
                    self._map.log(self._map_payload)
            if not self._scene.has_sinks():
                continue
            snap = self.live.refresh()
            if snap.state is None or (snap.version == last_version and not map_wanted):
                continue
            now = time.monotonic()
            with_map = map_wanted or snap.gen != last_gen or now - last_map_at >= scene.MAP_PERIOD_S
            trails = self.live.trails(SCENE_TRAIL_BUDGET // max(1, len(snap.state.robots) + 1))
            update = scene.scene_update(
                snap.state,
                snap.world_map,
                include_map=with_map,
                statuses=snap.statuses,
                trails=trails,
            )
            if snap.gen != last_gen:
                # A new run: Foxglove forgets the old run's entities (robots may differ).
                stamp = update["entities"][0]["timestamp"] if update["entities"] else None
                update["deletions"] = [{"timestamp": stamp, "type": 1, "id": ""}] if stamp else []
            self._scene.log(scene.encode(update))
            self.scenes += 1
            # A big swarm's scene is slow to build (1000 robots: about 0.15 s, more with many
            # in avoidance): wait long enough that scenes take at most 1/SCENE_BUSY_FACTOR of
            # the time, leaving the rest to the page.
            pause = max(period, SCENE_BUSY_FACTOR * (time.monotonic() - now))
            last_version, last_gen = snap.version, snap.gen
            if with_map and snap.world_map is not None:
                last_map_at = now

    def close(self) -> None:
        self.server.stop()
