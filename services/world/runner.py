"""The world server's loop: publish a tick, gather commands, step (docs/INTERFACES.md §2).

Lockstep: publish tick k, then wait until every robot with a live agent has a command for tick
k, or `command_timeout` wall seconds pass; a robot without one steps with v = w = 0. An agent
that let a wait time out is not waited for again until it is heard from and its probation is
over (services/world/responsiveness.py): a live but silent agent costs one timeout, not one a
tick. The
observations of robots still unanswered are put again every `RESEND_INTERVAL` s, so an agent
that subscribed a moment too late (or a dropped sample) does not cost the timeout. Noise is
drawn once per tick, the agents run the same guidance as `pursuit sim`, floats cross JSON
exactly: a seed gives the trajectories of `pursuit sim`.

Realtime: a wall-clock timer at `rate * time_scale` Hz; each wall tick steps the physics
`steps_per_tick = max(1, round(1 / (rate * dt)))` times with the newest commands, then
publishes. So `rate` is the control rate in simulated time (one observation and one command
every 1/rate sim seconds, whatever the time scale), and `time_scale` is how much faster than
the wall clock simulated time runs. A tick that starts late is not made up for: the timer
restarts from now (counted as an overrun), so the world never bursts to catch up.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from pursuit_msgs import keys
from pursuit_msgs.codec import encode
from pursuit_msgs.models import Event
from services.convert import TickPayloads, event_from, obstacle_json
from services.runtime.acl_log import DenialWatch
from services.runtime.interpreter import settle
from services.runtime.latency import latency_figures
from services.runtime.liveliness import (
    AGENT_ROLE,
    HOST_ROLE,
    AliveTracker,
    Change,
    refusal_detail,
)
from services.runtime.progress import RunProgress
from services.runtime.signals import StopFlag
from services.world.command_gate import CommandGate, Notice
from services.world.port import SUBSCRIBER_OVERLAP_S, WorldPort
from services.world.quarantine import PER_OBSERVATION, Quarantine
from services.world.responsiveness import Responsiveness
from sim_world.world import World, load_step_kernel

RESEND_INTERVAL = 0.1
"""wall s between re-puts of an unanswered observation (lockstep, and while waiting)"""
MAP_REPEAT = 2.0
"""wall s between re-puts of the map while waiting for agents"""
MAX_LATENCY_SAMPLES = 1_000_000
LATE_TICKS_KEPT = 20
"""real time: how many of the ticks whose commands were not all in time the summary names"""
WAIT_NOTE_INTERVAL = 3.0
"""wall s between two lines saying who the world still waits for"""
COST_PARTS = ("encode", "send", "intake", "physics")


@dataclass(frozen=True)
class RunOptions:
    mode: str = "lockstep"
    rate: float = 50.0
    """realtime control rate, Hz of simulated time"""
    time_scale: float = 1.0
    command_timeout: float = 0.5
    """wall s"""
    wait_agents: float | None = None
    """wall s to wait at start for every robot's agent (and the expected roles); None: until
    they come"""
    expect_roles: tuple[str, ...] = ()
    duration: float | None = None
    """wall s after the start after which the run ends (None: the scenario's end only)"""
    progress: bool = True
    flood_budget: float = PER_OBSERVATION
    """commands per observation put to a robot before it is quarantined; 0: never"""


@dataclass
class LinkStats:
    """What the loop saw of the network, added to the summary."""

    ticks_published: int = 0
    observation_puts: int = 0
    """puts of observations: one per robot of a single agent, one per agent host's batch"""
    startup_wait_s: float = 0.0
    """wall s spent waiting for the agents (and expected roles) before the first step"""
    resends: int = 0
    waits_timed_out: int = 0
    realtime_ticks: int = 0
    realtime_ticks_all_in_time: int = 0
    realtime_late_ticks: list[int] = field(default_factory=list)
    """the first `LATE_TICKS_KEPT` ticks whose commands were not all in time"""
    realtime_overruns: int = 0
    agents_joined: Counter[str] = field(default_factory=Counter)
    agents_lost: Counter[str] = field(default_factory=Counter)
    agents_lost_by_robot: Counter[str] = field(default_factory=Counter)
    """robot -> times its agent (its driving claim) went away"""
    resent_by_robot: Counter[str] = field(default_factory=Counter)
    """observations put again, per robot"""
    agents_refused: list[str] = field(default_factory=list)
    """`robot by holder` of every second claim on a robot the world refused"""
    wake_late: list[float] = field(default_factory=list)
    """realtime: wall s by which each wall tick started after its due time"""
    latencies: list[float] = field(default_factory=list)
    """wall s from putting a tick's observation to receiving the command that answers it"""
    costs: dict[str, float] = field(default_factory=lambda: dict.fromkeys(COST_PARTS, 0.0))
    """wall s the loop spent per part: encode (observations and state to JSON, sensing
    included), send (the puts), intake (checking the commands), physics (the steps)"""

    def add_latency(self, seconds: float) -> None:
        if len(self.latencies) < MAX_LATENCY_SAMPLES:
            self.latencies.append(seconds)


class WorldRunner:
    def __init__(
        self,
        world: World,
        link: WorldPort,
        gate: CommandGate,
        options: RunOptions,
        map_payload: bytes,
        *,
        denials: DenialWatch | None = None,
    ) -> None:
        self.world = world
        self.link = link
        self.gate = gate
        self.options = options
        self.alive = AliveTracker()
        self.stats = LinkStats()
        self.ids = list(world.robot_ids)
        self._index = {rid: i for i, rid in enumerate(self.ids)}
        self._routes: tuple[list[int], dict[str, list[int]]] | None = None
        """(robots put one by one, agent host -> its robots), None: to be worked out again"""
        self._hosts: set[str] = set()
        """the agent hosts the port was told of (`add_host`): those that drive robots"""
        self._host_of: list[str | None] = []
        """per robot, the agent host it is routed to (None: alone), as `_routes`"""
        self.responsive = Responsiveness(options.command_timeout)
        self.quarantine = Quarantine(self.ids, per_observation=options.flood_budget)
        self._next_judgement = 0.0 if options.flood_budget > 0 else float("inf")
        self._losses_noted = 0
        """the inbox's `losses` when its drops were last accounted for"""
        self._robot_of_key: dict[str | None, str | None] = {}
        """the robot of each cmd key the inbox counts (its known keys, and None for the rest)"""
        self.denials = denials
        """the router's access-control refusals, when it has access control"""
        self._map_payload = map_payload
        self._obstacle_json = obstacle_json(world)
        self._obs_tick = -1
        self._payloads: TickPayloads | None = None
        """the current tick's payloads (`publish_tick`)"""
        self._obs_wall = 0.0
        self._in_time: set[str] = set()
        """robots whose answer to the newest observation came within a period (realtime)"""
        self._ends_at = float("inf")
        self._bar: RunProgress | None = None
        """the progress bar while stepping on a terminal (else a line a second)"""
        self._next_progress = time.monotonic() + 1.0
        self._progress_tick = 0
        if options.mode == "realtime":
            self.steps_per_tick = max(1, round(1.0 / (options.rate * world.dt)))
            self.period = 1.0 / (options.rate * options.time_scale)
            self._oldest_ticks = math.ceil(options.command_timeout * options.time_scale / world.dt)
        else:
            self.steps_per_tick = 1
            self.period = 0.0
            self._oldest_ticks = 0

    # -- publication -------------------------------------------------------------------------

    def publish_tick(self) -> None:
        """Observations and state of the current tick, once per tick (`resend` repeats)."""
        world = self.world
        if self._obs_tick != world.tick:
            costs = self.stats.costs
            t0 = time.perf_counter()
            goals = world.observed_goals()  # draws the goal noise: once per tick
            payloads = self._payloads = TickPayloads(world, goals, self._obstacle_json)
            t1 = time.perf_counter()
            self._obs_tick = world.tick
            self._obs_wall = time.monotonic()
            encode_s = self._put_observations(range(len(self.ids)))
            # After the observations, made and put while the agents decide: the state is for
            # the record, not for the loop.
            t2 = time.perf_counter()
            state = payloads.state()
            t3 = time.perf_counter()
            self.link.put_state(state)
            t4 = time.perf_counter()
            costs["encode"] += (t1 - t0) + encode_s + (t3 - t2)
            costs["send"] += (t2 - t1) - encode_s + (t4 - t3)
            self.stats.ticks_published += 1

    def resend(self, indices: list[int]) -> None:
        self._put_observations(indices)
        for i in indices:
            self.stats.resent_by_robot[self.ids[i]] += 1
        self.stats.resends += len(indices)

    def _put_observations(self, indices: Iterable[int]) -> float:
        """Put the current observations of robots `indices`: one by one for a single agent's
        robot (or a robot without an agent), in one HostObservation (or a few, when one would
        be over its byte limit) per agent host for the host's robots; the wall s spent
        encoding them (each made on first use: a robot's own Observation only when one goes
        alone)."""
        alone, by_host = self.routes()
        wanted = set(indices)
        tick = self._payloads
        assert tick is not None, "publish_tick makes the tick's payloads first"
        t0 = time.perf_counter()
        payloads = tick.observations() if alone else []
        encode_s = time.perf_counter() - t0
        ids = self.ids
        put = self.link.put_obs
        puts = 0
        for i in alone:
            if i in wanted:
                put(ids[i], payloads[i])
                puts += 1
        for host, rows in by_host.items():
            picked = [i for i in rows if i in wanted]
            if not picked:
                continue
            t0 = time.perf_counter()
            batches = tick.host_observations(picked)
            encode_s += time.perf_counter() - t0
            for batch in batches:
                self.link.put_host_obs(host, batch)
                puts += 1
        self.stats.observation_puts += puts
        return encode_s

    def answers(self, waiting: list[int]) -> int:
        """How many puts answer the robots `waiting`: one per robot of a single agent, one per
        agent host (its CommandBatch)."""
        if not self.routes()[1]:
            return len(waiting)
        host_of = self._host_of
        return len({host_of[i] or i for i in waiting})

    def routes(self) -> tuple[list[int], dict[str, list[int]]]:
        """(robots whose observation goes alone, agent host -> the robots it drives): a robot
        goes in its host's batch when the holder of its driving claim is a live agent host."""
        if self._routes is None:
            hosts = self.alive.ids(HOST_ROLE)
            alone: list[int] = []
            by_host: dict[str, list[int]] = {}
            self._host_of = []
            for i, rid in enumerate(self.ids):
                holder = self.alive.driver(rid)
                if holder is not None and holder in hosts:
                    by_host.setdefault(holder, []).append(i)
                    self._host_of.append(holder)
                else:
                    alone.append(i)
                    self._host_of.append(None)
            self._routes = (alone, by_host)
            for host in set(by_host) - self._hosts:
                self.link.add_host(host)
            for host in self._hosts - set(by_host):
                self.link.drop_host(host)
            self._hosts = set(by_host)
        return self._routes

    def event(self, kind: str, robot_id: str | None = None, detail: str = "") -> None:
        message = Event(
            tick=self.world.tick,
            stamp=self.world.time,
            kind=kind,
            robot_id=robot_id,
            detail=detail,
        )
        self.link.put_event(encode(message), notice=kind in keys.NOTICE_KINDS)

    def notices(self, notices: list[Notice]) -> None:
        for notice in notices:
            self.event(notice.kind, notice.robot_id, notice.detail)

    # -- inputs ------------------------------------------------------------------------------

    def take_inputs(self, timeout: float, expected: int = 1) -> None:
        """Handle whatever arrived (waiting up to `timeout` s for `expected` commands when
        fewer did): liveliness changes, map queries, commands."""
        for sample in self.link.liveliness.drain():
            for change in self.alive.update(sample):
                self._on_alive(change)
        self.link.answer_queries()
        tick = self.world.tick
        oldest = tick if self.options.mode == "lockstep" else max(0, tick - self._oldest_ticks)
        samples = self.link.commands.drain(timeout, expected)
        t0 = time.perf_counter()
        now = time.monotonic()
        gate = self.gate
        for sample in samples:
            if keys.host_of(sample.key) is None:
                rid = keys.robot_id_of(sample.key)
                kept = gate.offer(sample, newest_tick=tick, oldest_tick=oldest) is None
                taken = [rid] if kept and rid is not None else []
            else:
                taken = gate.offer_batch(
                    sample, self.alive.driver, newest_tick=tick, oldest_tick=oldest
                )
            if not taken or self._obs_tick != tick:
                continue
            latency = sample.wall - self._obs_wall
            for rid in taken:
                if gate.last_tick(self._index[rid]) == tick:
                    self.stats.add_latency(latency)
                    if latency <= self.period:
                        self._in_time.add(rid)
        inbox = self.link.commands
        if inbox.losses != self._losses_noted:
            self._losses_noted = inbox.losses
            self.gate.note_inbox_drops(inbox.dropped, inbox.oversized, now)
        if now >= self._next_judgement:
            self._judge_floods(now)
        self.notices(self.gate.reports(now))
        if self.denials is not None:
            for line in self.denials.reports(now):
                self.event("access_denied", None, line)
        self.stats.costs["intake"] += time.perf_counter() - t0

    def _judge_floods(self, now: float) -> None:
        """Hold each robot's commands of the last window against its budget
        (services/world/quarantine.py): quarantine the flooders, probe and readmit."""
        quarantine = self.quarantine
        self._next_judgement = now + quarantine.window_s / 4
        probes = quarantine.probes_due(now)
        commands: Counter[str] = Counter()
        robot_of = self._robot_of_key
        for key, n in self.link.commands.arrived.items():
            if key not in robot_of:
                robot_of[key] = keys.robot_id_of(key) if key is not None else None
            rid = robot_of[key]
            if rid is not None:
                commands[rid] += n
        published = self.stats.ticks_published
        resent = self.stats.resent_by_robot
        observations = {rid: published + resent[rid] for rid in self.ids}
        verdicts, readmitted = quarantine.judge(commands, observations, now)
        for verdict in verdicts:
            self.gate.hold(verdict.robot_id)
            self.event("agent_quarantined", verdict.robot_id, verdict.detail())
            self._log(f"quarantined {verdict.robot_id}: {verdict.detail()}")
        for rid in probes:
            self.gate.release(rid)
        for rid in readmitted:
            self.event("agent_readmitted", rid, "within its budget again: its commands are taken")
        if verdicts or probes:
            self.gate.expect_reordering(time.monotonic() + SUBSCRIBER_OVERLAP_S)
            self.link.hear_commands_except(quarantine.quarantined)

    def _on_alive(self, change: Change) -> None:
        self._routes = None  # a claim or a host came or went
        robot = change.ident if change.role == AGENT_ROLE else None
        who = f"{change.role}/{change.ident}" + (f" ({change.holder})" if change.holder else "")
        if change.kind == "joined":
            self.stats.agents_joined[change.role] += 1
            self.event("agent_joined", robot, who)
            self.link.put_map(self._map_payload)
        elif change.kind == "lost":
            self.stats.agents_lost[change.role] += 1
            if robot is not None:
                self.stats.agents_lost_by_robot[robot] += 1
            self.event("agent_lost", robot, who)
        else:
            # The holder named in the detail stops steering the robot (services/agent/core.py).
            self.stats.agents_refused.append(f"{change.ident} by {change.holder}")
            self.event("agent_refused", robot, refusal_detail(change))
            self._log(f"refused a second agent for {change.ident}: {refusal_detail(change)}")

    def unanswered(self) -> list[int]:
        """Robots with a live agent that is not absent and no command for the current tick."""
        driven = self.alive.driven_robots()
        tick = self.world.tick
        waited_for = self.responsive.waited_for
        unheard = self.quarantine.quarantined
        return [
            i
            for i, rid in enumerate(self.ids)
            if rid in driven
            and waited_for(rid)
            and rid not in unheard
            and not self.gate.answered(i, tick)
        ]

    def timed_out(self, waiting: list[int]) -> None:
        """The robots `waiting` let this tick's wait time out: absent from now on."""
        now = time.monotonic()
        for rid in self.responsive.missed([self.ids[i] for i in waiting], now):
            self.event(
                "agent_unresponsive",
                rid,
                f"no answer to tick {self.world.tick} within {self.options.command_timeout} s:"
                f" not waited for until it answers again (absence {self.responsive.absences[rid]})",
            )

    def check_returning(self) -> None:
        absent = self.responsive.absent()
        if not absent:
            return
        index = {rid: i for i, rid in enumerate(self.ids)}
        heard = {rid: self.gate.heard[index[rid]] for rid in absent}
        for rid in self.responsive.returning(heard, time.monotonic()):
            self.event("agent_responsive", rid, "answers again: waited for from the next tick")

    # -- phases ------------------------------------------------------------------------------

    def wait_for_agents(self, stop: StopFlag) -> None:
        """Publish tick 0 (and the map) until every robot has an agent that answered it and
        every expected role is up, or `wait_agents` s pass."""
        opts = self.options
        self.link.put_map(self._map_payload)
        self.publish_tick()
        start = time.monotonic()
        deadline = start + (float("inf") if opts.wait_agents is None else opts.wait_agents)
        next_resend = start + RESEND_INTERVAL
        next_map = start + MAP_REPEAT
        next_note = start
        while not stop:
            self.take_inputs(0.02)
            now = time.monotonic()
            missing = sorted(set(self.ids) - self.alive.driven_robots())
            roles = [r for r in opts.expect_roles if not self.alive.has_role(r)]
            if not missing and not roles and not self.unanswered():
                break
            if now >= deadline:
                note = self._wait_note(missing, roles)
                self._log(f"waited {opts.wait_agents:g} s: starting with {note}")
                break
            if now >= next_resend:
                tick = self.world.tick
                self.resend([i for i in range(len(self.ids)) if not self.gate.answered(i, tick)])
                next_resend = now + RESEND_INTERVAL
            if now >= next_map:
                self.link.put_map(self._map_payload)
                next_map = now + MAP_REPEAT
            if now >= next_note:
                self._log(f"waiting: {self._wait_note(missing, roles)}")
                next_note = now + WAIT_NOTE_INTERVAL
        self.stats.startup_wait_s = round(time.monotonic() - start, 3)
        self.gate.start_clock(self.world.tick, time.monotonic(), self.alive.driven_robots())
        self.event("started", None, f"mode {opts.mode}; agents {len(self.alive.driven_robots())}")
        self.stats.latencies.clear()  # tick 0 was answered while agents were still starting
        if opts.duration is not None:
            self._ends_at = time.monotonic() + opts.duration

    def _wait_note(self, missing: list[str], roles: list[str]) -> str:
        """`3 of 20 agents up, missing d0, d1, ... (17); recorder: waiting`"""
        total = len(self.ids)
        text = f"{total - len(missing)} of {total} agents up"
        if missing:
            shown = ", ".join(missing[:8]) + (", ..." if len(missing) > 8 else "")
            text += f", missing {shown} ({len(missing)})"
        for role in self.options.expect_roles:
            text += f"; {role}: {'waiting' if role in roles else 'up'}"
        return text

    def run(self, stop: StopFlag) -> str:
        """Step until the scenario ends or `stop` is set; the reason it ended."""
        load_step_kernel(self.world.scenario)  # before the clock: the first step's 27 ms
        self.wait_for_agents(stop)
        settle()
        with RunProgress(self.world.max_time, desc="world", enabled=self.options.progress) as bar:
            self._bar = bar if bar.drawing else None
            try:
                if self.options.mode == "lockstep":
                    self._lockstep(stop)
                else:
                    self._realtime(stop)
            finally:
                self._bar = None
        self.notices(self.gate.reports(time.monotonic(), flush=True))
        if self.denials is not None:
            for line in self.denials.reports(time.monotonic(), flush=True):
                self.event("access_denied", None, line)
        if stop:
            return "interrupted"
        return self._end_reason()

    def _lockstep(self, stop: StopFlag) -> None:
        world = self.world
        timeout = self.options.command_timeout
        while not world.done and not stop and time.monotonic() < self._ends_at:
            self.publish_tick()
            start = time.monotonic()
            next_resend = start + RESEND_INTERVAL
            while True:
                waiting = self.unanswered()
                now = time.monotonic()
                if not waiting or stop:
                    break
                if now - start >= timeout:
                    self.stats.waits_timed_out += 1
                    self.timed_out(waiting)
                    break
                if now >= next_resend:
                    self.resend(waiting)
                    next_resend = now + RESEND_INTERVAL
                self.take_inputs(min(next_resend, start + timeout) - now, self.answers(waiting))
            v, w, notices = self.gate.velocities(time.monotonic(), require_tick=world.tick)
            self.notices(notices)
            self._step(v, w)
            self.check_returning()

    def _realtime(self, stop: StopFlag) -> None:
        world = self.world
        self.publish_tick()
        self._in_time = {r for i, r in enumerate(self.ids) if self.gate.answered(i, world.tick)}
        next_tick = time.monotonic() + self.period
        while not world.done and not stop and time.monotonic() < self._ends_at:
            now = time.monotonic()
            while now < next_tick and not stop:
                self.take_inputs(next_tick - now)
                now = time.monotonic()
            self.stats.wake_late.append(now - next_tick)
            self.stats.realtime_ticks += 1
            # In time: every driven robot answered within one period of the observation
            # being put (the agents' and the network's share, whatever the world's own
            # timer did).
            if self._in_time >= self.alive.driven_robots():
                self.stats.realtime_ticks_all_in_time += 1
            elif len(self.stats.realtime_late_ticks) < LATE_TICKS_KEPT:
                self.stats.realtime_late_ticks.append(world.tick)
            v, w, notices = self.gate.velocities(now)
            self.notices(notices)
            for _ in range(self.steps_per_tick):
                self._step(v, w)
                if world.done:
                    break
            self.publish_tick()
            self._in_time = set()
            next_tick += self.period
            if time.monotonic() > next_tick + self.period:
                self.stats.realtime_overruns += 1
                next_tick = time.monotonic() + self.period

    def _step(self, v: Any, w: Any) -> None:
        world = self.world
        t0 = time.perf_counter()
        events = world.step(v, w)
        self.stats.costs["physics"] += time.perf_counter() - t0
        for event in events:
            message = event_from(event, world.tick, world.time)
            if message is not None and message.kind != "end":  # the runner sends the end
                self.link.put_event(encode(message))
        self._show_progress()

    # -- reporting ---------------------------------------------------------------------------

    def _end_reason(self) -> str:
        world = self.world
        if not world.done:
            return f"duration of {self.options.duration} s over at t = {world.time:.2f} s"
        return f"{world.end_reason} (t = {world.time:.2f} s)"

    def _show_progress(self) -> None:
        now = time.monotonic()
        if not self.options.progress or now < self._next_progress:
            return
        world = self.world
        if self._bar is not None:  # on a terminal: the bar, redrawn a few times a second
            self._bar.update(world.time, world.tick)
            self._next_progress = now + 0.2
            return
        rate = world.tick - self._progress_tick
        self._progress_tick = world.tick
        self._next_progress = now + 1.0
        self._log(
            f"t = {world.time:8.2f} s  tick {world.tick:7d} ({rate} ticks/s)  "
            f"agents {len(self.alive.driven_robots())}/{len(self.ids)}  "
            f"stopped {len(self.gate.stopped())}  captured {len(world.captured_by)}"
        )

    def _log(self, text: str) -> None:
        if not self.options.progress:
            return
        if self._bar is not None:
            self._bar.write(f"pursuit world: {text}")
        else:
            print(f"pursuit world: {text}", file=sys.stderr, flush=True)

    def costs_per_robot_tick(self) -> dict[str, float]:
        """The loop's wall time per part (`LinkStats.costs`), in us per robot per tick
        published (physics: per robot per physics step)."""
        s = self.stats
        robots = max(1, len(self.ids))
        out = {}
        for part in COST_PARTS:
            ticks = self.world.tick if part == "physics" else s.ticks_published
            out[part] = round(1e6 * s.costs[part] / (robots * max(1, ticks)), 3)
        return out

    def network_summary(self) -> dict[str, Any]:
        s = self.stats
        out: dict[str, Any] = {
            "mode": self.options.mode,
            "ticks_published": s.ticks_published,
            "observation_puts": s.observation_puts,
            "startup_wait_s": s.startup_wait_s,
            "commands_accepted": self.gate.accepted,
            "commands_by_robot": dict(zip(self.ids, self.gate.accepted_by_robot, strict=True)),
            "commands_rejected": dict(self.gate.rejected),
            "commands_rejected_by_robot": self.gate.rejected_by_robot(),
            "commands_duplicate": self.gate.duplicates,
            "observation_resends": s.resends,
            "lockstep_waits_timed_out": s.waits_timed_out,
            "agents_unresponsive": dict(self.responsive.absences),
            "agents_quarantined": dict(self.quarantine.times),
            "access_denied": {} if self.denials is None else self.denials.by_kind(),
            "agents_joined": dict(s.agents_joined),
            "agents_lost": dict(s.agents_lost),
            "agents_lost_by_robot": dict(sorted(s.agents_lost_by_robot.items())),
            "agents_refused": list(s.agents_refused),
            "loop_latency_ms": latency_figures(s.latencies),
            "cost_us_per_robot_tick": self.costs_per_robot_tick(),
        }
        if self.options.mode == "realtime":
            out.update(
                rate_hz=self.options.rate,
                time_scale=self.options.time_scale,
                steps_per_tick=self.steps_per_tick,
                realtime_ticks=s.realtime_ticks,
                realtime_ticks_all_in_time=s.realtime_ticks_all_in_time,
                realtime_late_ticks=list(s.realtime_late_ticks),
                realtime_overruns=s.realtime_overruns,
                realtime_wake_late_ms=latency_figures(s.wake_late),
            )
        return out
