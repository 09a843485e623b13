"""`pursuit up` in lockstep reproduces `pursuit sim`: real processes on 127.0.0.1, one per
agent (or agent hosts), the same seed, the same trajectories."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from pursuit_msgs import codec, keys
from pursuit_msgs.models import CommandBatch, HostObservation
from services.sim.command import SimResult, simulate
from sim_world.scenario import load_scenario
from tests.support.processes import REPO, Procs

pytestmark = pytest.mark.e2e


def up(procs: Procs, port: int, scenario: Path, summary: Path, *extra: str) -> dict:
    child = procs.start(
        "up", "up", str(scenario), "--port", str(port), "--summary", str(summary), "--quiet", *extra
    )
    status = procs.wait(child, timeout=150)
    assert status == 0, procs.log("up")
    return json.loads(summary.read_text())


def test_paper_s2_lockstep_matches_the_headless_run(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    scenario = REPO / "scenarios" / "paper-s2.yaml"
    reference = simulate(load_scenario(scenario)).summary
    got = up(procs, free_port, scenario, tmp_path / "s2.json")
    dt = load_scenario(scenario).dt
    assert got["captured"] and reference["captured"]
    assert abs(got["capture_time"] - reference["capture_time"]) <= dt + 1e-9
    for mine, ref in zip(got["robots"], reference["robots"], strict=True):
        assert mine["id"] == ref["id"]
        assert abs(mine["capture_time"] - ref["capture_time"]) <= dt + 1e-9, mine["id"]
    assert got["network"]["lockstep_waits_timed_out"] == 0
    assert got["network"]["commands_rejected"] == {}


def test_swarm_of_20_agent_processes_has_the_headless_trajectories(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    scenario = REPO / "scenarios" / "swarm-20.yaml"
    reference = simulate(load_scenario(scenario))
    got = up(procs, free_port, scenario, tmp_path / "swarm.json")
    assert got["robots"] == reference.summary["robots"]  # capture times, paths, clearances
    assert got["capture_time"] == reference.summary["capture_time"]
    final = reference.trace.robots[-1]
    ids = [r["id"] for r in got["robots"]]
    for i, rid in enumerate(ids):
        assert got["final_poses"][rid] == pytest.approx(final[i].tolist(), abs=0.0), rid
    assert all(n > 0 for n in got["network"]["commands_by_robot"].values())
    assert got["network"]["agents_joined"]["agent"] == len(ids)


def test_agent_hosts_give_the_same_run(procs: Procs, free_port: int, tmp_path: Path) -> None:
    scenario = REPO / "tests" / "data" / "e2e-small.yaml"
    reference = simulate(load_scenario(scenario)).summary
    got = up(procs, free_port, scenario, tmp_path / "hosts.json", "--agents-per-process", "2")
    assert got["robots"] == reference["robots"]
    assert math.isclose(got["capture_time"], reference["capture_time"])


@pytest.mark.parametrize("per_process", [1, 2], ids=["agents", "hosts"])
def test_the_log_has_every_message_the_world_reports(
    procs: Procs, free_port: int, tmp_path: Path, per_process: int
) -> None:
    """Single agents: one obs and one cmd channel per robot. Agent hosts (of 2 and 1
    robots): their batch channels, each with its batch's JSON Schema, hold every robot's
    observations and commands (but those the world put before it knew of the hosts)."""
    from services.log.reader import LogReader

    scenario = REPO / "tests" / "data" / "e2e-small.yaml"
    log = tmp_path / "run.mcap"
    got = up(
        procs, free_port, scenario, tmp_path / "s.json", "--record", str(log),
        "--agents-per-process", str(per_process),
    )  # fmt: skip
    net = got["network"]
    robots = [r["id"] for r in got["robots"]]
    obs: Counter[str] = Counter()
    cmds: Counter[str] = Counter()
    puts = 0
    with LogReader(log) as reader:
        info = reader.info()
        kinds = [m.json()["kind"] for m in reader.messages(["pursuit/default/events"])]
        for message in reader.messages(lambda t: keys.topic_kind(t) in KINDS):
            kind = keys.topic_kind(message.topic)
            data = message.json()
            puts += kind in ("obs", "host_obs")
            if kind == "obs":
                obs[data["robot"]["id"]] += 1
            elif kind == "cmd":
                cmds[data["robot_id"]] += 1
            elif kind == "host_obs":
                observed = len(data["sensed_robots"])
                obs.update(data["bodies"]["id"][:observed])
            else:
                cmds.update(c["robot_id"] for c in data["commands"])
        schemas = reader.schemas()
    assert info.finalized
    counts = {topic: channel.count for topic, channel in info.channels.items()}
    assert counts["pursuit/default/state"] == net["ticks_published"] == got["ticks"]
    assert sum(obs.values()) == len(robots) * net["ticks_published"] + net["observation_resends"]
    assert puts == net["observation_puts"]
    batches = [t for t in info.channels if keys.topic_kind(t) in ("host_obs", "host_cmd")]
    if per_process == 1:
        assert batches == []
    else:
        assert len(batches) == 4  # two hosts, obs and cmd each
        for topic in batches:
            model = codec.model_for_key(topic)
            assert model in (HostObservation, CommandBatch)
            assert schemas[topic] == codec.json_schema(model)
        # one put per host and tick (and re-send), not one per robot; but tick 0's first
        # put, before the world knew of the hosts
        assert puts <= 2 * net["ticks_published"] + net["observation_resends"] + len(robots)
    assert net["commands_rejected"] == {}
    for rid in robots:
        # Every command the world took is in the log; an agent answers a re-sent observation
        # again (with the same command), so the log may hold up to one more per re-send.
        taken = net["commands_by_robot"][rid]
        assert taken <= cmds[rid] <= taken + net["observation_resends"]
        assert counts[f"pursuit/default/robot/{rid}/status"] > 0
    assert counts["pursuit/default/map"] >= 1
    assert "captured" in kinds and kinds[-1] == "end"


KINDS = ("obs", "cmd", "host_obs", "host_cmd")


@pytest.mark.slow
def test_a_dense_swarm_in_agent_hosts_has_the_headless_trajectories(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    # 30 robots that each sense about five others, in two hosts of 15 (scalar guidance, as
    # `pursuit sim` below 64 robots): every observation carries several neighbours.
    scenario = REPO / "tests" / "data" / "dense-small.yaml"
    reference = simulate(load_scenario(scenario))
    got = up(procs, free_port, scenario, tmp_path / "dense.json", "--agents-per-process", "15")
    assert got["robots"] == reference.summary["robots"]
    assert_same_run(got, reference)


def assert_same_run(got: dict[str, Any], reference: SimResult) -> None:
    """`pursuit up`'s summary `got` has the ticks and the exact final poses of `pursuit sim`'s
    run, with no command refused and no lockstep wait timed out."""
    assert got["ticks"] == reference.summary["ticks"]
    final = reference.trace.robots[-1]
    for i, rid in enumerate(r["id"] for r in got["robots"]):
        assert got["final_poses"][rid] == pytest.approx(final[i].tolist(), abs=0.0), rid
    assert got["network"]["commands_rejected"] == {}
    assert got["network"]["lockstep_waits_timed_out"] == 0


@pytest.mark.slow
def test_a_dense_batch_swarm_split_unevenly_has_the_headless_trajectories(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    # 72 robots: `pursuit sim` runs them through BatchPursuer, and so must hosts of 25, 25 and
    # 22 robots (the engine follows the run's robot count, not a host's share).
    scenario = REPO / "tests" / "data" / "dense-batch.yaml"
    reference = simulate(load_scenario(scenario))
    got = up(procs, free_port, scenario, tmp_path / "batch.json", "--agents-per-process", "25")
    assert_same_run(got, reference)
