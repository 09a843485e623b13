"""The MCAP log of a headless run (`pursuit sim --out`): the channels and schemas a recorder
writes from a networked run, so `pursuit log`, `pursuit plot` and `pursuit replay` read both.

There is no network, so there are no receive times: log time and publish time are both the
message's sim stamp in ns, which makes a headless log byte-for-byte deterministic for a seed.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_msgs import keys
from pursuit_msgs.models import WorldState
from services.convert import (
    TickPayloads,
    command_payload,
    event_from,
    guidance_params,
    map_from,
    obstacle_json,
    robot_specs,
    status_payload,
)
from services.guidance import Decision, RobotSpec
from services.log import scene
from services.log.profile import TopicSchema, stamp_ns
from services.log.writer import LogWriter
from sim_world.scenario import Scenario
from sim_world.world import World, WorldEvent

"""Sim seconds between two Foxglove scene updates (10 Hz is smooth enough to watch)."""


class SimLogSink:
    """A `services.sim.command.TickSink` that writes every message of the run to MCAP."""

    def __init__(
        self,
        path: Path,
        scenario: Scenario,
        *,
        command_line: Sequence[str] = (),
        world_name: str = keys.DEFAULT_WORLD,
    ) -> None:
        self.scenario = scenario
        self.world_name = world_name
        self._sim_time = 0.0
        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = LogWriter(
            path,
            metadata={
                "source": "pursuit sim",
                "scenario": scenario.name,
                "scenario_json": json.dumps(scenario.model_dump(mode="json", by_alias=True)),
                "command_line": " ".join(command_line),
                "python": platform.python_version(),
            },
            # Chunks age in sim time, not wall time: the file is the same for the same run.
            clock=lambda: self._sim_time,
        )
        self._scene_topic = keys.scene_key(world_name)
        self.writer.register_topic(
            self._scene_topic,
            TopicSchema(scene.SCHEMA_NAME, "jsonschema", scene.schema_bytes()),
        )
        self._specs: list[RobotSpec] = []
        self._state_topic = ""
        self._topics: list[tuple[str, str, str]] = []
        self._obs_topics: list[str] = []
        self._obstacle_json: list[bytes] = []
        self._map: Any = None
        self._cadence = scene.Cadence()

    def on_start(self, world: World) -> None:
        self._specs = robot_specs(world)
        w = self.world_name
        self._state_topic = keys.state_key(w)
        self._topics = [
            (keys.obs_key(w, s.id), keys.cmd_key(w, s.id), keys.status_key(w, s.id))
            for s in self._specs
        ]
        self._obs_topics = [obs for obs, _, _ in self._topics]
        self._obstacle_json = obstacle_json(world)
        self._map = map_from(world, self.world_name, guidance_params(self.scenario))
        self.writer.write_model(keys.map_key(self.world_name), self._map, 0, 0)

    def on_observe(
        self, world: World, goals: np.ndarray, decisions: Sequence[Decision] | None
    ) -> None:
        """Tick k before the step: the state, what each robot sensed, its command and status,
        every 0.1 s the scene, in one call to the writer. Payloads are built straight from the
        numbers (each robot's body once), the bytes the models would encode to."""
        tick, stamp = world.tick, world.time
        self._sim_time = stamp
        t_ns = stamp_ns(stamp)
        payloads = TickPayloads(world, goals, self._obstacle_json)
        state = payloads.state()
        messages = [(self._state_topic, state)]
        observations = payloads.observations()
        if decisions is None:
            messages += zip(self._obs_topics, observations, strict=True)
        else:
            for spec, (obs_topic, cmd_topic, status_topic), observation, d in zip(
                self._specs, self._topics, observations, decisions, strict=True
            ):
                messages.append((obs_topic, observation))
                messages.append((cmd_topic, command_payload(spec.id, tick, stamp, d)))
                messages.append((status_topic, status_payload(spec, tick, stamp, d)))
        if self._cadence.due(t_ns):
            with_map = self._cadence.map_due(t_ns)
            # The state just encoded, parsed back (floats survive JSON exactly): cheaper than
            # validating it from the world's numbers again.
            world_state = WorldState.model_validate_json(state)
            update = scene.scene_update(world_state, self._map, include_map=with_map)
            messages.append((self._scene_topic, scene.encode(update)))
            self._cadence.sent(t_ns, with_map=with_map)
        self.writer.write_many(messages, t_ns, t_ns)

    def on_events(self, world: World, events: Sequence[WorldEvent]) -> None:
        t_ns = stamp_ns(world.time)
        for event in events:
            message = event_from(event, world.tick, world.time)
            if message is not None:
                self.writer.write_model(keys.events_key(self.world_name), message, t_ns, t_ns)

    def on_end(self, world: World, summary: dict[str, Any]) -> None:
        # Without the wall time: the same run gives the same file.
        timeless = {k: v for k, v in summary.items() if k != "wall_time"}
        self.writer.add_metadata("pursuit.summary", {"json": json.dumps(timeless)})
        self.writer.finish()

    def close(self) -> None:
        self.writer.finish()
