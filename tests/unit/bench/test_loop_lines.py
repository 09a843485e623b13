"""`pursuit bench loop`'s cost line: the world's parts, the hosts' parts and the hosts' engine,
from the summaries the world and `pursuit agents --summary` write."""

from __future__ import annotations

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
