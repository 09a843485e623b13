"""`pursuit bench loop`'s cost line: the world's parts, the hosts' parts and the hosts' engine,
from the summaries the world and `pursuit agents --summary` write."""

from __future__ import annotations

from services.agent.host import HostCosts
from services.bench.loop import LoopResult, Usage, _costs_line


def test_the_cost_line_names_the_hosts_engine_and_averages_their_parts() -> None:
    hosts = []
    for engine, guidance_s in (("batch", 0.002), ("batch", 0.004)):
        costs = HostCosts(25, engine)
        costs.start()
        costs.add(100, decode_s=0.001, decide_s=guidance_s + 0.001, encode_s=0.001)
        hosts.append(costs.summary())
    world = {"network": {"cost_us_per_robot_tick": {"encode": 1.0, "send": 2.0}}}
    line = _costs_line(LoopResult(world=world, hosts=hosts, usage=Usage()))
    assert "encode 1.00, send 2.00; total 3.00" in line
    assert "decode 10.00, guidance 30.00, encode 10.00 (batch guidance)" in line
