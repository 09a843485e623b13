"""`pursuit bench loop`: the networked control loop's figures, beside the baselines of the
same run.

Baselines, measured first, all over tcp/127.0.0.1:
- raw round trip: one process puts a ping, another answers it with a pong; from the first's
  put to its receipt of the pong. Twice: the answer put from the zenoh callback itself, and
  put from the main thread, which takes the pings as an agent takes its observations.
- timer: how late a bare Python loop on a 50 Hz and a 20 Hz schedule wakes up (the floor
  under any real-time figure), and the machine's load (other processes included: on a shared
  machine the real-time figures are pessimistic; judge them against these).
- headless: `pursuit sim` of the dense 100-robot scenario over the ticks the lockstep run made,
  ticks/s.
- the transport alone, for the ten-agent and the dense-100 points: as many echo processes as
  the point has agent processes, each sent the point's messages and answering with one of its
  answers' size, doing no work (`services.bench.transport.fan_out`): the rounds/s and reply
  latency that bound any design sending those messages between those processes, and the CPU
  all those processes spend a round;
- the work alone, for the dense-100 point: the world's and its hosts' work of the lockstep
  run's ticks in one process, one after another, with no transport
  (`services.bench.work.work_alone`), CPU a tick by part. With the transport alone's CPU it
  gives the most ticks/s the machine's cores allow any such design.

Points (a world and agent processes; `--seconds` of stepping each):
- one agent, lockstep: ticks/s against 1 / the round trip p50;
- 10 agent processes, lockstep: loop latency p99 against the round trip p99; real time 50 Hz;
- 100 robots of a dense swarm (scenarios/dense-100.yaml) in 4 agent hosts: lockstep ticks/s
  against the headless ones, real time at 50 Hz;
- 100 agent processes of the same swarm at 20 Hz for `--long-seconds` (a ≥ 99 % share needs
  more than the 60 ticks of 3 s): the share of complete ticks, and what each process costs in
  CPU seconds per tick beside the period (the limit of the machine);
- world cost per robot per tick with 100, 200 and 1000 dense robots in 4 hosts (lockstep):
  the world's encode, send, intake and physics, its CPU time, the hosts' decode, guidance and
  encode;
- 1000 robots of a dense swarm (scenarios/dense-1000.yaml) in 4 hosts, real time at 20 Hz
  for `--long-seconds`: complete ticks, overruns, latency, memory and CPU of every process.

Loop latency: from the world putting a tick's observation to the world receiving the command
answering it (every robot, every tick). A tick is complete when every robot's command
answering its observation came within one period of the observation's put. CPU seconds per
tick are measured over the middle of each run (from /proc), so start-up is left out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import decode
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import Event
from services.bench.process_stats import cpu_seconds, peak_rss_mb, pss_mb
from services.bench.transport import FanOut, fan_out, round_trip
from services.bench.work import WorkAlone, work_alone
from services.runtime.children import Child, Children, pursuit_argv
from services.runtime.latency import latency_figures
from services.runtime.mailbox import LatestSlot
from services.runtime.zenoh_config import (
    ZenohOptions,
    build_config,
    free_tcp_port,
    loopback_endpoint,
)

POINTS = ("one", "ten", "dense100", "procs100", "scale", "dense1000")
HOSTS = 4
"""agent hosts of the dense points"""

RING_SCENARIO = """\
name: bench-loop-{n}
dt: 0.01
capture_radius: 0.5
end: {{on: first_capture, max_time: 100000}}
seed: 1
goal:
  start: [0, 0]
  motion: {{kind: circle, speed: 1.0, heading: 0.0, turn_rate: 0.05}}
swarm:
  count: {n}
  placement: {{kind: ring, center: [0, 0], radius: 3000}}
  speed: 0.5
  law: vpgl
  id_prefix: b
sensing: {{range: 15}}
"""
"""Robots far from a slowly circling goal and from each other: the loop's own cost."""


