"""An agent process fed hostile observations by a fake world (this test).

Between sound observations the test puts hostile ones on the agent's observation key: random
bytes, non-objects, wrong JSON types, missing fields, negative radii and stamps, NaN and
infinities, another robot's id, magnitudes no world produces, and stale ticks that no world
restart explains. The agent must never crash or answer a hostile observation, must count each
under its reason (its exit line and its `observation_rejected` Events), and must keep its last
good state: its commands for the sound observations equal, bit for bit, those of a local
`Pursuer` that saw only the sound ones.
"""

from __future__ import annotations

import json
import re
import signal
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import zenoh
from hypothesis import HealthCheck, given, settings

from pursuit_msgs import codec, keys
from pursuit_msgs.models import Event, Observation, VelocityCommand
from services.agent.core import resolve_specs
from services.convert import guidance_params, map_from, perception_from_observation
from services.guidance import Pursuer
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session
from sim_world.scenario import load_scenario
from sim_world.world import World
from tests.support.hostile import Hostile, hostile_observations, observation_fields
from tests.support.processes import REPO, Procs, wait_until

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"
ROBOT = "r0"
EXAMPLES = 1500
PER_SOUND = 10
"""hostile observations between two sound ones"""
GAP_S = 0.002
"""wall s between two puts, so that the agent takes each before the next"""
_COUNTS = re.compile(
    r"observations rejected: (.*); unread \(newer came\): (\d+)(?:; ring full (\d+) times.*)?$",
    re.M,
)


class FakeWorld:
    """A router session with the world's map queryable and token, putting r0's observations
    and keeping the commands and Events it hears."""

    def __init__(self, session: zenoh.Session, map_payload: bytes) -> None:
        self.session = session
        self.commands: dict[int, VelocityCommand] = {}
        self.events: list[Event] = []
        self.bad_commands = 0
        self._cond = threading.Condition()

        def on_query(query: zenoh.Query) -> None:
            query.reply(keys.map_key(), map_payload, encoding=codec.ENCODING)

        self._decls: list[Any] = [
            session.declare_queryable(keys.map_key(), on_query, complete=True),
            session.declare_subscriber(keys.cmd_key("default", ROBOT), self._on_cmd),
            session.declare_subscriber(keys.events_key(), self._on_event),
            session.liveliness().declare_token(keys.alive_key("default", "world", "default")),
        ]
        self._obs = session.declare_publisher(
            keys.obs_key("default", ROBOT), congestion_control=zenoh.CongestionControl.BLOCK
        )

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        try:
            cmd = codec.decode(VelocityCommand, sample.payload.to_bytes())
        except codec.DecodeError:
            self.bad_commands += 1
            return
        with self._cond:
            self.commands[cmd.tick] = cmd
            self._cond.notify_all()

    def _on_event(self, sample: zenoh.Sample) -> None:
        self.events.append(codec.decode(Event, sample.payload.to_bytes()))

    def put(self, payload: bytes) -> None:
        self._obs.put(payload)

    def answer(self, tick: int, timeout: float) -> VelocityCommand | None:
        with self._cond:
            self._cond.wait_for(lambda: tick in self.commands, timeout)
            return self.commands.get(tick)

    def close(self) -> None:
        self._obs.undeclare()
        for decl in self._decls:
            decl.undeclare()


@pytest.mark.e2e
@pytest.mark.timeout(180)
def test_agent_survives_and_counts_hostile_observations(
    procs: Procs, endpoint: str, tmp_path: Path
) -> None:
    scenario = load_scenario(SCENARIO)
    world_map = map_from(World(scenario), "default", guidance_params(scenario))
    (spec,), params = resolve_specs(world_map, [ROBOT], None)
    reference = Pursuer(spec, params)
    config = build_config(ZenohOptions(mode="router", listen=(endpoint,)))
    sent: Counter[str] = Counter()
    with open_session(config) as session:
        fake = FakeWorld(session, codec.encode(world_map))
        try:
            agent = procs.start("agent", "agent", "--robot", ROBOT, "--connect", endpoint)
            state = {"tick": 0}

            def sound(tick: int) -> None:
                payload = json.dumps(observation_fields(ROBOT, tick)).encode()
                fake.put(payload)
                got = fake.answer(tick, 10.0)
                assert got is not None, procs.log("agent")
                expected = reference.step(
                    perception_from_observation(codec.decode(Observation, payload))
                )
                assert (got.v, got.w) == (expected.v, expected.w), tick
                state["tick"] = tick

            # The first answer takes a while (the agent starts, asks for the map, subscribes):
            # tick 0 is put again until it is answered, as the world does.
            first = json.dumps(observation_fields(ROBOT, 0)).encode()

            def answered_first() -> bool:
                fake.put(first)
                return fake.answer(0, 0.2) is not None

            assert wait_until(answered_first, 30), procs.log("agent")
            expected = reference.step(perception_from_observation(codec.decode(Observation, first)))
            assert (fake.commands[0].v, fake.commands[0].w) == (expected.v, expected.w)
            sound(1)

            @settings(
                max_examples=EXAMPLES,
                database=None,
                derandomize=True,
                deadline=None,
                suppress_health_check=list(HealthCheck),
            )
            @given(hostile_observations(ROBOT, "r1"))
            def fuzz(item: Hostile) -> None:
                fake.put(item.build(state["tick"]))
                sent[item.reason] += 1
                time.sleep(GAP_S)
                if sum(sent.values()) % PER_SOUND == 0:
                    sound(state["tick"] + 1)

            fuzz()
            sound(state["tick"] + 1)
            answered = set(fake.commands)
            assert answered == set(range(state["tick"] + 1)), "answered a hostile observation"
            time.sleep(1.2)  # the last rate-limited reports
            agent.signal_group(signal.SIGINT)
            assert procs.wait(agent, 20) == 130
        finally:
            fake.close()
    log = procs.log("agent")
    assert "Traceback" not in log, log
    assert fake.bad_commands == 0
    match = _COUNTS.search(log)
    assert match, log
    counted = {k: int(v) for k, v in (p.rsplit(" ", 1) for p in match.group(1).split(", "))}
    unread = int(match.group(2))
    ring_full = int(match.group(3) or 0)
    print(f"sent {dict(sent)}; the agent counted {counted}, {unread} unread")
    # An agent keeps the newest observation only: a hostile one replaced
    # before the agent took it was never seen, and is counted as unread instead. The bound on
    # unread ones only asks that most were decoded: an agent process starved of CPU on a busy
    # machine misses more of the 2 ms-spaced puts, which is the slot's rule, not a loss.
    assert set(counted) == set(sent)
    assert all(counted[r] <= sent[r] for r in sent), (counted, dict(sent))
    missed = sum(sent.values()) - sum(counted.values())
    # Every observation not decoded was seen replaced, unless the ring of waiting ones was
    # found full (the agent says so): zenoh's ring then dropped older ones, uncounted.
    assert missed >= 0 and unread <= 0.25 * EXAMPLES
    assert missed <= unread or ring_full > 0, (missed, unread, ring_full)
    reported = [e for e in fake.events if e.kind == "observation_rejected"]
    assert {e.robot_id for e in reported} == {ROBOT}
    assert {r for r in sent if any(f"({r}," in e.detail for e in reported)} == set(sent)
