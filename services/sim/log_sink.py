"""The MCAP log of a headless run (`pursuit sim --out`): the channels and schemas a recorder
writes from a networked run, so `pursuit log`, `pursuit plot` and `pursuit replay` read both.

There is no network, so there are no receive times: log time and publish time are both the
message's sim stamp in ns, which makes a headless log byte-for-byte deterministic for a seed.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pursuit_msgs import keys
from services.convert import (
    decision_to_command,
    decision_to_status,
    event_from,
    guidance_params,
    map_from,
    observation_for,
    robot_specs,
    world_state_from,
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
        path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = LogWriter(
            path,
            metadata={
                "source": "pursuit sim",
                "scenario": scenario.name,
                "scenario_json": json.dumps(scenario.model_dump(mode="json", by_alias=True)),
                "command_line": " ".join(command_line),
                "python": platform.python_version(),
                "started_unix_s": f"{time.time():.3f}",
            },
        )
        self.writer.register_topic(
            keys.scene_key(world_name),
            TopicSchema(scene.SCHEMA_NAME, "jsonschema", scene.schema_bytes()),
        )
        self._specs: list[RobotSpec] = []
        self._map: Any = None
        self._cadence = scene.Cadence()

    def on_start(self, world: World) -> None:
        self._specs = robot_specs(world)
        self._map = map_from(world, self.world_name, guidance_params(self.scenario))
        self.writer.write_model(keys.map_key(self.world_name), self._map, 0, 0)

    def on_observe(
        self, world: World, goals: np.ndarray, decisions: Sequence[Decision] | None
    ) -> None:
        """Tick k before the step: the state, what each robot sensed, its command and status."""
        tick, stamp = world.tick, world.time
        t_ns = stamp_ns(stamp)
        w = self.world_name
        state = world_state_from(world)
        self.writer.write_model(keys.state_key(w), state, t_ns, t_ns)
        for i, spec in enumerate(self._specs):
            obs = observation_for(world, i, goals[i], tick, stamp)
            self.writer.write_model(keys.obs_key(w, spec.id), obs, t_ns, t_ns)
            if decisions is None:
                continue
            d = decisions[i]
            self.writer.write_model(
                keys.cmd_key(w, spec.id), decision_to_command(spec.id, tick, stamp, d), t_ns, t_ns
            )
            self.writer.write_model(
                keys.status_key(w, spec.id), decision_to_status(spec, tick, stamp, d), t_ns, t_ns
            )
        if self._cadence.due(t_ns):
            with_map = self._cadence.map_due(t_ns)
            update = scene.scene_update(state, self._map, include_map=with_map)
            self.writer.write(keys.scene_key(w), scene.encode(update), t_ns, t_ns)
            self._cadence.sent(t_ns, with_map=with_map)

    def on_events(self, world: World, events: Sequence[WorldEvent]) -> None:
        t_ns = stamp_ns(world.time)
        for event in events:
            message = event_from(event, world.tick, world.time)
            if message is not None:
                self.writer.write_model(keys.events_key(self.world_name), message, t_ns, t_ns)

    def on_end(self, world: World, summary: dict[str, Any]) -> None:
        self.writer.add_metadata("pursuit.summary", {"json": json.dumps(summary)})
        self.writer.finish()

    def close(self) -> None:
        self.writer.finish()