@dataclass(frozen=True)
class LoopBenchOptions:
    seconds: float
    """wall s of stepping per measurement"""
    long_seconds: float
    """wall s of the 100-process and the 1000-robot real-time points"""
    points: tuple[str, ...]
    scenarios: Path


def options_from(args: argparse.Namespace) -> LoopBenchOptions:
    from pursuit_msgs.errors import ConfigError

    points = tuple(p for p in (args.points or ",".join(POINTS)).split(",") if p)
    unknown = sorted(set(points) - set(POINTS))
    if unknown:
        raise ConfigError(f"--points: unknown {unknown}; choose from {', '.join(POINTS)}")
    if args.quick:
        points = tuple(p for p in points if p in ("one", "ten", "dense100"))
    for name in ("seconds", "long_seconds"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 2.0):
            raise ConfigError(f"--{name.replace('_', '-')} must be at least 2 s, not {value}")
    return LoopBenchOptions(
        seconds=float(args.seconds),
        long_seconds=float(args.long_seconds),
        points=points,
        scenarios=args.scenarios,
    )


def bench(args: argparse.Namespace) -> int:
    return run_bench(options_from(args))


def timer_lateness(seconds: float, rate: float = 50.0) -> dict[str, Any]:
    """How late a plain Python loop wakes up for a `rate` Hz schedule on this machine: the
    floor under the world's own real-time ticks."""
    cond = threading.Condition()
    late: list[float] = []
    due = time.monotonic()
    end = due + seconds
    while due < end:
        due += 1.0 / rate
        with cond:
            while (left := due - time.monotonic()) > 0:
                cond.wait(left)
        late.append(time.monotonic() - due)
    figures = latency_figures(late)
    figures["over_3ms"] = sum(x > 0.003 for x in late) / max(1, len(late))
    return figures


# -- the machine: CPU from /proc -----------------------------------------------------


def machine_cpu() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine since boot, every core summed."""
    values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    idle = values[3] + (values[4] if len(values) > 4 else 0)
    tick = os.sysconf("SC_CLK_TCK")
    return (sum(values) - idle) / tick, sum(values) / tick


@dataclass
class Usage:
    """CPU and memory of a run's processes over its steady window."""

    window_s: float = 0.0
    cpu_s: dict[str, float] = field(default_factory=dict)
    """process name -> CPU s within the window"""
    peak_mb: dict[str, float] = field(default_factory=dict)
    """process name -> peak resident memory (VmHWM), MiB"""
    pss_mb: dict[str, float] = field(default_factory=dict)
    """process name -> proportional set size at the end of the window, MiB (adds up)"""
    machine_busy: float = 0.0
    """share of the machine's CPU busy in the window (every process on it)"""


def _sample(children: list[Child]) -> tuple[float, dict[str, float], tuple[float, float]]:
    cpu = {c.name: s for c in children if (s := cpu_seconds(c.pid)) is not None}
    return time.monotonic(), cpu, machine_cpu()


class StartWatch:
    """A client session on the world's router that notes when the world starts stepping
    (its `started` Event)."""

    def __init__(self, endpoint: str) -> None:
        self.started: LatestSlot[float] = LatestSlot()
        config = build_config(ZenohOptions(mode="client", connect=(endpoint,)))
        deadline = time.monotonic() + 60.0
        while True:  # the world's router may not listen yet
            try:
                self.session = zenoh.open(config)
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.sub = self.session.declare_subscriber(keys.events_key(), self._on_event)

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = decode(Event, sample.payload.to_bytes())
        except DecodeError:
            return
        if event.kind == "started":
            self.started.push(time.monotonic())

    def close(self) -> None:
        self.sub.undeclare()
        self.session.close()


# -- one run ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopSetup:
    scenario: Path
    mode: str
    """'lockstep' | 'realtime'"""
    seconds: float
    per_process: int = 1
    """robots per agent process: 1 is one `pursuit agent` each, more an agent host each"""
    rate: float = 50.0
    """real time: Hz"""
    status_period: float | None = None
    """agents' `--status-period` (sim s; None: their default)"""


