"""What a single agent and an agent host share: getting the map, resolving robot specs,
checking observations, putting commands and statuses, holding liveliness tokens.

Hostile or broken observations are dropped: undecodable (`invalid`), non-finite
(`non_finite`), larger than an observation can be (`oversized`: never copied out of zenoh),
for another robot than their key (`wrong_robot`), with a magnitude no world produces
(`out_of_range`: beyond `OBS_LIMIT`, where guidance's products would overflow), or older than
the last one answered while the world did not restart (`stale`). The robot keeps its
last good state and last command, the drop is counted, logged on stderr and reported as an
`observation_rejected` Event, at most once a second per reason.

Runs: the world's token `alive/world/{run}` names its run, and so does its Map. A new run is
told by a token of another run id: only then may the tick go back (guidance reset, once). A
tick that goes back otherwise is a replayed or forged observation. An agent started for one
run (`--run ID`, as `pursuit up` starts them) steers only that run: it waits for a world of
that run and stops when the run ends; an agent started without one follows the runs of the
world it finds, saying when one ends and another starts.

One agent per robot: each robot's claim `alive/agent/{robot}/{holder}` names its process; the
world refuses a second claim with an `agent_refused` Event naming the holder, which then stops
steering that robot (a single agent exits with status 2).
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import NamedTuple

import numpy as np
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.codec import ENCODING, decode, encode
from pursuit_msgs.errors import ConfigError, DecodeError
from pursuit_msgs.models import Event, WorldMap
from pursuit_msgs.views import (
    HostObservationView,
    ObservationView,
    decode_host_observation,
    decode_observation,
)
from services.convert import (
    command_batches,
    command_json,
    command_payload,
    guidance_params,
    params_from_map,
    perception_from_observation,
    robot_info,
    spec_from_info,
    status_payload,
)
from services.guidance import Decision, GuidanceError, GuidanceParams, Perception, RobotSpec
from services.guidance.batch import CODE_AVOIDANCE, SIDE_NAME, BatchDecision, make_together
from services.guidance.engine import BATCH_FROM, CHOICES
from services.guidance.types import MODES
from services.runtime.closing import ClosedOnExit
from services.runtime.liveliness import process_ident, refused_holder
from services.runtime.mailbox import Received
from services.runtime.rate_limit import RateLimitedCounter
from services.runtime.signals import StopFlag
from services.runtime.zenoh_config import add_zenoh_arguments

MAP_RETRY = 0.5
"""wall s between map queries while no world answers"""
REPORT_INTERVAL = 1.0
"""wall s between reports of one kind of rejected observation"""
STATUS_PERIOD = 0.1
"""default sim s between AgentStatus messages of one robot"""
OBS_LIMIT = 1e6
"""largest magnitude of an observed coordinate (m), speed (m/s), turn rate (rad/s), angle (rad)
or radius (m); a stamp may be 1e3 times larger (s)"""


class UnusableDecisionError(GuidanceError):
    """Guidance produced a non-finite command from a finite observation."""

    def __init__(self, robot_id: str, decision: Decision) -> None:
        super().__init__(f"non-finite decision for {robot_id}: v={decision.v}, w={decision.w}")


def _observation_in_range(obs: ObservationView) -> bool:
    """Every magnitude within `OBS_LIMIT` (the view's floats are all finite, its radii and
    stamp >= 0). Chained comparisons, not a list of every value: a host checks each of its
    robots' observations every tick."""
    lim = OBS_LIMIT
    if obs.stamp > lim * 1e3:
        return False
    for b in (obs.robot, obs.goal, *obs.neighbors):
        p, t = b.pose, b.twist
        if not (
            -lim <= p.x <= lim
            and -lim <= p.y <= lim
            and -lim <= p.theta <= lim
            and -lim <= t.v <= lim
            and -lim <= t.w <= lim
            and b.radius <= lim
        ):
            return False
    return all(-lim <= o.x <= lim and -lim <= o.y <= lim and o.radius <= lim for o in obs.obstacles)


def _host_observation_in_range(message: HostObservationView) -> bool:
    """`_observation_in_range` of every Observation in `message`, over its columns at once
    (a sensed row's numbers are in the tables too)."""
    lim = OBS_LIMIT
    if message.stamp > lim * 1e3 or not -lim <= message.goal_speed <= lim:
        return False
    if not -lim <= message.goal_heading <= lim:
        return False
    b, o = message.bodies, message.obstacles
    columns = (b.x, b.y, b.theta, b.v, b.w, b.radius, message.goal_x, message.goal_y)
    for column in (*columns, o.x, o.y, o.radius):
        if column and not (-lim <= min(column) and max(column) <= lim):
            return False
    return True


