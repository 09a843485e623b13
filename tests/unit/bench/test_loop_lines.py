"""`pursuit bench loop`'s cost line: the world's parts, the hosts' parts and the hosts' engine,
from the summaries the world and `pursuit agents --summary` write."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.agent.host import HostCosts
from services.bench import loop
from services.bench.loop import LoopResult, Usage, _costs_line


def test_the_cost_line_names_the_hosts_engine_and_averages_their_parts() -> None:
    hosts = []
    for engine, guidance_s in (("batch", 0.002), ("batch", 0.004)):
        costs = HostCosts(25, engine)
        costs.start()
        costs.add(100, decode_s=0.001, decide_s=guidance_s + 0.001, encode_s=0.001)
        # the thread's CPU: half the wall time, the statuses half of the encoding
        costs.add_cpu(0.0005, guidance_s / 2 + 0.0005, 0.0005, 0.00025)
        hosts.append(costs.summary())
    world = {"network": {"cost_us_per_robot_tick": {"encode": 1.0, "send": 2.0}}}
    line = _costs_line(LoopResult(world=world, hosts=hosts, usage=Usage()))
    assert "encode 1.00, send 2.00; total 3.00" in line
    assert "decode 10.00, guidance 30.00, encode 10.00 (batch guidance)" in line
    assert "CPU per robot (us): decode 5.00, guidance 15.00, encode 5.00 (statuses 2.50" in line


def test_the_floor_line_shares_the_agents_cpu_a_tick_among_the_cores(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 10 agents of 0.2 ms a tick each over 2 cores: the last command at least 1 ms after the
    # observations; the world's own CPU is not counted.
    monkeypatch.setattr(loop.os, "cpu_count", lambda: 2)
    cpu = {f"agent-{k}": 0.2 for k in range(10)} | {"world": 5.0}
    usage = Usage(window_s=1.0, cpu_s=cpu)
    line = loop._floor_line(LoopResult(world={}, hosts=[], usage=usage), 1000.0, 0.9)
    assert "2.00 ms over 2 cores" in line
    assert "at least 1.00 ms after its observations (3 x round trip p99: 0.90 ms)" in line


def test_the_usage_line_adds_up_the_processes_memory_by_their_shares() -> None:
    # Peak RSS per process (shared libraries counted in each), and the PSS sum: what they
    # take together.
    usage = Usage(
        window_s=1.0,
        cpu_s={"world": 0.1, "agent-0": 0.05, "agent-1": 0.05},
        peak_mb={"world": 300.0, "agent-0": 200.0, "agent-1": 210.0},
        pss_mb={"world": 180.0, "agent-0": 80.0, "agent-1": 90.0},
    )
    line = loop._usage_line(LoopResult(world={}, hosts=[], usage=usage), 100.0, None)
    assert "peak memory world 300 MiB, agent processes 200-210 MiB" in line
    assert "all processes together 350 MiB (PSS, each agent process 80-90)" in line
    assert "total" not in line  # no sum of RSS: it counts the shared pages many times


def test_pss_is_read_for_a_live_process_and_none_once_it_is_gone() -> None:
    import os
    import subprocess
    import sys

    from services.bench.process_stats import peak_rss_mb, pss_mb

    mine = pss_mb(os.getpid())
    peak = peak_rss_mb(os.getpid())
    assert mine is not None and peak is not None
    assert 0.0 < mine <= peak
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert pss_mb(child.pid) is None


def test_the_work_alone_runs_a_world_and_its_hosts_in_one_process() -> None:
    """`work_alone`: every part of the world and of the hosts costs something."""
    from services.bench.work import HOST_PARTS, WORLD_PARTS, work_alone

    scenario = Path(__file__).resolve().parents[2] / "data" / "dense-small.yaml"
    work = work_alone(scenario, 10, 40)
    assert work.ticks == 40
    assert set(work.world_s) == set(WORLD_PARTS) and set(work.hosts_s) == set(HOST_PARTS)
    assert all(v > 0 for v in (*work.world_s.values(), *work.hosts_s.values())), work


def test_the_work_line_shares_the_work_and_the_transport_among_the_cores(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from services.bench.transport import FanOut
    from services.bench.work import WorkAlone

    monkeypatch.setattr(loop.os, "cpu_count", lambda: 2)
    world = {"encode": 0.2e-3, "intake": 0.1e-3, "physics": 0.1e-3}
    hosts = {"decode": 0.1e-3, "guidance": 0.1e-3, "encode": 0.2e-3}
    work = WorkAlone(100, world, hosts, process_s=1e-3)
    fan = FanOut(1000.0, {"n": 10}, {"n": 10}, 0, cpu_per_round_s=0.2e-3)
    line = loop._work_line(work, fan, headless=10000.0)
    assert "world 0.40 (encode 0.20, intake 0.10, physics 0.10), hosts 0.40" in line
    assert "0.80 ms in all (the process, zenoh's threads too: 1.00 ms)" in line
    # 1 ms of CPU a tick over 2 cores: 2000 ticks/s at most
    assert "1.00 ms of CPU a tick over 2 cores: at most 2000 ticks/s = 20.0 % of headless" in line
    none = FanOut(0.0, {}, {}, 5, cpu_per_round_s=0.0)
    assert "no ceiling" in loop._work_line(work, none, headless=10000.0)


def test_the_work_alone_steps_the_world_with_the_hosts_commands(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from services.bench.work import work_alone
    from sim_world.world import World

    scenario = Path(__file__).resolve().parents[2] / "data" / "dense-small.yaml"
    speeds: list[float] = []
    original = World.step

    def step(self: World, v: np.ndarray, w: np.ndarray) -> object:
        speeds.append(float(np.abs(v).sum()))  # 0 if the gate took no command
        return original(self, v, w)

    monkeypatch.setattr(World, "step", step)
    work_alone(scenario, 10, 5)
    assert len(speeds) == 5 and all(s > 0 for s in speeds), speeds