@dataclass
class LoopResult:
    world: dict[str, Any]
    """the world's summary"""
    hosts: list[dict[str, Any]]
    """each agent host's summary (agent hosts only)"""
    usage: Usage

    @property
    def net(self) -> dict[str, Any]:
        return dict(self.world["network"])

    def ticks_per_s(self, seconds: float) -> float:
        return float(self.world["ticks"]) / seconds

    def cpu_per_tick(self, name: str, ticks_per_s: float) -> float:
        """CPU s of process `name` per tick in the steady window."""
        cpu = self.usage.cpu_s.get(name)
        if cpu is None or self.usage.window_s <= 0:
            return float("nan")
        return cpu / self.usage.window_s / max(1e-9, ticks_per_s)

    def cpu_per_tick_of_all(self, ticks_per_s: float, *, agents_only: bool = False) -> float:
        """CPU s per tick of every process (or of every agent process) together."""
        names = [n for n in self.usage.cpu_s if not (agents_only and n == "world")]
        return sum(self.cpu_per_tick(n, ticks_per_s) for n in names)


def loop_run(setup: LoopSetup, workdir: Path) -> LoopResult:
    """One world and its agent processes for `setup.seconds` of stepping."""
    from sim_world.scenario import load_scenario

    tag = f"{setup.scenario.stem}-{setup.mode}-{setup.per_process}"
    summary = workdir / f"summary-{tag}.json"
    endpoint = loopback_endpoint(free_tcp_port())
    world_argv = pursuit_argv(
        "world", str(setup.scenario), "--mode", setup.mode, "--listen", endpoint, "--quiet",
        "--duration", str(setup.seconds), "--wait-agents", "300", "--summary", str(summary),
        "--rate", str(setup.rate), "--command-timeout", "1.0",
    )  # fmt: skip
    robot_ids = [r.id for r in load_scenario(setup.scenario).robots]
    k = setup.per_process
    host_summaries: list[Path] = []
    usage = Usage()
    with Children(grace=10.0) as children:
        quiet = subprocess.DEVNULL
        world = children.start("world", world_argv, stdout=quiet)
        watch = StartWatch(endpoint)
        try:
            common: tuple[str, ...] = ("--connect", endpoint, "--quiet")
            if setup.status_period is not None:
                common += ("--status-period", str(setup.status_period))
            if k == 1:
                argvs = [pursuit_argv("agent", "--robot", rid, *common) for rid in robot_ids]
            else:
                argvs = []
                for n, i in enumerate(range(0, len(robot_ids), k)):
                    host_summaries.append(workdir / f"host-{tag}-{n}.json")
                    group = ",".join(robot_ids[i : i + k])
                    flags = ("--robots", group, "--summary", str(host_summaries[-1]))
                    argvs.append(pursuit_argv("agents", *flags, *common))
            agents = [children.start(f"agent-{n}", a, stderr=quiet) for n, a in enumerate(argvs)]
            everyone = [world, *agents]
            started = None
            window: list[tuple[float, dict[str, float], tuple[float, float]]] = []
            while world.poll() is None:
                time.sleep(0.1)
                dead = [a for a in agents if a.poll() not in (None, 0)]
                if dead:
                    raise RuntimeError(f"{dead[0].name} exited with {dead[0].poll()}")
                if started is None:
                    started = watch.started.take(0.0)
                    continue
                age = time.monotonic() - started
                # The steady window: from 1/4 into the stepping to just before its end.
                if not window and age >= setup.seconds / 4:
                    window.append(_sample(everyone))
                elif len(window) == 1 and age >= setup.seconds - 0.3:
                    window.append(_sample(everyone))
                    _memory_of([world], usage)
            # The agents' memory once the world is done: reading a process's PSS walks its
            # page tables (about 1 ms of CPU each), which for 100 agent processes made the
            # last ticks of a real-time run late.
            _memory_of(agents, usage)
            children.stop(agents)
        finally:
            watch.close()
    if world.poll() != 0:
        raise RuntimeError(f"world exited with status {world.poll()}")
    if len(window) == 2:
        (t0, cpu0, m0), (t1, cpu1, m1) = window
        usage.window_s = t1 - t0
        usage.cpu_s = {name: cpu1[name] - cpu0[name] for name in cpu1 if name in cpu0}
        usage.machine_busy = (m1[0] - m0[0]) / max(1e-9, m1[1] - m0[1])
    hosts = [json.loads(p.read_text()) for p in host_summaries if p.exists()]
    return LoopResult(json.loads(summary.read_text()), hosts, usage)


