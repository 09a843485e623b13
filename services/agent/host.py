"""`pursuit agents --robots ID,ID... | --all`: an agent host, many pursuers in one process.

One session, one subscription: the host's HostObservations on `host/{host}/obs`, in which
the world puts the observations of every robot the host drives as tables, one put a tick (a
few when one would be over its byte limit); the host answers a round with one CommandBatch on
`host/{host}/cmd` (docs/INTERFACES.md §1). Observations that arrive together are decided
together: when a round's batches do not cover every robot, the host waits a moment
(`GATHER_S`) after the first one for the others (the newest of each robot is kept).

The engine is chosen as `pursuit sim` chooses it, from the run's robot count
(`services/guidance/engine.py`), never from the host's share: below
`BATCH_FROM` robots each has its scalar `Pursuer`, from it on one `BatchPursuer` (numpy over
the host's robots) steps once per tick number present, each robot seeing the union of what
the host's robots sense (obstacles and neighbours): guidance's active-region filter keeps each
one to its own sensing range, and a row's floats do not depend on the rows beside it, so a
lockstep run is the headless one whichever robots share a process.

It holds `alive/agents/{host}` and one `alive/agent/{ID}` per robot it drives. With
`--summary FILE` it writes, when it stops, what its loop cost per robot (decode, guidance,
encode and put, in us) and its CPU time.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import zenoh

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from pursuit_msgs.views import HostObservationView, ObservationView, observations_in
from services.agent.core import (
    AgentIO,
    HostRow,
    Rejections,
    add_agent_arguments,
    fetch_map,
    resolve_specs,
    run_option,
    scenario_option,
    status_period,
)
from services.convert import goal_velocity_of, velocity_vectors
from services.guidance import (
    BatchPursuer,
    Decision,
    GuidanceError,
    GuidanceParams,
    Perception,
    Pursuer,
    RobotSpec,
)
from services.guidance.batch import BatchDecision, load_kernel
from services.guidance.engine import uses_batch
from services.runtime.interpreter import settle
from services.runtime.liveliness import process_ident
from services.runtime.mailbox import LatestByKey, Received, received
from services.runtime.output_file import check_writable
from services.runtime.signals import exit_status, stop_on_signals
from services.runtime.zenoh_config import ZenohOptions, build_config, open_session
from services.runtime.zenoh_config import options_from_args as zenoh_options

GATHER_S = 0.002
"""wall s to wait after the first observation of a round for the other robots' ones"""


