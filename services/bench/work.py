"""The work alone: what a lockstep tick of a world and its agent hosts costs in CPU when all of
it runs in one process, one after another, with no transport between them: the other floor
under `pursuit bench loop`'s lockstep figures, beside the transport alone
(`services.bench.transport.fan_out`).

Each tick, as the networked run does it: the world makes its tick's payloads (a HostObservation
per host and the WorldState); each host takes its message (`AgentIO.accept_host`), decides
(`HostDecider.decide_rows`) and puts its CommandBatch and due statuses (`send_commands`,
`send_statuses`, on a session with no one else on it); the world takes the batches
(`CommandGate.offer_batch`) and steps with their commands. The hosts' answers drive the
world, so the swarm moves as in the lockstep run over the same ticks. CPU time of the calling
thread per part, and of the whole process (zenoh's threads delivering the puts) per tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from pursuit_msgs import keys
from services.runtime.mailbox import BoundedFifo, Received

WORLD_PARTS = ("encode", "intake", "physics")
HOST_PARTS = ("decode", "guidance", "encode")


@dataclass(frozen=True)
class WorkAlone:
    ticks: int
    world_s: dict[str, float]
    """CPU s per tick of the world's parts (`WORLD_PARTS`)"""
    hosts_s: dict[str, float]
    """CPU s per tick of every host's parts together (`HOST_PARTS`)"""
    process_s: float
    """CPU s per tick of the whole process, its zenoh threads included"""

    @property
    def thread_s(self) -> float:
        """CPU s per tick of the work itself (the calling thread)."""
        return sum(self.world_s.values()) + sum(self.hosts_s.values())


def work_alone(scenario: Path, per_host: int, ticks: int) -> WorkAlone:
    """`ticks` lockstep ticks of `scenario` with `per_host` robots in each agent host (as
    `loop_run` groups them), world and hosts in this process."""
    import zenoh

    from services.agent.core import STATUS_PERIOD, Rejections
    from services.agent.host import AgentHostIO, HostDecider
    from services.convert import TickPayloads, guidance_params, obstacle_json, robot_specs
    from services.runtime.mailbox import LatestByKey
    from services.runtime.zenoh_config import ZenohOptions, build_config
    from services.world.command_gate import CommandGate
    from sim_world.scenario import load_scenario
    from sim_world.world import World

    world = World(load_scenario(scenario))
    specs, params = robot_specs(world), guidance_params(world.scenario)
    ids = world.robot_ids
    groups = [list(range(i, min(i + per_host, len(ids)))) for i in range(0, len(ids), per_host)]
    hosts = [f"h{n}" for n in range(len(groups))]
    driver = {ids[i]: host for host, rows in zip(hosts, groups, strict=True) for i in rows}
    gate = CommandGate(list(ids), command_timeout=1.0)
    log = Rejections("bench work", quiet=True)
    obstacles = obstacle_json(world)
    world_s = dict.fromkeys(WORLD_PARTS, 0.0)
    hosts_s = dict.fromkeys(HOST_PARTS, 0.0)
    batches: BoundedFifo[Received] = BoundedFifo(10 * len(hosts))
    clock = time.thread_time
    with zenoh.open(build_config(ZenohOptions(mode="peer"))) as session:
        name = "bench-work"
        ios = [
            AgentHostIO(session, name, [specs[i] for i in rows], host, LatestByKey(), STATUS_PERIOD)
            for host, rows in zip(hosts, groups, strict=True)
        ]
        deciders = [HostDecider([specs[i] for i in rows], params, batch=True) for rows in groups]
        sub = session.declare_subscriber(
            keys.all_host_cmd_keys(name),
            lambda s: batches.push(Received(str(s.key_expr), s.payload.to_bytes(), 0.0)),
        )
        try:
            process0 = time.process_time()
            for _ in range(ticks):
                c0 = clock()
                payloads = TickPayloads(world, world.observed_goals(), obstacles)
                messages = [payloads.host_observations(rows) for rows in groups]
                payloads.state()
                world_s["encode"] += clock() - c0
                for io, decider, parts in zip(ios, deciders, messages, strict=True):
                    c0 = clock()
                    rows = [
                        r for part in parts for r in io.accept_host(Received("", part, 0.0), log)
                    ]
                    c1 = clock()
                    decider.decide_rows(rows, io, log)
                    io.send_commands()
                    io.send_statuses()
                    c2 = clock()
                    hosts_s["decode"] += c1 - c0
                    hosts_s["guidance"] += c2 - c1
                got = _take(batches, len(hosts))
                c0 = clock()
                tick = world.tick
                for sample in got:
                    gate.offer_batch(sample, driver.get, newest_tick=tick, oldest_tick=tick)
                v, w, _ = gate.velocities(time.monotonic(), require_tick=tick)
                c1 = clock()
                world.step(v, w)
                world_s["intake"] += c1 - c0
                world_s["physics"] += clock() - c1
            process_s = time.process_time() - process0
        finally:
            sub.undeclare()
            for io in ios:
                io.close()
    encode = sum(io.encode_cpu_s for io in ios)
    hosts_s["guidance"] -= encode
    hosts_s["encode"] = encode
    per = 1.0 / max(1, ticks)
    return WorkAlone(
        ticks,
        {k: v * per for k, v in world_s.items()},
        {k: v * per for k, v in hosts_s.items()},
        process_s * per,
    )


def _take(batches: BoundedFifo[Received], count: int) -> list[Received]:
    """The `count` CommandBatches of a tick, as zenoh hands them over (within 5 s)."""
    got: list[Received] = []
    deadline = time.monotonic() + 5.0
    while len(got) < count and time.monotonic() < deadline:
        got += batches.drain(timeout=0.05, at_least=count - len(got))
    if len(got) < count:
        raise RuntimeError(f"{len(got)} of {count} command batches came back")
    return got
