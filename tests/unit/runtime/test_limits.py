"""The protocol's byte limits: the largest legitimate message of a 1000-robot world fits, and
every config the project builds, writes or ships carries zenoh's limits."""

from __future__ import annotations

import json
import math
from pathlib import Path

import json5
import pytest
import zenoh

from pursuit_msgs import codec
from pursuit_msgs.errors import NonFiniteError, OversizedError
from pursuit_msgs.models import (
    BodyState,
    Observation,
    Pose2D,
    Twist2D,
    VelocityCommand,
    WorldState,
)
from services.convert import guidance_params, map_from, world_state_payload
from services.launch.secure import principals_for, write_profile
from services.runtime.zenoh_config import LIMITS, ZenohOptions, build_config, size_filters
from sim_world.scenario import load_scenario
from sim_world.world import World
from tests.support.processes import REPO

LONG = -123456.78901234567  # 17 significant digits: the longest a float prints


def worst_body(ident: str) -> BodyState:
    return BodyState(
        id=ident,
        pose=Pose2D(x=LONG, y=LONG, theta=-math.pi + 1e-15),
        twist=Twist2D(v=LONG, w=LONG),
        radius=123456.78901234567,
    )


def test_the_largest_messages_of_1000_robots_fit() -> None:
    scenario = load_scenario(REPO / "scenarios" / "swarm-1000.yaml")
    world = World(scenario)
    map_payload = codec.encode(map_from(world, "default", guidance_params(scenario)))
    state_payload = world_state_payload(world)
    for model, payload in (
        (WorldState, state_payload),
        (type(map_from(world, "d", guidance_params(scenario))), map_payload),
    ):
        assert len(payload) < codec.MAX_PAYLOAD_BYTES / 3
        codec.decode(model, payload)
    # The worst case: 64-character ids and every float at its longest.
    robots = [worst_body(f"{k:04d}" + "x" * 60) for k in range(codec.MAX_ROBOTS)]
    state = codec.encode(
        WorldState(tick=2**52, stamp=LONG * -1, goal=worst_body("goal"), robots=robots)
    )
    obs = codec.encode(
        Observation(
            tick=2**52, stamp=-LONG, robot=robots[0], goal=worst_body("goal"),
            obstacles=[], neighbors=robots[1:],
        )
    )  # fmt: skip
    assert max(len(state), len(obs)) < codec.MAX_PAYLOAD_BYTES
    assert codec.decode(WorldState, state).robots[-1].id == robots[-1].id
    assert len(codec.decode(Observation, obs).neighbors) == codec.MAX_ROBOTS - 1
    command = VelocityCommand(robot_id="r" * 64, tick=2**52, stamp=-LONG, v=LONG, w=LONG)
    assert len(codec.encode(command)) < codec.max_bytes(VelocityCommand) / 3


def test_decode_errors_are_typed() -> None:
    with pytest.raises(OversizedError) as big:
        codec.decode(VelocityCommand, b" " * (codec.max_bytes(VelocityCommand) + 1))
    assert big.value.category == "oversized"
    with pytest.raises(NonFiniteError) as nan:
        codec.decode(VelocityCommand, b'{"robot_id":"r0","tick":0,"stamp":0,"v":NaN,"w":0}')
    assert nan.value.category == "non_finite"


def carries_limits(data: dict[str, object], *, router: bool) -> None:
    for path, value in LIMITS.items():
        node: object = data
        for part in path.split("/"):
            assert isinstance(node, dict) and part in node, path
            node = node[part]
        assert node == value, path
    if router:
        assert data["low_pass_filter"] == size_filters()


@pytest.mark.parametrize("mode", ["router", "client", "peer"])
def test_every_built_config_has_the_limits(mode: str) -> None:
    config = build_config(ZenohOptions(mode=mode, listen=("tcp/127.0.0.1:0",)))
    for path, value in LIMITS.items():
        assert json.loads(config.get_json(path)) == value, path
    filters = json.loads(config.get_json("low_pass_filter"))
    assert [f["size_limit"] for f in filters] == (
        [f["size_limit"] for f in size_filters()] if mode == "router" else []
    )


def test_every_shipped_and_written_config_has_the_limits(tmp_path: Path) -> None:
    shipped = sorted((REPO / "deploy").glob("*/*.json5"))
    assert len(shipped) == 6
    profile = write_profile(tmp_path / "p", "default", principals_for(["r0", "r1"]), tls=True)
    written = [profile.router_config, *profile.configs.values()]
    for path in [*shipped, *written]:
        data = json5.loads(path.read_text())
        carries_limits(data, router=data["mode"] == "router")
        zenoh.Config.from_file(str(path))