class HostRow(NamedTuple):
    """Row `k` of a HostObservation: the Observation of robot `message.observed[k]`."""

    message: HostObservationView
    k: int

    @property
    def robot_id(self) -> str:
        return self.message.bodies.id[self.k]


def _decision_finite(d: Decision) -> bool:
    return all(math.isfinite(x) for x in (d.v, d.w, d.range, d.los, d.los_rate, d.theta_star))


def add_agent_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags `pursuit agent` and `pursuit agents` share: guidance engine, status period,
    run, quiet, zenoh."""
    parser.add_argument(
        "--guidance",
        choices=CHOICES,
        default="auto",
        help="scalar Pursuer per robot, or BatchPursuer rows (auto: batch when the world's run "
        f"has {BATCH_FROM} robots or more, as `pursuit sim` chooses)",
    )
    parser.add_argument(
        "--status-period",
        type=float,
        default=STATUS_PERIOD,
        metavar="S",
        help=f"sim s between AgentStatus messages, 0: every tick (default {STATUS_PERIOD}); "
        "a change of mode or detour side is sent at once",
    )
    parser.add_argument(
        "--run",
        metavar="ID",
        help="steer only the world run ID (wait for it, stop when it ends); default: follow "
        "the runs of the world found",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_zenoh_arguments(parser)


def run_option(value: str | None) -> str | None:
    """A `--run` value, checked."""
    return None if value is None else keys.check_chunk(value, "run id")


def scenario_option(path: Path | None) -> Path | None:
    """A `--scenario` file, read now: one that is not there or not a scenario is an error
    before any world is looked for."""
    if path is not None:
        from sim_world.scenario import load_scenario

        load_scenario(path)
    return path


def status_period(value: float) -> float:
    """A `--status-period` value, checked."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ConfigError(f"--status-period must be >= 0 s, not {value}")
    return value


class Rejections:
    """Counts dropped observations; logs progress lines and rate-limited reports."""

    def __init__(self, name: str, *, quiet: bool = False) -> None:
        self.name = name
        self.quiet = quiet
        self._counter = RateLimitedCounter(REPORT_INTERVAL)

    @property
    def counts(self) -> Counter[str]:
        """Rejections per reason."""
        return self._counter.totals

    def say(self, text: str) -> None:
        if not self.quiet:
            print(f"{self.name}: {text}", file=sys.stderr, flush=True)

    def count(self, reason: str, detail: str) -> str | None:
        """Count one rejection; the report line when one is due, else None (a later one
        reports it with its total)."""
        report = self._counter.count(None, reason, detail, time.monotonic())
        if report is None:
            return None
        line = f"observation rejected ({reason}, {report.total} so far): {report.detail}"
        self.say(line)
        return line

    def summary(self, overwritten: int = 0, ring_full: int = 0) -> str:
        """The exit line; `overwritten`: observations replaced by a newer one before use;
        `ring_full`: takes that found the ring of waiting observations full (older ones may
        have been dropped there, uncounted)."""
        counts = ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items())) or "none"
        line = f"{self.name}: observations rejected: {counts}; unread (newer came): {overwritten}"
        if ring_full:
            line += f"; ring full {ring_full} times (older ones may have been lost, uncounted)"
        return line


def fetch_map(
    session: zenoh.Session, world: str, stop: StopFlag, log: Rejections, run_id: str | None = None
) -> WorldMap | None:
    """Ask the world for its map until one answers (of run `run_id` when given; None if
    stopped first)."""
    key = keys.map_key(world)
    waited = False
    other_runs: set[str | None] = set()
    while not stop:
        for reply in session.get(key, timeout=1.0):
            sample = reply.ok
            if sample is None:
                continue
            try:
                world_map = decode(WorldMap, sample.payload.to_bytes())
            except DecodeError as exc:
                log.count("bad_map", str(exc))
                continue
            if run_id is None or world_map.run_id == run_id:
                return world_map
            if world_map.run_id not in other_runs:
                other_runs.add(world_map.run_id)
                log.say(
                    f"the world {world} that answers runs run {world_map.run_id or 'unnamed'}, "
                    f"not {run_id}: waiting for run {run_id}"
                )
        if not waited:
            which = f"world {world}" if run_id is None else f"run {run_id} of world {world}"
            log.say(f"waiting for the {which} to answer on {key}")
            waited = True
        stop.wait(MAP_RETRY)
    return None


