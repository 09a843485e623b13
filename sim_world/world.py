"""The physics world: robots, goal and obstacles of one scenario, stepped with a fixed dt.

Units: metres, seconds (sim time), radians wrapped to (−π, π], m/s, rad/s.

Kinematics. Each robot is a unicycle moved by the exact solution over one step with (v, w)
held constant (a circle arc): x += v/w (sin(θ + w dt) − sin θ), y −= v/w (cos(θ + w dt) −
cos θ), θ += w dt, computed in the equivalent chord form x += v dt sinc(w dt / 2) cos(θ + w dt /
2) (same for y with sin), which is exact and needs no special case for w → 0. Commands are
saturated per robot: v to [0, speed], w to [−max_turn_rate, max_turn_rate]. A captured robot
stays stopped (v = w = 0). Non-finite commands raise `CommandError`: callers filter input
first, and nothing non-finite reaches pymunk.

Robots are obstacles to each other (sensed and collided with) unless the scenario sets
`independent_robots`. The workspace bounds confine the goal (and swarm placement), not the
robots: there are no walls to collide with.

Physics. Robots are kinematic pymunk bodies with sensor circles; obstacles are static pymunk
shapes of their real shape (circle or convex polygon). Sensors report contacts without any
collision response, so pymunk detects collisions and never alters the exact kinematics: the
world computes the poses and places the bodies (in bulk through `pymunk.batch`). A collision
is a contact that begins (robot-obstacle, or robot-robot, counted for both robots); bodies
that already overlap when the world is built are in contact without a collision being counted.
The pymunk step is skipped on ticks where nothing can touch: no contact exists, every robot
is farther than its radius + `CLEAR_MARGIN` from the nearest obstacle surface (and, with
several robots, moved less than its distance to it, so it cannot have jumped inside a
polygon) and from every other robot (`robot_pairs.RobotPairs`). pymunk would report nothing
on such a tick, so the collisions are the same as with a step on every tick (tested). Worlds
of several robots do their per-tick arithmetic in one compiled pass (`step_kernel`, numba),
with the same floats as array code would give.

Guidance sees each obstacle as its enclosing circle (`obstacle_circles()`); statistics use the
real shape. Randomness (goal maneuver, sensing noise) comes from one seed, so a run is
deterministic for a given seed.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
import pymunk
import pymunk.batch

from pursuit_msgs.errors import PursuitError
from services.guidance.geometry import wrap_angle

# The one robot type of the core: the world runs the same spec that guidance steers.
from services.guidance.types import RobotSpec
from sim_world.clearance import ClearanceTracker
from sim_world.geometry import FloatArray, IntArray
from sim_world.maneuvers import Maneuver, make_maneuver
from sim_world.robot_pairs import RobotPairs
from sim_world.scenario import Bounds, Scenario

ROBOT_TYPE = 1
OBSTACLE_TYPE = 2
CLEAR_MARGIN = 1e-3
"""Extra distance (m) beyond a robot's radius within which pymunk is always stepped."""


def _step_kernel() -> ModuleType:
    """`step_kernel`, imported by worlds of several robots: numba takes ~0.3 s to import,
    which a world of one robot (a pure-Python step) does not pay."""
    from sim_world import step_kernel

    return step_kernel


class WorldError(PursuitError):
    """The world cannot do what was asked."""


class CommandError(WorldError):
    """Commands of the wrong shape or with non-finite values."""


class WorldEvent(NamedTuple):
    """Something that happened during a step: kind 'captured' | 'collision' | 'end'."""

    kind: str
    robot_id: str | None
    detail: str


class SensedPairs(NamedTuple):
    """What every robot senses (`World.sensed_pairs`): robot `obstacle_rows[k]` senses
    obstacle `obstacle_cols[k]`, robot `robot_rows[k]` senses robot `robot_cols[k]`; sorted
    by row, then by column."""

    obstacle_rows: IntArray
    obstacle_cols: IntArray
    robot_rows: IntArray
    robot_cols: IntArray