def _memory_of(processes: list[Any], usage: Usage) -> None:
    """Note the peak resident memory and the PSS of each of `processes` that is alive."""
    for c in processes:
        if (mb := peak_rss_mb(c.pid)) is not None:
            usage.peak_mb[c.name] = mb
        if (mb := pss_mb(c.pid)) is not None:
            usage.pss_mb[c.name] = mb


# -- scenarios --------------------------------------------------------------------------------


def ring_scenario(n: int, workdir: Path) -> Path:
    path = workdir / f"ring-{n}.yaml"
    path.write_text(RING_SCENARIO.format(n=n))
    return path


def dense_scenario(n: int, scenarios: Path, workdir: Path) -> Path:
    """The dense swarm of n robots: scenarios/dense-{n}.yaml if shipped, else dense-1000's
    arena shrunk to the same density (robots per m^2) with its obstacles that fit."""
    shipped = scenarios / f"dense-{n}.yaml"
    if shipped.exists():
        return shipped
    data = yaml.safe_load((scenarios / "dense-1000.yaml").read_text())
    # YAML 1.1 reads the key `on` as true; the scenario loader reads it as a name.
    data["end"] = {("on" if k is True else k): v for k, v in data["end"].items()}
    count = data["swarm"]["count"]
    half = data["bounds"][1][0] * math.sqrt(n / count)
    data["name"] = f"dense-{n}"
    data["swarm"]["count"] = n
    data["bounds"] = [[-half, -half], [half, half]]
    data["obstacles"] = [
        o for o in data["obstacles"] if all(abs(c) + o["radius"] < half for c in o["center"])
    ]
    path = workdir / f"dense-{n}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def headless_ticks_per_s(scenario: Path, ticks: int) -> float:
    """`pursuit sim` of `scenario` (guidance auto) for its first `ticks` ticks: ticks/s. The
    same ticks as the networked run it is compared with (a swarm's later ticks, with more
    robots avoiding each other, cost more than its first), and the batch kernel loaded before
    the clock starts, as an agent host loads it before its first answer."""
    from services.guidance.batch import load_kernel
    from services.sim.command import simulate
    from sim_world.scenario import load_scenario

    loaded = load_scenario(scenario)
    load_kernel()
    asked = 0

    def after_ticks() -> bool:
        nonlocal asked
        asked += 1
        return asked > ticks

    started = time.perf_counter()
    result = simulate(loaded, trace_every=10**9, should_stop=after_ticks)
    return float(result.summary["ticks"]) / (time.perf_counter() - started)


def tick_messages(scenario: Path, per_process: int) -> tuple[list[bytes], int]:
    """What a lockstep tick of `scenario` sends with `per_process` robots in each agent
    process (as `loop_run` groups them): each process's observation payload at the first tick
    (a robot's Observation for one robot, else a HostObservation of the group's), and the
    size of the largest answer (a VelocityCommand, or a CommandBatch of the group's
    commands), with numbers of full precision."""
    from services.convert import TickPayloads, command_batches, command_payload, obstacle_json
    from services.guidance import Decision
    from sim_world.scenario import load_scenario
    from sim_world.world import World

    world = World(load_scenario(scenario))
    tick = TickPayloads(world, world.observed_goals(), obstacle_json(world))
    ids = world.robot_ids
    starts = range(0, len(ids), per_process)
    groups = [list(range(i, min(i + per_process, len(ids)))) for i in starts]
    decision = Decision(1 / 3, -2 / 7, "pursuit", 1 / 9, None, None, 7 / 3, -5 / 11, 1 / 13, ())
    if per_process == 1:
        pings = tick.observations()
        answers = [command_payload(rid, 1000, 10.000000000000002, decision) for rid in ids]
    else:
        pings = [tick.host_observations(rows)[0] for rows in groups]
        answers = [
            command_batches(
                [command_payload(ids[i], 1000, 10.000000000000002, decision) for i in rows]
            )[0]
            for rows in groups
        ]
    return pings, max(len(a) for a in answers)