def resolve_specs(
    world_map: WorldMap,
    robot_ids: Sequence[str],
    scenario_path: Path | None,
    *,
    law: str | None = None,
    alpha: float | None = None,
) -> tuple[list[RobotSpec], GuidanceParams]:
    """Specs of `robot_ids` (from the scenario file if given, else the map) and the guidance
    parameters; `law`/`alpha` override every robot's."""
    if scenario_path is not None:
        from sim_world.scenario import load_scenario

        scenario = load_scenario(scenario_path)
        infos = {r.id: robot_info(r) for r in scenario.robots}
        params = guidance_params(scenario)
        source = str(scenario_path)
    else:
        infos = {r.id: r for r in world_map.robots}
        params = params_from_map(world_map)
        source = f"the map of world {world_map.world!r}"
    missing = [rid for rid in robot_ids if rid not in infos]
    if missing:
        raise ConfigError(f"robot {', '.join(missing)} not in {source}")
    return [spec_from_info(infos[rid], law=law, alpha=alpha) for rid in robot_ids], params


class AgentIO(ClosedOnExit):
    """Publishers and tokens of the agents of `specs` (one, or a host's many)."""

    def __init__(
        self,
        session: zenoh.Session,
        world: str,
        specs: Sequence[RobotSpec],
        *,
        host: str | None,
        status_period: float = 0.0,
        holder: str | None = None,
        run_id: str | None = None,
        pinned: bool = False,
        wake: Callable[[], None] | None = None,
    ) -> None:
        """`holder`: this process's id in its claims (default `host`, else host-pid);
        `run_id`: the run of the map this agent took; `pinned`: steer only that run;
        `wake`: called (on a zenoh thread) when there is news for `housekeeping`, to wake a
        main loop that waits without a timeout."""
        self._wake = wake
        self.world = world
        self.holder = holder or host or process_ident("agent-")
        self.run_id = run_id
        self.pinned = pinned
        self.finished = False
        """the run this agent was started for is over, or every robot was refused"""
        self.refused: set[str] = set()
        self._news: list[str] = []
        self._new_run = False
        self._over: str | None = None
        """the run whose end was told"""
        self._refusals: list[tuple[str, str]] = []
        self.status_period = status_period
        """sim s between AgentStatus puts (0: every tick); a mode or detour change is put at
        once"""
        self._last_status: dict[str, tuple[float, str, str | None]] = {}
        self._status_phase = {
            spec.id: status_period * k / len(specs) for k, spec in enumerate(specs)
        }
        """sim s that the robot's first status counts as already past: a host's robots then
        put theirs spread over the period, not all on the same tick (a burst of full
        Decisions that would delay every process sharing the CPU)"""
        self._due: list[tuple[RobotSpec, int, float, Decision, Callable[[], Decision] | None]] = []
        """statuses due in this round, put by `send_statuses`"""
        self._stack = ExitStack()
        enter = self._stack.enter_context
        # Commands block rather than drop when the link's queue is full: a host answers a
        # burst of them, and a lost one would cost the lockstep world a re-send interval. Not
        # `express`: the round's puts then leave in a few batches, not one send each (zenoh
        # sends a batch at once when the link is free). A host puts its round's commands in
        # one CommandBatch on its host key (docs/INTERFACES.md §1): one put a round, not one
        # per robot.
        self.robots = frozenset(s.id for s in specs)
        cmd_keys = (
            {s.id: keys.cmd_key(world, s.id) for s in specs}
            if host is None
            else {"": keys.host_cmd_key(world, host)}
        )
        self._cmd = {
            rid: enter(
                session.declare_publisher(
                    key, encoding=ENCODING, congestion_control=zenoh.CongestionControl.BLOCK
                )
            )
            for rid, key in cmd_keys.items()
        }
        self._batched = host is not None
        self._round: list[tuple[str, bytes]] = []
        """(robot, command payload) answered since the last `send_commands`"""
        self._status = {
            s.id: enter(session.declare_publisher(keys.status_key(world, s.id), encoding=ENCODING))
            for s in specs
        }
        self._events = enter(session.declare_publisher(keys.events_key(world), encoding=ENCODING))
        self.last_tick: dict[str, int] = {}
        self.last_stamp: dict[str, float] = {}
        self.encode_s = 0.0
        """wall s spent encoding and putting commands and statuses (`answer`)"""
        self.encode_cpu_s = 0.0
        """the same, CPU s of the calling thread"""
        self.status_cpu_s = 0.0
        """CPU s of the calling thread making and putting statuses (part of `encode_cpu_s`)"""
        self._last_cmd: dict[str, bytes] = {}
        liveliness = session.liveliness()
        # Each new run's token is a new epoch: the tick may start again.
        self._world_epoch = 0
        self._epoch_lock = threading.Lock()
        self._epoch_of_answer: dict[str, int] = {}
        enter(
            liveliness.declare_subscriber(
                keys.all_world_tokens(world), self._on_world_token, history=True
            )
        )
        enter(
            session.declare_subscriber(
                keys.notices_key(world), self._on_event, allowed_origin=zenoh.Locality.REMOTE
            )
        )
        if host is not None:
            enter(liveliness.declare_token(keys.alive_key(world, "agents", host)))
        self._claims = {
            s.id: liveliness.declare_token(keys.agent_token_key(world, s.id, self.holder))
            for s in specs
        }

    def accept(self, sample: Received, log: Rejections) -> ObservationView | None:
        """The observation in `sample` (on a robot's obs key) if it is sound, else None
        (counted and reported)."""
        rid = keys.robot_id_of(sample.key)
        if rid in self.refused:
            return None  # another agent steers it
        if sample.oversized:
            self.reject(log, rid, "oversized", f"observation of {sample.oversized} bytes")
            return None
        try:
            obs = decode_observation(sample.payload)
        except DecodeError as exc:
            self.reject(log, rid, exc.category, exc.reason)
            return None
        if obs.robot.id != rid:
            self.reject(log, rid, "wrong_robot", f"observation of {obs.robot.id!r} on {sample.key}")
            return None
        return obs if self._sound(obs, log) else None

    def accept_host(self, sample: Received, log: Rejections) -> list[HostRow]:
        """The sound rows of the HostObservation in `sample` (on the host's obs key), each
        (the message, the row of an observed robot of this process). A message that does not
        decode (a body twice in it, say), or with a magnitude out of range, is dropped whole; a
        row of a robot not ours, or older than its last answer, is dropped alone (each counted
        and reported)."""
        if sample.oversized:
            self.reject(log, None, "oversized", f"host observation of {sample.oversized} bytes")
            return []
        try:
            message = decode_host_observation(sample.payload)
        except DecodeError as exc:
            self.reject(log, None, exc.category, exc.reason)
            return []
        if not _host_observation_in_range(message):
            self.reject(
                log, None, "out_of_range", f"a magnitude over {OBS_LIMIT:g} at {message.tick}"
            )
            return []
        # A body is once in its table (the model's check): no robot twice.
        return [
            HostRow(message, k)
            for k, rid in enumerate(message.observed)
            if rid not in self.refused  # else another agent steers it
            and self._current(rid, message.tick, log)
        ]

    def _sound(self, obs: ObservationView, log: Rejections) -> bool:
        """The checks after decoding: magnitudes in range, and `_current`."""
        rid = obs.robot.id
        if not _observation_in_range(obs):
            self.reject(log, rid, "out_of_range", f"a magnitude over {OBS_LIMIT:g} at {obs.tick}")
            return False
        return self._current(rid, obs.tick, log)

    def _current(self, rid: str, tick: int, log: Rejections) -> bool:
        """`rid` is one of this process's robots and `tick` not older than its last answer
        unless the world restarted (else counted and reported)."""
        if rid not in self.robots:
            self.reject(log, rid, "wrong_robot", f"observation of {rid!r}, not one of ours")
            return False
        last = self.last_tick.get(rid)
        if last is not None and tick < last and not self._world_restarted_since(rid):
            self.reject(log, rid, "stale", f"tick {tick} < {last}, world not restarted")
            return False
        return True

    def _on_world_token(self, sample: zenoh.Sample) -> None:
        token = keys.alive_parts(str(sample.key_expr))
        if token is None:
            return
        run = token.ident
        with self._epoch_lock:
            if sample.kind == zenoh.SampleKind.PUT:
                if self.run_id is None:
                    self.run_id = run
                elif run != self.run_id:
                    if self.pinned:
                        self._run_over(f"a new run {run} started")
                    else:
                        self._news.append(f"a new run {run} started")
                        self.run_id = run
                        self._world_epoch += 1
                        self._new_run = True
            elif run == self.run_id:
                self._run_over(f"the world of run {run} is gone")
        self._tell()

    def _on_event(self, sample: zenoh.Sample) -> None:
        try:
            event = decode(Event, sample.payload.to_bytes())
        except DecodeError:
            return  # the world reports what it cannot read; an agent only listens here
        with self._epoch_lock:
            if event.kind == "end":
                self._run_over(f"run {self.run_id or 'of the world'} ended: {event.detail}")
            elif (
                event.kind == "agent_refused"
                and event.robot_id in self._claims
                and refused_holder(event.detail) == self.holder
            ):
                self._refusals.append((event.robot_id, event.detail))
        self._tell()

    def _tell(self) -> None:
        """Wake the main loop when there is news for `housekeeping` (a zenoh thread)."""
        if self._wake is None:  # a loop that waits with a timeout (an agent host's)
            return
        with self._epoch_lock:
            news = bool(self._news or self._refusals or self.finished)
        if news:
            self._wake()

    def _run_over(self, what: str) -> None:
        """Note the end of the current run, once (the caller holds the lock)."""
        if self._over == self.run_id:
            return
        self._over = self.run_id
        if self.pinned:
            self._news.append(f"{what}; stopping: this agent was started for that run")
            self.finished = True
        else:
            self._news.append(f"{what}; waiting for the next run")

    def housekeeping(self, log: Rejections) -> None:
        """Say what happened to the runs; stop steering refused robots (main thread)."""
        with self._epoch_lock:
            news, self._news = self._news, []
            refusals, self._refusals = self._refusals, []
        for line in news:
            log.say(line)
        for robot, detail in refusals:
            if robot in self.refused:
                continue
            self.refused.add(robot)
            self._claims[robot].undeclare()
            log.say(f"the world refused {robot}: {detail.partition(' refused: ')[2]}")
        if self.refused and self.refused >= set(self._claims):
            self.finished = True

    def _world_restarted_since(self, robot_id: str) -> bool:
        """The world's token was declared again since `robot_id`'s last answer."""
        with self._epoch_lock:
            return self._world_epoch != self._epoch_of_answer.get(robot_id)

    def reject(self, log: Rejections, rid: str | None, reason: str, detail: str) -> None:
        """Count a dropped observation; report it when a report is due."""
        line = log.count(reason, detail)
        if line is None:
            return
        tick = self.last_tick.get(rid or "", 0)
        stamp = self.last_stamp.get(rid or "", 0.0)
        event = Event(
            tick=tick, stamp=stamp, kind="observation_rejected", robot_id=rid, detail=line
        )
        self._events.put(encode(event))

    def is_repeat(self, robot_id: str, tick: int) -> bool:
        """The world put this tick of `robot_id` again (it waits for our answer): answer it
        again."""
        return self.last_tick.get(robot_id) == tick and robot_id in self._last_cmd

    def repeat(self, robot_id: str) -> None:
        """Answer again with the last command (put by `send_commands`)."""
        self._round.append((robot_id, self._last_cmd[robot_id]))

    def restarted(self) -> bool:
        """A new run started since the last call (guidance must reset once)."""
        with self._epoch_lock:
            new, self._new_run = self._new_run, False
        return new

    @staticmethod
    def perception(obs: ObservationView) -> Perception:
        return perception_from_observation(obs)

    def answer(
        self,
        spec: RobotSpec,
        tick: int,
        stamp: float,
        decision: Decision,
        full: Callable[[], Decision] | None = None,
    ) -> None:
        """Note the command of `decision`, answering observation `tick` (sim time `stamp`),
        for `send_commands`; when its status is due
        (`status_period`, or a change of mode or detour side) note it for `send_statuses`,
        which makes it from `full()` if given (the same decision with its blocked sectors and
        point A, made only then); UnusableDecisionError if not finite."""
        if not _decision_finite(decision):
            raise UnusableDecisionError(spec.id, decision)
        t0, c0 = time.perf_counter(), time.thread_time()
        self._note(spec.id, tick, stamp, command_payload(spec.id, tick, stamp, decision))
        with self._epoch_lock:
            self._epoch_of_answer[spec.id] = self._world_epoch
        if self._status_due(spec.id, stamp, decision.mode, decision.detour):
            self._due.append((spec, tick, stamp, decision, full))
        self.encode_s += time.perf_counter() - t0
        self.encode_cpu_s += time.thread_time() - c0

    def answer_rows(
        self, answered: Sequence[tuple[RobotSpec, int, float, int]], out: BatchDecision
    ) -> None:
        """`answer` of each (spec, tick, stamp, i) with row i of one batch step's `out`: the
        rows' numbers checked and read at once, a row's `Decision` made only when its status
        is due (its full one, by `send_statuses`); UnusableDecisionError, and none of the rows
        answered, if any row is not finite."""
        t0, c0 = time.perf_counter(), time.thread_time()
        with self._epoch_lock:
            epoch = self._world_epoch  # the run these rows' observations came in
        rows = [row for *_, row in answered]
        columns = (out.v, out.w, out.range, out.los, out.los_rate, out.theta_star)
        numbers = np.stack([column[rows] for column in columns])
        finite = np.isfinite(numbers).all(axis=0)
        if not finite.all():
            bad = int(np.flatnonzero(~finite)[0])
            raise UnusableDecisionError(answered[bad][0].id, out.brief(rows[bad]))
        v, w = numbers[0].tolist(), numbers[1].tolist()
        modes, sides = out.mode_code[rows].tolist(), out.detour_code[rows].tolist()
        ids = [spec.id for spec, *_ in answered]
        for (spec, tick, stamp, i), rid, vi, wi, code, side in zip(
            answered, ids, v, w, modes, sides, strict=True
        ):
            self._note(rid, tick, stamp, command_json(rid, tick, stamp, vi, wi))
            mode = MODES[code]
            detour = SIDE_NAME[side] if code == CODE_AVOIDANCE else None
            if self._status_due(rid, stamp, mode, detour):
                self._due.append((spec, tick, stamp, out.brief(i), out.deferred(i)))
        with self._epoch_lock:
            self._epoch_of_answer.update(dict.fromkeys(ids, epoch))
        self.encode_s += time.perf_counter() - t0
        self.encode_cpu_s += time.thread_time() - c0

    def _note(self, rid: str, tick: int, stamp: float, payload: bytes) -> None:
        """The command `payload` answers `rid`'s observation `tick`: for `send_commands`,
        and to answer the same tick again (`repeat`)."""
        self._round.append((rid, payload))
        self._last_cmd[rid] = payload
        self.last_tick[rid] = tick
        self.last_stamp[rid] = stamp

    def _status_due(self, rid: str, stamp: float, mode: str, detour: str | None) -> bool:
        """`rid`'s status is due with this answer (a period since its last, or a change of
        mode or detour side); if so, it counts as sent now."""
        last = self._last_status.get(rid)
        if (
            last is not None
            and (mode, detour) == last[1:]
            and 0.0 <= stamp - last[0] < self.status_period - 1e-9
        ):
            return False
        phase = self._status_phase.get(rid, 0.0) if last is None else 0.0
        self._last_status[rid] = (stamp - phase, mode, detour)
        return True

    def send_commands(self) -> None:
        """Put the commands noted since the last call: a host's in one CommandBatch (a few
        when one would be over its byte limit), a single agent's on its robot's key."""
        if not self._round:
            return
        t0, c0 = time.perf_counter(), time.thread_time()
        answered, self._round = self._round, []
        if self._batched:
            publisher = self._cmd[""]
            for batch in command_batches([payload for _, payload in answered]):
                publisher.put(batch)
        else:
            for rid, payload in answered:
                self._cmd[rid].put(payload)
        self.encode_s += time.perf_counter() - t0
        self.encode_cpu_s += time.thread_time() - c0

    def send_statuses(self) -> None:
        """Put the statuses `answer` found due, after every command of the round: a status
        (a full decision: blocked sectors and point A) is for the record, and the world
        waits for the commands."""
        if not self._due:
            return
        t0, c0 = time.perf_counter(), time.thread_time()
        make_together(full for *_, full in self._due)  # a batch step's due rows in one call
        due, self._due = self._due, []
        for spec, tick, stamp, decision, full in due:
            whole = decision if full is None else full()
            self._status[spec.id].put(status_payload(spec, tick, stamp, whole))
        self.encode_s += time.perf_counter() - t0
        cpu = time.thread_time() - c0
        self.encode_cpu_s += cpu
        self.status_cpu_s += cpu

    def close(self) -> None:
        for robot, claim in self._claims.items():
            if robot not in self.refused:
                claim.undeclare()
        self._claims.clear()
        self._stack.close()