class ObstacleRecord(NamedTuple):
    """A static obstacle: `x, y, radius` its enclosing circle (m), `points` the CCW vertices
    of a polygon (None for a circle, whose real shape is the enclosing circle)."""

    id: str
    kind: str
    x: float
    y: float
    radius: float
    points: tuple[tuple[float, float], ...] | None


def initial_heading(law: str, alpha: float, xy: Sequence[float], goal: Sequence[float]) -> float:
    """The law's initial desired heading θ* (rad): λ + α for vpgl/dpgl, λ for pn."""
    los = math.atan2(goal[1] - xy[1], goal[0] - xy[0])
    return wrap_angle(los + alpha) if law in ("vpgl", "dpgl") else los


class World:
    """One scenario's world. `step(v, w)` advances one `dt`; see the module docstring."""

    def __init__(self, scenario: Scenario, seed: int | None = None) -> None:
        self.scenario = scenario
        self.seed = seed if seed is not None else (scenario.seed or 0)
        robots = scenario.robots
        self.n = len(robots)
        self.robot_ids: list[str] = [r.id for r in robots]
        self.index_of: dict[str, int] = {rid: i for i, rid in enumerate(self.robot_ids)}
        self.specs: list[RobotSpec] = [
            RobotSpec(r.id, r.law, float(r.alpha), r.speed, r.max_turn_rate, r.radius)
            for r in robots
        ]
        self.dt = float(scenario.dt)
        self.capture_radius = float(scenario.capture_radius)
        self.sensing_range = float(scenario.sensing.range)
        self.noise_std = float(scenario.sensing.noise_std)
        self.bounds: Bounds | None = scenario.bounds
        margin = scenario.guidance.safety_margin
        self.sense_slack = float(margin) if margin is not None else 1.0
        """Extra reach (m) of `sense` beyond the sensing range and the robot's radius."""
        self.independent_robots = bool(scenario.independent_robots)
        """True: robots neither sense (`sense`) nor collide with each other."""
        self.end_on = scenario.end.on
        self.max_time = float(scenario.end.max_time)
        self.max_ticks = max(1, math.ceil(self.max_time / self.dt - 1e-9))
        self.tick = 0
        self.done = False
        self.end_reason: str | None = None
        self.captured_by: list[str] = []
        self.capture_times: dict[str, float] = {}
        self._sensed: tuple[int, SensedPairs] | None = None
        """`sensed_pairs()` of the tick it was measured at"""

        maneuver_seq, noise_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._noise_rng = np.random.default_rng(noise_seq)
        goal = scenario.goal
        self.goal_maneuver: Maneuver = make_maneuver(
            goal.motion, np.random.default_rng(maneuver_seq), self.bounds, goal.start
        )
        self._goal: tuple[float, float, float] = (
            float(goal.start[0]),
            float(goal.start[1]),
            self.goal_maneuver.heading,
        )

        self._speed: FloatArray = np.array([s.speed for s in self.specs])
        self._wmax: FloatArray = np.array([s.max_turn_rate for s in self.specs])
        self._radius: FloatArray = np.array([s.radius for s in self.specs])
        self._active: npt.NDArray[np.bool_] = np.ones(self.n, dtype=bool)
        self._vw: FloatArray = np.zeros((self.n, 2))
        self._pm: FloatArray = np.empty((self.n, 3))
        """(N, 3) [x, y, θ] of every robot (m, m, rad)"""
        for i, r in enumerate(robots):
            heading = r.heading
            if heading is None:
                heading = initial_heading(r.law, r.alpha, r.xy, goal.start)
            self._pm[i] = (r.start[0], r.start[1], wrap_angle(heading))

        self.path_length: FloatArray = np.zeros(self.n)
        self.collisions: list[int] = [0] * self.n
        self.min_clearance: FloatArray = np.full(self.n, np.inf)
        self._capture_range: dict[str, float] = {}
        self._start_range = np.hypot(goal.start[0] - self._pm[:, 0], goal.start[1] - self._pm[:, 1])
        """(N,) range (m) from each robot to the goal at the start"""

        self._build_obstacles()
        self._build_space()
        self._one = self.n == 1
        self._kernel = _step_kernel() if not self._one else None
        self._robot_pairs = (
            RobotPairs(self._kernel, self._radius, CLEAR_MARGIN)
            if self._kernel is not None and not self.independent_robots
            else None
        )
        self._max_step: FloatArray = self._speed * self.dt
        self._reach: FloatArray = self.sensing_range + self._radius + self.sense_slack
        """(N,) how far (m) beyond its centre each robot senses a surface (`sense`)"""
        width = self.sensing_range + self.sense_slack + 2.0 * float(self._radius.max())
        self._sense_cell = width * (1.0 + 1e-9) + 1e-9  # no rounding can hide a pair
        self._pair_room = [max(64, 4 * self.n), max(64, 8 * self.n)]
        self._pose_one = self._pm[0].tolist() if self._one else []
        self._xy = self._pm[:, 0:2]  # view
        self._ranges: FloatArray = np.zeros(self.n)
        """(N,) range (m) from each robot to the goal, as the last capture check measured it"""
        if self._tracker is not None:
            self._clear[:] = self._tracker.distance(self._xy)
            self._record_clearance(self._clear)

    # -- construction --------------------------------------------------------------------

    def _build_obstacles(self) -> None:
        sc = self.scenario
        self._geometry = sc.obstacle_geometry()
        ids = sc.obstacle_ids()
        self.obstacles: list[ObstacleRecord] = [
            ObstacleRecord(ids[k], o.kind, s.x, s.y, s.radius, s.points)
            for k, (o, s) in enumerate(zip(sc.obstacles, self._geometry.shapes, strict=True))
        ]
        self._tracker = (
            ClearanceTracker(self._geometry, self._pm[:, 0:2], self._speed * self.dt)
            if self._geometry.count
            else None
        )
        self._clear = np.full(self.n, np.inf)
        self._travel = self._tracker.travel if self._tracker is not None else np.zeros(self.n)

    def _build_space(self) -> None:
        space = pymunk.Space()
        self._space = space
        self._bodies: list[pymunk.Body] = []
        self._robot_of: dict[pymunk.Shape, int] = {}
        self._obstacle_of: dict[pymunk.Shape, int] = {}
        for i in range(self.n):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            body.angle = float(self._pm[i, 2])
            body.position = (float(self._pm[i, 0]), float(self._pm[i, 1]))
            shape = pymunk.Circle(body, float(self._radius[i]))
            shape.sensor = True
            shape.collision_type = ROBOT_TYPE
            if self.independent_robots:
                shape.filter = pymunk.ShapeFilter(group=1)  # one group: no robot-robot pairs
            space.add(body, shape)
            self._bodies.append(body)
            self._robot_of[shape] = i
        for k, s in enumerate(self._geometry.shapes):
            static: pymunk.Shape
            if s.points is None:
                static = pymunk.Circle(space.static_body, s.radius, (s.x, s.y))
            else:
                static = pymunk.Poly(space.static_body, list(s.points))
            static.sensor = True
            static.collision_type = OBSTACLE_TYPE
            space.add(static)
            self._obstacle_of[static] = k
        self._contacts = [0] * self.n  # current obstacle contacts per robot
        self._n_contacts = 0  # current contacts of any kind (robot-robot once per pair)
        # Contacts with polygons: only there is the clearance tracker's distance unsigned.
        self._polygon_contacts = [0] * self.n
        self._n_polygon_contacts = 0
        self._is_polygon = [s.points is not None for s in self._geometry.shapes]
        self._pending: list[WorldEvent] = []
        self._priming = True
        space.on_collision(
            ROBOT_TYPE, OBSTACLE_TYPE, begin=self._begin_obstacle, separate=self._end_obstacle
        )
        space.on_collision(
            ROBOT_TYPE, ROBOT_TYPE, begin=self._begin_robot, separate=self._end_robot
        )

        # pymunk.batch sets one record per body in the space's native order, the static body
        # included. Positions only: a robot is a circle about its body's origin, so its angle
        # changes nothing pymunk computes, and setting it costs a cos and a sin per body.
        self._flags = pymunk.batch.BodyFields.POSITION
        ids = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(space, pymunk.batch.BodyFields.BODY_ID, ids)
        native = list(memoryview(ids.int_buf()).cast("P"))
        row_of = {b.id: i for i, b in enumerate(self._bodies)}
        records = np.empty((len(native), 2))
        body_rows = np.empty(self.n, dtype=np.intp)
        for k, bid in enumerate(native):
            if bid in row_of:
                body_rows[row_of[bid]] = k
            elif bid == space.static_body.id:
                records[k] = tuple(space.static_body.position)
            else:
                raise WorldError("unexpected body in the physics space")
        records[body_rows] = self._pm[:, 0:2]
        self._records = records
        """(B, 2) [x, y] of every body, in pymunk's native order (`pymunk.batch`)"""
        self._body_rows: IntArray = body_rows
        """(N,) each robot's row of `_records`"""
        self._batch = pymunk.batch.Buffer()
        self._batch.set_float_buf(records)
        # Register contacts that exist at the start without counting them as collisions.
        space.step(self.dt)
        self._priming = False
        self._pending.clear()

    # -- collision callbacks (called by pymunk inside Space.step) -------------------------

    def _begin_obstacle(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        robot_shape, obstacle_shape = arbiter.shapes
        i = self._robot_of[robot_shape]
        k = self._obstacle_of[obstacle_shape]
        self._contacts[i] += 1
        self._n_contacts += 1
        if self._is_polygon[k]:
            self._polygon_contacts[i] += 1
            self._n_polygon_contacts += 1
        if not self._priming:
            self.collisions[i] += 1
            oid = self.obstacles[k].id
            self._pending.append(
                WorldEvent("collision", self.robot_ids[i], f"collision with obstacle {oid}")
            )

    def _end_obstacle(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        robot_shape, obstacle_shape = arbiter.shapes
        i = self._robot_of.get(robot_shape)
        k = self._obstacle_of.get(obstacle_shape)
        if i is None or k is None or self._contacts[i] == 0:
            return  # the space is being torn down
        self._contacts[i] -= 1
        self._n_contacts -= 1
        if self._is_polygon[k] and self._polygon_contacts[i] > 0:
            self._polygon_contacts[i] -= 1
            self._n_polygon_contacts -= 1

    def _begin_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        self._n_contacts += 1
        if self._priming:
            return
        a, b = arbiter.shapes
        i, j = self._robot_of[a], self._robot_of[b]
        for me, other in ((i, j), (j, i)):
            self.collisions[me] += 1
            self._pending.append(
                WorldEvent(
                    "collision", self.robot_ids[me], f"collision with robot {self.robot_ids[other]}"
                )
            )

    def _end_robot(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        if self._n_contacts > 0:  # else the space is being torn down
            self._n_contacts -= 1

    # -- queries -------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Sim time (s): tick · dt."""
        return self.tick * self.dt

    def robot_poses(self) -> FloatArray:
        """(N, 3) [x, y, θ] (m, m, rad), a copy."""
        return self._pm.copy()

    def robot_velocities(self) -> FloatArray:
        """(N, 2) [v, w] (m/s, rad/s): the saturated commands in effect over the last step."""
        return self._vw.copy()

    def robot_radii(self) -> FloatArray:
        """(N,) robot radii d_R (m)."""
        return self._radius.copy()

    def goal_pose(self) -> FloatArray:
        """(3,) [x, y, θ] of the goal (m, m, rad)."""
        return np.array(self._goal)

    def goal_velocity(self) -> FloatArray:
        """(2,) [vx, vy] of the goal (m/s)."""
        return np.array(self.goal_maneuver.velocity)

    def obstacle_circles(self) -> FloatArray:
        """(M, 3) [x, y, r]: each obstacle's enclosing circle (m), what guidance sees."""
        return self._geometry.circles.copy()

    def observed_goals(self) -> FloatArray:
        """(N, 2) the goal position as each robot senses it this tick: the true position plus
        Gaussian noise of `sensing.noise_std` (m) from the world's seeded generator. Draws
        from it: call once per tick."""
        gx, gy, _ = self._goal
        if self._one and self.noise_std == 0.0:
            return np.array(((gx, gy),))
        out = np.empty((self.n, 2))
        out[:, 0] = gx
        out[:, 1] = gy
        if self.noise_std > 0.0:
            out += self._noise_rng.normal(0.0, self.noise_std, (self.n, 2))
        return out

    def sense(self, i: int) -> tuple[IntArray, IntArray]:
        """(obstacle indices, robot indices) that robot `i` senses: the obstacles and other
        robots (none when `independent_robots`) that guidance's active region could hold.

        Guidance sees an obstacle as its enclosing circle enlarged by d_R + safety margin and
        keeps it while that enlarged surface is within the sensing range. The world keeps
        every circle (enclosing circle of an obstacle, disc of a robot) whose surface lies
        within `sensing_range + d_R + sense_slack` of robot i's centre: a superset, so an
        observation never hides what guidance would use, and its size does not grow with
        bodies far away. `sense_slack` (m) is the scenario's guidance safety margin if set,
        else 1.0 (guidance's own default margin is smaller).
        """
        x = float(self._pm[i, 0])
        y = float(self._pm[i, 1])
        reach = self.sensing_range + float(self._radius[i]) + self.sense_slack
        c = self._geometry.circles
        if len(c):
            dx = c[:, 0] - x
            dy = c[:, 1] - y
            obstacles = np.flatnonzero(np.sqrt(dx * dx + dy * dy) - c[:, 2] <= reach)
        else:
            obstacles = np.zeros(0, dtype=np.intp)
        if self.n > 1 and not self.independent_robots:
            dx = self._pm[:, 0] - x
            dy = self._pm[:, 1] - y
            dr = np.sqrt(dx * dx + dy * dy) - self._radius
            dr[i] = np.inf
            neighbors = np.flatnonzero(dr <= reach)
        else:
            neighbors = np.zeros(0, dtype=np.intp)
        return obstacles, neighbors

    def sense_all(self) -> tuple[list[list[int]], list[list[int]]]:
        """`sense(i)` of every robot at once: (obstacle indices, robot indices) per robot, as
        ascending lists (`sensed_pairs` as lists)."""
        pairs = self.sensed_pairs()
        return (
            _split(pairs.obstacle_rows, pairs.obstacle_cols, self.n),
            _split(pairs.robot_rows, pairs.robot_cols, self.n),
        )

    def sensed_pairs(self) -> SensedPairs:
        """`sense(i)` of every robot at once, as (robot, obstacle) and (robot, robot) index
        pairs sorted by robot then by index: the same sets as `sense(i)`, from the same
        floating-point operations (tested), in a few array operations for all robots.

        A world of several robots measures them in one compiled pass (`step_kernel`):
        every (robot, obstacle) pair; for the robots, the pairs in the same or neighbouring
        square cells `sensing_range + sense_slack + 2 max radius` wide (a robot farther away
        is out of reach), a cost that grows with the number of robots rather than its square.
        The pairs of a tick are measured once (the simulator's guidance and its log both ask).
        """
        if self._sensed is not None and self._sensed[0] == self.tick:
            return self._sensed[1]
        pairs = self._measure_pairs()
        self._sensed = (self.tick, pairs)
        return pairs

    def _measure_pairs(self) -> SensedPairs:
        kernel = self._kernel
        if kernel is None:  # one robot: no robot pairs
            obstacles, _ = self.sense(0)
            return SensedPairs(
                np.zeros(len(obstacles), dtype=np.intp), obstacles, _NO_PAIRS, _NO_PAIRS
            )
        xs = np.ascontiguousarray(self._pm[:, 0])
        ys = np.ascontiguousarray(self._pm[:, 1])
        reach = self._reach
        c = self._geometry.circles
        o_rows, o_cols = _NO_PAIRS, _NO_PAIRS
        if len(c):
            o_rows, o_cols = self._pairs_into(
                0, lambda rows, cols: kernel.sensed_obstacles(xs, ys, reach, c, rows, cols)
            )
        r_rows, r_cols = _NO_PAIRS, _NO_PAIRS
        if not self.independent_robots:
            width = self._sense_cell
            radius = self._radius
            r_rows, r_cols = self._pairs_into(
                1,
                lambda rows, cols: kernel.sensed_robots(xs, ys, radius, reach, width, rows, cols),
            )
        return SensedPairs(o_rows, o_cols, r_rows, r_cols)

    def _pairs_into(
        self, family: int, measure: Callable[[IntArray, IntArray], int]
    ) -> tuple[IntArray, IntArray]:
        """The pairs `measure(rows, cols)` writes, in new arrays (a tick's pairs may be kept
        by their users) as large as the most of this `family` seen, grown when too small."""
        room = self._pair_room[family]
        rows = np.empty(room, dtype=np.intp)
        cols = np.empty(room, dtype=np.intp)
        found = measure(rows, cols)
        if found > room:
            self._pair_room[family] = room = 2 * found
            rows = np.empty(room, dtype=np.intp)
            cols = np.empty(room, dtype=np.intp)
            found = measure(rows, cols)
        return rows[:found], cols[:found]

    def clearance(self) -> FloatArray:
        """(N,) current distance (m) from each robot centre to the nearest obstacle surface
        (0 inside one; inf without obstacles)."""
        return np.maximum(self._clear, 0.0)

    # -- stepping ------------------------------------------------------------------------

    def step(self, v: npt.ArrayLike, w: npt.ArrayLike) -> list[WorldEvent]:
        """Advance one `dt` with commands v (N,) m/s and w (N,) rad/s, in robot order.

        Saturates v to [0, speed] and w to ±max_turn_rate per robot, keeps captured robots
        stopped, moves the goal, detects captures and collisions, updates the statistics and
        evaluates the end condition. Returns the step's events. Raises `CommandError` for
        commands of the wrong length or not finite, `WorldError` after the end.
        """
        if self.done:
            raise WorldError(f"the world has ended ({self.end_reason}); step() is not allowed")
        if self._one:
            self._step_one(v, w)
        else:
            self._step_many(v, w)
        self.tick += 1
        events = self._pending
        self._pending = []
        if len(events) > 1:  # pymunk's callback order follows memory addresses: fix it
            events.sort(key=lambda e: (self.index_of[e.robot_id or ""], e.detail))
        self._check_captures(events)
        self._check_end(events)
        return events

    def _step_one(self, v_in: npt.ArrayLike, w_in: npt.ArrayLike) -> None:
        try:
            v = float(v_in[0])  # type: ignore[index, arg-type]
            w = float(w_in[0])  # type: ignore[index, arg-type]
            extra = len(v_in) != 1 or len(w_in) != 1  # type: ignore[arg-type]
        except (TypeError, IndexError, ValueError) as exc:
            raise CommandError(f"expected 1 command in v and w: {exc}") from None
        if extra:
            raise CommandError("expected 1 command in v and w")
        if not (math.isfinite(v) and math.isfinite(w)):
            raise CommandError(f"non-finite command for robot {self.robot_ids[0]}: v={v}, w={w}")
        spec = self.specs[0]
        if self.captured_by:
            v = w = 0.0
        else:
            v = min(max(v, 0.0), spec.speed)
            w = min(max(w, -spec.max_turn_rate), spec.max_turn_rate)
        pm = self._pm
        pose = self._pose_one  # Python floats: numpy scalar access costs more than the math
        th = pose[2]
        dt = self.dt
        half = 0.5 * w * dt
        chord = v * dt * (math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0)
        mid = th + half
        x = pose[0] + chord * math.cos(mid)
        y = pose[1] + chord * math.sin(mid)
        th = th + 2.0 * half
        if not -math.pi < th <= math.pi:
            th = wrap_angle(th)
        pose[0] = x
        pose[1] = y
        pose[2] = th
        pm[0, 0] = x
        pm[0, 1] = y
        pm[0, 2] = th
        vw = self._vw
        vw[0, 0] = v
        vw[0, 1] = w
        step = v * dt
        self.path_length[0] += step
        tracker = self._tracker
        if tracker is None:
            return
        d = tracker.update_one(x, y, step)
        if d < self.min_clearance[0]:
            self.min_clearance[0] = max(d, 0.0)
        self._clear[0] = d
        if self._contacts[0] or d <= spec.radius + CLEAR_MARGIN:
            body = self._bodies[0]
            body.position = (x, y)
            body.angle = th
            self._space.step(dt)
            if self._polygon_contacts[0]:
                self._exact_clearance(np.zeros(1, dtype=np.intp))

    def _step_many(self, v_in: npt.ArrayLike, w_in: npt.ArrayLike) -> None:
        # C-ordered float64: numba compiles (and caches) one version per array type.
        v = np.ascontiguousarray(v_in, dtype=np.float64)
        w = np.ascontiguousarray(w_in, dtype=np.float64)
        if v.shape != (self.n,) or w.shape != (self.n,):
            raise CommandError(
                f"expected {self.n} commands in v and w (got shapes {v.shape}, {w.shape})"
            )
        kernel = self._kernel
        assert kernel is not None  # a world of several robots loads it
        bad = kernel.first_non_finite(v, w)
        if bad >= 0:
            raise CommandError(
                f"non-finite command for robot {self.robot_ids[bad]}: v={v[bad]}, w={w[bad]}"
            )
        kernel.move(
            v,
            w,
            self._speed,
            self._wmax,
            self._active,
            not self.captured_by,
            self.dt,
            self._pm,
            self._vw,
            self.path_length,
            self._travel,
            self._body_rows,
            self._records,
        )
        tracker = self._tracker
        apart = True
        if tracker is not None:
            tracker.refresh_due(self._xy)
            apart = kernel.clearances(
                self._pm,
                tracker.candidates,
                tracker.counts,
                tracker.prims,
                self._clear,
                self.min_clearance,
                self._radius,
                CLEAR_MARGIN,
                self._max_step,
            )
        if self._needs_physics(apart):
            pymunk.batch.set_space_bodies(self._space, self._flags, self._batch)
            self._space.step(self.dt)
            if self._n_polygon_contacts:
                # After the candidates' (unsigned) distance: the exact one is never larger.
                touching = np.flatnonzero(np.array(self._polygon_contacts))
                self._exact_clearance(touching)

    def _needs_physics(self, clear_of_obstacles: bool) -> bool:
        """Whether pymunk must step this tick: a contact exists (it may end), or one may
        begin. `clear_of_obstacles`: no robot can be touching an obstacle
        (`step_kernel.clearances`). Skipping the step otherwise changes nothing pymunk
        reports: with no contact before and none now, it would call no callback."""
        if self._n_contacts or not clear_of_obstacles:
            return True
        pairs = self._robot_pairs
        return pairs is not None and not pairs.apart(self._pm)

    def _exact_clearance(self, rows: IntArray) -> None:
        """Exact signed distance to the real shapes for `rows` (robots touching obstacles)."""
        d = self._geometry.surface_distance(self._pm[rows][:, 0:2]).min(axis=1)
        self._clear[rows] = d
        self.min_clearance[rows] = np.minimum(self.min_clearance[rows], np.maximum(d, 0.0))

    def _record_clearance(self, d: FloatArray) -> None:
        np.minimum(self.min_clearance, np.maximum(d, 0.0), out=self.min_clearance)

    def _check_captures(self, events: list[WorldEvent]) -> None:
        dt = self.dt
        # Captured robots are out of the chase: an evasive goal ignores them.
        pursuers = self._xy if not self.captured_by else self._xy[self._active]
        gx, gy, _ = self._goal = self.goal_maneuver.step(
            (self.tick - 1) * dt, dt, self._goal, pursuers
        )
        eps = self.capture_radius
        if self._one:
            if self.captured_by:
                return
            pose = self._pose_one
            r = math.hypot(gx - pose[0], gy - pose[1])
            if r <= eps:
                self._capture(0, r, events)
            return
        assert self._kernel is not None  # a world of several robots loads it
        r_all = self._ranges
        if self._kernel.goal_ranges(self._pm, gx, gy, eps, r_all):
            hit = np.flatnonzero((r_all <= eps) & self._active)
            for i in hit[np.argsort(r_all[hit], kind="stable")]:
                self._capture(int(i), float(r_all[i]), events)

    def _capture(self, i: int, r: float, events: list[WorldEvent]) -> None:
        rid = self.robot_ids[i]
        self._active[i] = False
        self.captured_by.append(rid)
        self.capture_times[rid] = self.time
        self._capture_range[rid] = r
        events.append(WorldEvent("captured", rid, f"{rid} captured the goal at range {r:.3f} m"))

    def _check_end(self, events: list[WorldEvent]) -> None:
        reason: str | None = None
        if self.captured_by and self.end_on == "first_capture":
            reason = f"first_capture: {self.captured_by[0]} captured the goal"
        elif len(self.captured_by) == self.n:
            reason = "all_captured: every robot captured the goal"
        elif self.tick >= self.max_ticks:
            reason = f"max_time: {self.max_time:g} s reached"
        if reason is not None:
            self.done = True
            self.end_reason = reason
            events.append(WorldEvent("end", None, reason))

    # -- results -------------------------------------------------------------------------

    def ranges(self) -> FloatArray:
        """(N,) current range (m) from each robot to the goal."""
        gx, gy, _ = self._goal
        return np.hypot(gx - self._pm[:, 0], gy - self._pm[:, 1])

    def summary(self, wall_time: float) -> dict[str, Any]:
        """The docs/INTERFACES.md §4 summary; `wall_time` (s) is the caller's measurement.

        A captured robot's `final_range` is its range at capture; others' the range now.
        """
        now = self.ranges()
        robots = []
        for i, spec in enumerate(self.specs):
            rid = spec.id
            clearance = float(self.min_clearance[i])
            robots.append(
                {
                    "id": rid,
                    "law": spec.law,
                    "alpha": float(spec.alpha),
                    "capture_time": self.capture_times.get(rid),
                    "path_length": float(self.path_length[i]),
                    "start_range": float(self._start_range[i]),
                    "min_clearance": clearance if math.isfinite(clearance) else None,
                    "collisions": int(self.collisions[i]),
                    "final_range": float(self._capture_range.get(rid, now[i])),
                }
            )
        first = self.captured_by[0] if self.captured_by else None
        return {
            "scenario": self.scenario.name,
            "captured": bool(self.captured_by),
            "capture_time": self.capture_times[first] if first is not None else None,
            "captured_by": list(self.captured_by),
            "sim_time": self.time,
            "ticks": self.tick,
            "wall_time": float(wall_time),
            "robots": robots,
        }


_NO_PAIRS: IntArray = np.zeros(0, dtype=np.intp)


def _split(rows: IntArray, cols: IntArray, n: int) -> list[list[int]]:
    """`cols` as one ascending list per row 0..n-1 (`rows` ascending)."""
    cut = np.searchsorted(rows, np.arange(n + 1)).tolist()
    values = cols.tolist()
    return [values[a:b] for a, b in itertools.pairwise(cut)]


def load_step_kernel(scenario: Scenario | None = None) -> None:
    """Compile `step_kernel` (or load it from numba's cache) now rather than in the first
    step of a world: a throwaway world of `scenario` stepped once (by default two robots and
    an obstacle). numba loads a cached kernel on its first call in a process: the first step
    of a dense 100-robot world took 27 ms that way instead of 0.1 ms, which a real-time
    world's first tick at 50 Hz cannot spare; the world loads them before its clock starts
    with its own scenario (the kernels its steps call)."""
    from sim_world.scenario import parse_scenario

    if scenario is None:
        scenario = parse_scenario(
            {
                "name": "kernel",
                "goal": {"start": [10.0, 0.0]},
                "robots": [
                    {"id": "a", "start": [0.0, 0.0], "speed": 1.0, "law": "vpgl"},
                    {"id": "b", "start": [0.0, 2.0], "speed": 1.0, "law": "vpgl"},
                ],
                "obstacles": [{"kind": "circle", "center": [5.0, 0.0], "radius": 1.0}],
            }
        )
    spare = World(scenario)
    spare.step(np.ones(spare.n), np.zeros(spare.n))