# -- printing ---------------------------------------------------------------------------------


def _ms(figures: dict[str, Any]) -> str:
    if not figures.get("n"):
        return "no samples"
    return f"p50 {figures['p50']:.3f} ms, p99 {figures['p99']:.3f} ms (n={figures['n']})"


def _out(text: str) -> None:
    print(text, flush=True)


def _realtime_line(who: str, result: LoopResult) -> str:
    net = result.net
    share = net["realtime_ticks_all_in_time"] / max(1, net["realtime_ticks"])
    late = net["realtime_ticks"] - net["realtime_ticks_all_in_time"]
    named = net.get("realtime_late_ticks", [])
    which = ""
    if named:
        which = f": tick {', '.join(map(str, named))}{' ...' if late > len(named) else ''}"
    return (
        f"realtime {net['rate_hz']:g} Hz, {who}: {100 * share:6.2f} % of "
        f"{net['realtime_ticks']} ticks complete ({late} not{which}), "
        f"{net['realtime_overruns']} overruns; "
        f"latency {_ms(net['loop_latency_ms'])}; world wakes late by "
        f"{_ms(net['realtime_wake_late_ms'])}; machine CPU busy "
        f"{100 * result.usage.machine_busy:.0f} %"
    )


def _usage_line(result: LoopResult, ticks_per_s: float, period: float | None) -> str:
    """World and agents: CPU s per tick (against the period), peak memory."""
    names = sorted(result.usage.cpu_s)
    agents = [n for n in names if n != "world"]
    per_tick = {n: result.cpu_per_tick(n, ticks_per_s) for n in names}
    agent_cpu = [per_tick[n] for n in agents]
    mem = result.usage.peak_mb
    agent_mem = [mem[n] for n in agents if n in mem]
    text = f"    CPU per tick: world {1e3 * per_tick.get('world', float('nan')):.2f} ms"
    if agent_cpu:
        text += (
            f", each agent process mean {1e3 * sum(agent_cpu) / len(agent_cpu):.2f} ms "
            f"(max {1e3 * max(agent_cpu):.2f}), all {1e3 * sum(per_tick.values()):.1f} ms"
        )
    if period is not None:
        cores = os.cpu_count() or 1
        text += f" against a period of {1e3 * period:.0f} ms x {cores} cores"
    if mem:
        text += f"; peak memory world {mem.get('world', float('nan')):.0f} MiB"
        if agent_mem:
            text += f", agent processes {min(agent_mem):.0f}-{max(agent_mem):.0f} MiB"
    if result.usage.pss_mb:
        # RSS counts the shared libraries once per process; PSS shares them out
        pss = result.usage.pss_mb
        text += f"; all processes together {sum(pss.values()):.0f} MiB (PSS"
        if agent_mem and len(agent_mem) > 1:
            share = [pss[n] for n in agents if n in pss]
            text += f", each agent process {min(share):.0f}-{max(share):.0f}"
        text += ")"
    return text


def _floor_line(result: LoopResult, ticks_per_s: float, target_ms: float) -> str:
    """The agents' CPU a tick shared by the machine's cores: the soonest the last of a tick's
    commands can come after its observations are put, whatever the network does."""
    cores = os.cpu_count() or 1
    total = result.cpu_per_tick_of_all(ticks_per_s, agents_only=True)
    return (
        f"    the agents' CPU a tick, {1e3 * total:.2f} ms over {cores} cores: a tick's last "
        f"command comes at least {1e3 * total / cores:.2f} ms after its observations "
        f"(3 x round trip p99: {target_ms:.2f} ms)"
    )