def configure(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--robots", help="comma-separated robot ids")
    which.add_argument("--all", action="store_true", help="every robot of the world")
    parser.add_argument("--world", default=keys.DEFAULT_WORLD, help="world name in the keys")
    parser.add_argument("--scenario", type=Path, help="take the robots' specs from this file")
    parser.add_argument("--id", help="host id in its liveliness key (default: host-pid)")
    parser.add_argument(
        "--summary",
        type=Path,
        metavar="FILE",
        help="on exit, write the loop's costs per robot (us) and the CPU time here (JSON)",
    )
    add_agent_arguments(parser)


@dataclass(frozen=True)
class HostOptions:
    """`pursuit agents`, its flags checked."""

    world: str
    robots: tuple[str, ...] | None
    """None: every robot of the world's map"""
    host: str
    scenario: Path | None
    guidance: str
    """'auto' | 'scalar' | 'batch' (`uses_batch` of the run's robot count)"""
    status_period: float
    """sim s"""
    quiet: bool
    summary: Path | None
    zenoh: ZenohOptions
    run: str | None = None
    """steer only this world run (None: follow the runs of the world found)"""


def options_from(args: argparse.Namespace) -> HostOptions:
    return HostOptions(
        world=keys.check_chunk(args.world, "world name"),
        robots=None if args.all else tuple(_robot_ids(args.robots)),
        host=keys.check_chunk(args.id, "host id") if args.id else process_ident("agents-"),
        scenario=scenario_option(args.scenario),
        guidance=args.guidance,
        status_period=status_period(args.status_period),
        quiet=args.quiet,
        summary=args.summary,
        zenoh=zenoh_options(args, mode="client"),
        run=run_option(args.run),
    )


def _robot_ids(text: str) -> list[str]:
    ids = [keys.check_chunk(r.strip(), "robot id") for r in text.split(",") if r.strip()]
    if not ids or len(set(ids)) != len(ids):
        raise ConfigError(f"--robots {text!r}: give distinct robot ids, comma-separated")
    return ids


class Answers(Protocol):
    """What the decider needs of the host's I/O (an `AgentIO`)."""

    def restarted(self) -> bool: ...

    def perception(self, obs: ObservationView) -> Perception: ...

    def answer(
        self,
        spec: RobotSpec,
        tick: int,
        stamp: float,
        decision: Decision,
        full: Callable[[], Decision] | None = None,
    ) -> None: ...

    def answer_rows(
        self, answered: Sequence[tuple[RobotSpec, int, float, int]], out: BatchDecision
    ) -> None: ...


class HostDecider:
    """Turns a round of observations into guidance steps: one scalar `Pursuer` per robot, or
    (`batch`, `uses_batch` of the run) one `BatchPursuer` call per tick number present in the
    round."""

    def __init__(self, specs: list[RobotSpec], params: GuidanceParams, *, batch: bool) -> None:
        self.specs = specs
        self.index = {s.id: i for i, s in enumerate(specs)}
        self.scalar = [] if batch else [Pursuer(s, params) for s in specs]
        self.batch = BatchPursuer(specs, params) if batch else None
        if batch:
            # the compiled kernel loaded (or compiled) now, before the robots are answered,
            # not inside the first tick's answer (~0.5 s from numba's cache)
            load_kernel()
        n = len(specs)
        self.poses = np.zeros((n, 3))
        self.goals = np.zeros((n, 2))
        self.goal_velocity = np.zeros((n, 2))
        self.speed = np.zeros(n)  # m/s, as each robot was last observed
        self.radii = np.array([s.radius for s in specs], dtype=float)

    def decide(self, observations: list[ObservationView], io: Answers, log: Rejections) -> None:
        self._reset_if_restarted(io, log)
        if self.batch is None:
            for obs in observations:
                i = self.index[obs.robot.id]
                step = self.scalar[i].step(io.perception(obs))
                io.answer(self.specs[i], obs.tick, obs.stamp, step)
            return
        by_tick: dict[int, list[ObservationView]] = defaultdict(list)
        for obs in observations:
            by_tick[obs.tick].append(obs)
        for tick in sorted(by_tick):
            self._batch_step(self.batch, by_tick[tick], io)

    def _reset_if_restarted(self, io: Answers, log: Rejections) -> None:
        if io.restarted():
            log.say("a new run: guidance reset")
            for pursuer in self.scalar:
                pursuer.reset()
            if self.batch is not None:
                self.batch.reset()

    def decide_rows(self, rows: list[HostRow], io: Answers, log: Rejections) -> None:
        """`decide` of the Observations in `rows` (of HostObservations), the batch engine
        reading the messages' columns straight into its arrays."""
        if self.batch is None:
            expanded: dict[int, list[ObservationView]] = {}
            for row in rows:
                key = id(row.message)
                if key not in expanded:
                    expanded[key] = observations_in(row.message)
            self.decide([expanded[id(r.message)][r.k] for r in rows], io, log)
            return
        self._reset_if_restarted(io, log)
        by_tick: dict[int, list[HostRow]] = defaultdict(list)
        for row in rows:
            by_tick[row.message.tick].append(row)
        for tick in sorted(by_tick):
            self._table_step(self.batch, by_tick[tick], io)

    def _table_step(self, batch: BatchPursuer, group: list[HostRow], io: Answers) -> None:
        # As `_batch_step`, from each message's columns: the round's robots, then the other
        # robots they sense (the host's robots outside the round at this tick's pose), then
        # the obstacles they sense.
        n = len(self.specs)
        active = np.zeros(n, dtype=bool)
        by_message: dict[int, tuple[HostObservationView, list[int]]] = {}
        for row in group:
            by_message.setdefault(id(row.message), (row.message, []))[1].append(row.k)
        in_group = {row.robot_id for row in group}
        neighbours: list[npt.NDArray[np.float64]] = []  # (J, 5): x, y, radius, speed, heading
        circles: list[npt.NDArray[np.float64]] = []
        seen: set[str] = set()
        seen_circles: set[str] = set()
        several = len(by_message) > 1
        for message, ks in by_message.values():
            t = message.bodies
            table = np.array([t.x, t.y, t.theta, t.v, t.radius], dtype=np.float64)
            mine = np.array(ks, dtype=np.intp)
            i = [self.index[t.id[k]] for k in ks]
            active[i] = True
            self.poses[i] = table[:3, mine].T
            self.goals[i, 0] = np.take(message.goal_x, mine)
            self.goals[i, 1] = np.take(message.goal_y, mine)
            speed, heading = message.goal_speed, message.goal_heading
            self.goal_velocity[i] = (speed * math.cos(heading), speed * math.sin(heading))
            self.speed[i] = table[3, mine]
            sensed = [j for j in _rows_in(message.sensed_robots, ks) if t.id[j] not in in_group]
            sensed_o = _rows_in(message.sensed_obstacles, ks)
            if several:  # each body and obstacle once, however many messages carry it
                sensed = _first_seen(sensed, t.id, seen)
                sensed_o = _first_seen(sensed_o, message.obstacles.id, seen_circles)
            neighbours.append(table[[0, 1, 4, 3, 2]][:, sensed].T)  # x, y, radius, speed, heading
            o = message.obstacles
            circles.append(
                np.array([o.x, o.y, o.radius], dtype=np.float64).reshape(3, -1)[:, sensed_o].T
            )
        out = self._step(
            batch, group[0].message.stamp, active, np.vstack(neighbours), np.vstack(circles)
        )
        self._answer(
            out, [(row.robot_id, row.message.tick, row.message.stamp) for row in group], io
        )

    def _batch_step(self, batch: BatchPursuer, group: list[ObservationView], io: Answers) -> None:
        # The rows' numbers straight from the observations, the floats
        # `perception_from_observation` gives (tested against the headless run), without a
        # Perception and its arrays per robot.
        n = len(self.specs)
        active = np.zeros(n, dtype=bool)
        obstacles: dict[str, tuple[float, float, float]] = {}
        neighbours: dict[str, tuple[float, float, float]] = {}
        motion: list[tuple[float, float]] = []  # the neighbours' (speed m/s, heading rad)
        in_group = {obs.robot.id for obs in group}
        for obs in group:
            i = self.index[obs.robot.id]
            active[i] = True
            robot = obs.robot
            self.poses[i] = (robot.pose.x, robot.pose.y, robot.pose.theta)
            self.goals[i] = (obs.goal.pose.x, obs.goal.pose.y)
            self.goal_velocity[i] = goal_velocity_of(obs)
            self.speed[i] = robot.twist.v
            for b in obs.neighbors:
                # The host's robots outside this round (their observation of this tick not in
                # yet) count as the neighbours the observation lists: at this tick's pose.
                if b.id not in in_group and b.id not in neighbours:
                    neighbours[b.id] = (b.pose.x, b.pose.y, b.radius)
                    motion.append((b.twist.v, b.pose.theta))
            for o in obs.obstacles:
                obstacles.setdefault(o.id, (o.x, o.y, o.radius))
        sensed = np.column_stack(
            [
                np.array(list(neighbours.values()), dtype=float).reshape(-1, 3),
                np.array(motion, dtype=float).reshape(-1, 2),
            ]
        )
        circles = np.array(list(obstacles.values()), dtype=float).reshape(-1, 3)
        out = self._step(batch, group[0].stamp, active, sensed, circles)
        self._answer(out, [(obs.robot.id, obs.tick, obs.stamp) for obs in group], io)

    def _step(
        self,
        batch: BatchPursuer,
        stamp: float,
        active: npt.NDArray[np.bool_],
        sensed: npt.NDArray[np.float64],
        circles: npt.NDArray[np.float64],
    ) -> BatchDecision:
        """One batch step of the `active` rows (their poses, goals and speeds set), the
        others being the round's robots, then the `sensed` bodies (J, 5: x, y, radius m,
        speed m/s, heading rad); `circles` (K, 3) the obstacles."""
        n = len(self.specs)
        rows = np.flatnonzero(active)
        self_index = np.full(n, -1)
        self_index[rows] = np.arange(len(rows))
        own = np.column_stack([self.poses[rows, :2], self.radii[rows]])
        others = np.vstack([own, sensed[:, :3]])
        velocity = np.vstack(
            [
                velocity_vectors(self.speed[rows], self.poses[rows, 2]),
                velocity_vectors(sensed[:, 3], sensed[:, 4]),
            ]
        )
        return batch.step(
            stamp,
            self.poses,
            self.goals,
            circles,
            others,
            self_index,
            goal_velocity=self.goal_velocity,
            active=active,
            other_velocity=velocity,
        )

    def _answer(
        self, out: BatchDecision, answered: list[tuple[str, int, float]], io: Answers
    ) -> None:
        """Answer each (robot, tick, stamp) with its row of `out`."""
        rows = []
        for rid, tick, stamp in answered:
            i = self.index[rid]
            rows.append((self.specs[i], tick, stamp, i))
        io.answer_rows(rows, out)


def _rows_in(lists: list[list[int]], ks: list[int]) -> list[int]:
    """The rows listed in `lists[k]` for any k of `ks`, ascending, each once."""
    return sorted(set(chain.from_iterable(lists[k] for k in ks)))


def _first_seen(rows: list[int], ids: list[str], seen: set[str]) -> list[int]:
    """The rows whose id is not in `seen` yet (and, of two with one id, the first); `seen`
    gains their ids."""
    out = []
    for j in rows:
        if ids[j] not in seen:
            seen.add(ids[j])
            out.append(j)
    return out


def run(args: argparse.Namespace) -> int:
    return serve(options_from(args))


def serve(options: HostOptions) -> int:
    """Steer the robots of `options` until stopped; the exit status."""
    if options.summary is not None:
        check_writable(options.summary)  # now, not when the host stops
    log = Rejections(f"pursuit agents {options.host}", quiet=options.quiet)
    slots: LatestByKey[Received] = LatestByKey()
    world = options.world
    with stop_on_signals() as stop, open_session(build_config(options.zenoh)) as session:
        world_map = fetch_map(session, world, stop, log, run_id=options.run)
        if world_map is None:
            return exit_status(stop)
        ids = list(options.robots or [r.id for r in world_map.robots])
        specs, params = resolve_specs(world_map, ids, options.scenario)
        batch = uses_batch(options.guidance, len(world_map.robots))
        decider = HostDecider(specs, params, batch=batch)
        costs = HostCosts(len(specs), "batch" if batch else "scalar")
        with AgentHostIO(
            session,
            world,
            specs,
            options.host,
            slots,
            options.status_period,
            world_map.run_id,
            options.run is not None,
        ) as io:
            log.say(
                f"steering {len(specs)} robots ({'batch' if batch else 'scalar'} guidance) in "
                f"run {world_map.run_id or 'unnamed'}"
            )
            settle()
            costs.start()
            n = len(specs)
            while not stop:
                io.housekeeping(log)
                if io.finished:
                    break
                if not slots.wait_any(0.2):
                    continue
                t0, c0 = time.perf_counter(), time.thread_time()
                round_, waited = gather(slots, io, log, n)
                fresh = []
                for rid, row in round_.items():
                    if io.is_repeat(rid, row.message.tick):
                        io.repeat(rid)
                    else:
                        fresh.append(row)
                if fresh and io.restarted():
                    # The new run may be another scenario: its map says what to steer.
                    new_map = fetch_map(session, world, stop, log, run_id=io.run_id)
                    if new_map is None:
                        break
                    try:
                        specs, params = resolve_specs(new_map, ids, options.scenario)
                    except ConfigError as exc:
                        log.say(f"run {io.run_id}: {exc}; stopping")
                        break
                    batch = uses_batch(options.guidance, len(new_map.robots))
                    decider = HostDecider(specs, params, batch=batch)
                    log.say(f"guidance reset for run {io.run_id}: specs from its map")
                t1, c1 = time.perf_counter(), time.thread_time()
                encoded, encoded_cpu, statuses_cpu = io.encode_s, io.encode_cpu_s, io.status_cpu_s
                if fresh:
                    try:
                        decider.decide_rows(fresh, io, log)
                    except GuidanceError as exc:  # finite but unusable: drop the round
                        io.reject(log, None, "unusable", str(exc))
                    io.send_commands()  # the round's answers, repeats included, in one put
                    try:
                        io.send_statuses()  # after every command of the round
                    except GuidanceError as exc:
                        io.reject(log, None, "unusable", str(exc))
                else:
                    io.send_commands()
                decided = time.perf_counter() - t1
                costs.add(len(fresh), t1 - t0 - waited, decided, io.encode_s - encoded)
                costs.add_cpu(
                    c1 - c0,
                    time.thread_time() - c1,
                    io.encode_cpu_s - encoded_cpu,
                    io.status_cpu_s - statuses_cpu,
                )
            refused = bool(io.refused) and io.refused >= set(ids)
    log.say("stopped")
    if log.counts or not options.quiet:
        print(log.summary(slots.overwritten), file=sys.stderr)
    if options.summary is not None:
        options.summary.write_text(json.dumps(costs.summary(), indent=2) + "\n")
    return 2 if refused else exit_status(stop)


def gather(
    slots: LatestByKey[Received], io: AgentHostIO, log: Rejections, robots: int
) -> tuple[dict[str, HostRow], float]:
    """One round: the sound rows of the HostObservations in `slots`, the newest of each robot
    (the later message's), waiting up to `GATHER_S` after the first message for the ones that
    bring the rest of the `robots` robots; and the wall s spent waiting."""
    deadline = time.monotonic() + GATHER_S
    round_: dict[str, HostRow] = {}
    waited = 0.0
    while True:
        for sample in slots.take_all(0.0).values():  # in arrival order
            for row in io.accept_host(sample, log):
                rid = row.robot_id
                round_.pop(rid, None)
                round_[rid] = row
        left = deadline - time.monotonic()
        if len(round_) >= robots or left <= 0:
            return round_, waited
        t0 = time.monotonic()
        more = slots.wait_any(left)
        waited += time.monotonic() - t0
        if not more:
            return round_, waited


class HostCosts:
    """Wall time of the host's loop per part, the CPU time of its thread per part, and the
    process's CPU time, from `start()` on."""

    def __init__(self, robots: int, engine: str) -> None:
        self.robots = robots
        self.engine = engine
        """'scalar' | 'batch' (the run's engine at the start)"""
        self.decisions = 0
        self.decode_s = 0.0
        self.guidance_s = 0.0
        self.encode_s = 0.0
        self.cpu = dict.fromkeys(("decode", "guidance", "encode", "statuses"), 0.0)
        """CPU s of the loop's thread per part ('statuses' is part of 'encode')"""
        self._cpu0 = self._wall0 = 0.0

    def start(self) -> None:
        self._cpu0 = time.process_time()
        self._wall0 = time.monotonic()

    def add(self, decided: int, decode_s: float, decide_s: float, encode_s: float) -> None:
        """One round: `decided` robots answered; `decide_s` includes `encode_s`."""
        self.decisions += decided
        self.decode_s += decode_s
        self.guidance_s += decide_s - encode_s
        self.encode_s += encode_s

    def add_cpu(self, decode_s: float, decide_s: float, encode_s: float, status_s: float) -> None:
        """One round's CPU s of the loop's thread: `decide_s` includes `encode_s`, which
        includes `status_s`."""
        cpu = self.cpu
        cpu["decode"] += decode_s
        cpu["guidance"] += decide_s - encode_s
        cpu["encode"] += encode_s
        cpu["statuses"] += status_s

    def summary(self) -> dict[str, Any]:
        per = 1e6 / max(1, self.decisions)
        return {
            "robots": self.robots,
            "engine": self.engine,
            "decisions": self.decisions,
            "cost_us_per_robot": {
                "decode": round(self.decode_s * per, 3),
                "guidance": round(self.guidance_s * per, 3),
                "encode": round(self.encode_s * per, 3),
            },
            "cpu_us_per_robot": {k: round(v * per, 3) for k, v in self.cpu.items()},
            "cpu_s": round(time.process_time() - self._cpu0, 3),
            "wall_s": round(time.monotonic() - self._wall0, 3),
        }


BATCH_RING = 64
"""HostObservations held for the host's loop: a ring (the oldest is overwritten, counted)"""


def _into(slots: LatestByKey[Received]) -> Callable[[zenoh.Sample], None]:
    """The callback of the batch subscription: every batch in a slot of its own (several may
    make one tick), numbered in arrival order."""
    count = itertools.count()

    def push(sample: zenoh.Sample) -> None:
        slots.push(f"{next(count) % BATCH_RING:02d}", received(sample))

    return push


class AgentHostIO(AgentIO):
    """AgentIO plus the subscription to the host's HostObservations, declared before the
    tokens."""

    def __init__(
        self,
        session: zenoh.Session,
        world: str,
        specs: list[RobotSpec],
        host: str,
        slots: LatestByKey[Received],
        status_period: float,
        run_id: str | None = None,
        pinned: bool = False,
    ) -> None:
        self._subs = [session.declare_subscriber(keys.host_obs_key(world, host), _into(slots))]
        super().__init__(
            session,
            world,
            specs,
            host=host,
            status_period=status_period,
            run_id=run_id,
            pinned=pinned,
        )

    def close(self) -> None:
        super().close()
        for sub in self._subs:
            sub.undeclare()