def fan_out_of(scenario: Path, per_process: int, seconds: float) -> tuple[FanOut, int, int]:
    """`fan_out` with the messages of a lockstep tick of `scenario` (`tick_messages`): the
    result, the largest observation payload and the answer's size, bytes."""
    pings, answer = tick_messages(scenario, per_process)
    return fan_out(seconds, pings, answer), max(len(p) for p in pings), answer


def _transport_line(
    measured: tuple[FanOut, int, int], rtt: dict[str, Any], headless: float | None
) -> str:
    """The transport alone with a point's messages: its rounds/s, against the headless
    ticks/s when given, and its replies' latency against the round trip's p99."""
    fan, out_bytes, back_bytes = measured
    if not fan.last.get("n"):
        return f"    the transport alone: no round complete ({fan.lost} lost)"
    count = fan.reply["n"] // fan.last["n"]
    share = None if headless is None else 100 * fan.rounds_per_s / headless
    against = "" if share is None else f" = {share:.1f} % of headless"
    return (
        f"    the transport alone: {count} echo processes, each sent this point's message "
        f"({out_bytes} B at most) and answering with one of {back_bytes} B, no work: "
        f"{fan.rounds_per_s:.0f} rounds/s{against}; replies {_ms(fan.reply)}, "
        f"p99 = {fan.reply['p99'] / rtt['p99']:.1f} x round trip p99; "
        f"all processes' CPU {1e3 * fan.cpu_per_round_s:.2f} ms a round"
        + (f"; {fan.lost} rounds lost" if fan.lost else "")
    )


def _work_line(work: WorkAlone, fan: FanOut, headless: float) -> str:
    """The work alone (`work_alone`) by part, and the ceiling it and the transport alone put
    on the lockstep ticks/s: all cores busy with nothing but their CPU."""
    cores = os.cpu_count() or 1
    if not fan.last.get("n"):
        return "    the work alone: no ceiling (the transport alone completed no round)"

    def parts(values: dict[str, float]) -> str:
        return ", ".join(f"{k} {1e3 * v:.2f}" for k, v in values.items())

    floor = work.thread_s + fan.cpu_per_round_s
    ceiling = cores / floor
    return (
        f"    the work alone: the world and its hosts' work of the same {work.ticks} ticks in "
        f"one process, no transport, CPU a tick (ms): world {1e3 * sum(work.world_s.values()):.2f} "
        f"({parts(work.world_s)}), hosts {1e3 * sum(work.hosts_s.values()):.2f} "
        f"({parts(work.hosts_s)}); {1e3 * work.thread_s:.2f} ms in all (the process, zenoh's "
        f"threads too: {1e3 * work.process_s:.2f} ms)\n"
        f"    work alone + transport alone: {1e3 * floor:.2f} ms of CPU a tick over {cores} "
        f"cores: at most {ceiling:.0f} ticks/s = {100 * ceiling / headless:.1f} % of headless"
    )


def _costs_line(result: LoopResult) -> str:
    world = result.net["cost_us_per_robot_tick"]
    parts = ", ".join(f"{k} {v:.2f}" for k, v in world.items())
    text = f"    world per robot per tick (us): {parts}; total {sum(world.values()):.2f}"
    if result.hosts:
        keys_ = ("decode", "guidance", "encode")
        host = {
            k: sum(h["cost_us_per_robot"][k] for h in result.hosts) / len(result.hosts)
            for k in keys_
        }
        text += "; hosts per robot (us): " + ", ".join(f"{k} {host[k]:.2f}" for k in keys_)
        engines = sorted({str(h.get("engine", "?")) for h in result.hosts})
        text += f" ({'/'.join(engines)} guidance)"
        cpus = [h["cpu_us_per_robot"] for h in result.hosts if "cpu_us_per_robot" in h]
        if cpus:
            cpu = {k: sum(c[k] for c in cpus) / len(cpus) for k in (*keys_, "statuses")}
            text += (
                "\n    hosts' loop thread, CPU per robot (us): "
                + ", ".join(f"{k} {cpu[k]:.2f}" for k in keys_)
                + f" (statuses {cpu['statuses']:.2f} of it)"
            )
    return text


# -- the suite --------------------------------------------------------------------------------


def run_bench(options: LoopBenchOptions) -> int:
    seconds = options.seconds
    points = options.points
    cores = os.cpu_count() or 1
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    _out(f"machine: {cores} cores; load average {load} (1, 5, 15 min) at the start")
    _out(f"zenoh round trip (2 processes, tcp/127.0.0.1, {seconds:.0f} s each)")
    rtt_callback = round_trip(seconds, from_loop=False)
    rtt = round_trip(seconds, from_loop=True)
    _out(f"  echo from the callback:     {_ms(rtt_callback)}")
    _out(f"  echo from the main loop:    {_ms(rtt)}   (the baseline below)")
    busy0 = machine_cpu()
    for rate in (50.0, 20.0):
        jitter = timer_lateness(min(seconds, 3.0), rate)
        _out(
            f"timer: a bare Python {rate:g} Hz loop wakes late by {_ms(jitter)}; "
            f"{100 * jitter['over_3ms']:.1f} % of its ticks over 3 ms late"
        )
    busy1 = machine_cpu()
    share = (busy1[0] - busy0[0]) / max(1e-9, busy1[1] - busy0[1])
    _out(f"machine CPU busy while the timer ran (others' processes): {100 * share:.0f} %")
    with tempfile.TemporaryDirectory(prefix="pursuit-bench-") as tmp:
        work = Path(tmp)
        if "one" in points:
            one = loop_run(LoopSetup(ring_scenario(1, work), "lockstep", seconds), work)
            rate = one.ticks_per_s(seconds)
            ideal = 1e3 / rtt["p50"]
            _out(
                f"lockstep, 1 agent process: {rate:8.1f} ticks/s = {100 * rate / ideal:.0f} % "
                f"of 1 / round trip p50 ({ideal:.0f}/s; target >= 50 %); "
                f"obs put -> cmd {_ms(one.net['loop_latency_ms'])}"
            )
            _out(_costs_line(one))
            _out(_usage_line(one, rate, None))
            turn = one.cpu_per_tick_of_all(rate)
            _out(
                f"    the world and the agent take turns in lockstep: their CPU a tick, "
                f"{1e3 * turn:.3f} ms (zenoh's threads included), allows "
                f"{1 / turn:.0f} ticks/s = {100 / turn / ideal:.0f} % of 1 / round trip p50 "
                "if none of it overlapped"
            )
        if "ten" in points:
            ten = loop_run(LoopSetup(ring_scenario(10, work), "lockstep", seconds), work)
            p99 = ten.net["loop_latency_ms"]["p99"]
            _out(
                f"lockstep, 10 agent processes: {ten.ticks_per_s(seconds):8.1f} ticks/s; "
                f"obs put -> cmd {_ms(ten.net['loop_latency_ms'])}; p99 = "
                f"{p99 / rtt['p99']:.1f} x round trip p99 (target <= 3)"
            )
            _out(_usage_line(ten, ten.ticks_per_s(seconds), None))
            _out(_floor_line(ten, ten.ticks_per_s(seconds), 3 * rtt["p99"]))
            _out(_transport_line(fan_out_of(ring_scenario(10, work), 1, seconds), rtt, None))
            rt = loop_run(LoopSetup(ring_scenario(10, work), "realtime", seconds), work)
            _out(_realtime_line("10 agent processes", rt))
        dense100 = dense_scenario(100, options.scenarios, work)
        if "dense100" in points:
            lock = loop_run(LoopSetup(dense100, "lockstep", seconds, 100 // HOSTS), work)
            rate = lock.ticks_per_s(seconds)
            headless = headless_ticks_per_s(dense100, int(lock.world["ticks"]))
            _out(
                f"headless, {dense100.stem}, its first {lock.world['ticks']} ticks (those of "
                f"the lockstep run below): {headless:8.1f} ticks/s (pursuit sim)"
            )
            _out(
                f"lockstep, 100 dense robots in {HOSTS} hosts: {rate:8.1f} ticks/s = "
                f"{100 * rate / headless:.1f} % of headless (target >= 15 %); "
                f"obs put -> cmd {_ms(lock.net['loop_latency_ms'])}"
            )
            _out(_costs_line(lock))
            _out(_usage_line(lock, rate, None))
            cpu_all = lock.cpu_per_tick_of_all(rate)
            _out(
                f"    all processes' CPU a tick, {1e3 * cpu_all:.2f} ms over {cores} cores, allows "
                f"at most {cores / cpu_all:.0f} ticks/s = {100 * cores / cpu_all / headless:.1f} % "
                f"of headless; 15 % needs {1e3 * cores / (0.15 * headless):.2f} ms a tick"
            )
            fan = fan_out_of(dense100, 100 // HOSTS, seconds)
            _out(_transport_line(fan, rtt, headless))
            alone = work_alone(dense100, 100 // HOSTS, int(lock.world["ticks"]))
            _out(_work_line(alone, fan[0], headless))
            rt = loop_run(LoopSetup(dense100, "realtime", seconds, 100 // HOSTS), work)
            _out(_realtime_line(f"100 dense robots in {HOSTS} hosts", rt) + " (target 99.9 %)")
            _out(_usage_line(rt, 50.0, 1 / 50.0))
        if "procs100" in points:
            procs = options.long_seconds
            rt = loop_run(LoopSetup(dense100, "realtime", procs, 1, rate=20.0), work)
            _out(_realtime_line("100 dense robots, 100 agent processes", rt) + " (target 99 %)")
            _out(_usage_line(rt, 20.0, 1 / 20.0))
        if "scale" in points:
            per_robot: dict[int, float] = {}
            cpu_per_robot: dict[int, float] = {}
            for n in (100, 200, 1000):
                scenario = dense_scenario(n, options.scenarios, work)
                lock = loop_run(LoopSetup(scenario, "lockstep", seconds, n // HOSTS), work)
                rate = lock.ticks_per_s(seconds)
                cost = lock.net["cost_us_per_robot_tick"]
                per_robot[n] = sum(cost.values())
                cpu = lock.cpu_per_tick("world", rate)
                cpu_per_robot[n] = cpu / n
                _out(
                    f"lockstep, {n} dense robots in {HOSTS} hosts: {rate:7.1f} ticks/s; "
                    f"world CPU {1e6 * cpu / n:.1f} us per robot per tick"
                )
                _out(_costs_line(lock))
            growth = per_robot[1000] / max(1e-9, per_robot[100])
            cpu_growth = cpu_per_robot[1000] / max(1e-12, cpu_per_robot[100])
            _out(
                f"world cost per robot per tick, 1000 against 100 robots: loop wall time "
                f"x{growth:.2f}, world CPU time x{cpu_growth:.2f} (target <= 1.2; on a busy "
                "machine the wall time also counts the waits for the CPU)"
            )
        if "dense1000" in points:
            scenario = dense_scenario(1000, options.scenarios, work)
            long = options.long_seconds
            # Each AgentStatus carries the robot's polar diagram, which a batch host builds
            # only for it: the status rate is part of the load, so both are shown.
            for status in (None, 1.0):
                setup = LoopSetup(scenario, "realtime", long, 1000 // HOSTS, 20.0, status)
                rt = loop_run(setup, work)
                every = "default status period" if status is None else f"status every {status} s"
                _out(
                    _realtime_line(f"1000 dense robots in {HOSTS} hosts, {every}, {long:.0f} s", rt)
                    + " (target 99 %, no overruns, 30 s)"
                )
                _out(_costs_line(rt))
                _out(_usage_line(rt, 20.0, 1 / 20.0))
    return 0
