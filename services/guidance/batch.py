"""Guidance of N robots at once; decides as N scalar `Pursuer`s would.

The common path (range, LOS, λ̇, the law) runs on numpy arrays. Everything that depends on
the circles near a row runs row by row in the compiled `batch_kernel`: its candidate circles
from neighbour lists (built through a uniform grid and kept over the ticks in which nothing
moved farther than their margin, so the cost grows with the neighbours in range rather than
with N × P), the conservative test whether θ* may be blocked, the velocity obstacles, the
braking, and `avoidance.assess` for the rows that may be blocked or are committed to a
detour. The few rows it leaves (rare geometric cases) go through `assess` itself. A row's
full `Decision` (polar diagram, point A) is built on request by the scalar code from what
the step saw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from services.guidance.avoidance import Assessment, Circle, assess, plan_turn_rate, turn_room
from services.guidance.errors import InvalidPerceptionError
from services.guidance.geometry import FloatArray, wrap_angle
from services.guidance.laws import LawClass, law_class, make_law
from services.guidance.polar_diagram import escape_sector
from services.guidance.types import (
    LEFT,
    MODE_CAPTURED,
    MODES,
    RIGHT,
    Decision,
    GuidanceParams,
    RobotSpec,
    validate_params,
    validate_spec,
)

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: `BatchDecision.mode_code` values index `MODES`.
CODE_PURSUIT, CODE_AVOIDANCE, CODE_CAPTURED, CODE_INACTIVE = range(4)
_SIDE_CODE = {None: 0, LEFT: 1, RIGHT: -1}
_SIDE_NAME: dict[int, str | None] = {0: None, 1: LEFT, -1: RIGHT}
_MODE_NAMES = np.asarray(MODES)

# Slack of the pre-filter (m): it must keep every circle the exact scalar test could find
# blocking; rounding differences are ~1e-15 of the coordinates.
_SLACK = 1e-6


def _kernel() -> ModuleType:
    """`batch_kernel`, imported on first use: numba takes ~0.3 s to import, which the
    scalar agents, which never use it, should not pay."""
    from services.guidance import batch_kernel

    return batch_kernel


def _circles_array(a: npt.ArrayLike, what: str) -> FloatArray:
    arr = np.array(a, dtype=np.float64, copy=True, order="C")
    if arr.size == 0:
        return np.zeros((0, 3), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidPerceptionError(what, f"expected shape (K, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidPerceptionError(what, "non-finite circle")
    return arr


class BatchDecision:
    """Outputs of one `BatchPursuer.step` for N rows; `decision(i)` builds row i's full
    `Decision` (blocked sectors, detour, waypoint) on request.

    Arrays (N,): v m/s, w rad/s, mode_code (index into `MODES`), theta_star rad, range m,
    los rad, los_rate rad/s, detour_code (+1 left, −1 right, 0 none). Inactive rows: v = w = 0,
    mode 'inactive', los_rate 0. scalar_rows: how many rows the scalar `assess` decided.
    """

    def __init__(
        self,
        v: FloatArray,
        w: FloatArray,
        mode_code: npt.NDArray[np.int8],
        theta_star: FloatArray,
        range_: FloatArray,
        los: FloatArray,
        los_rate: FloatArray,
        detour_code: npt.NDArray[np.int8],
        context: _StepContext,
        scalar_rows: int = 0,
    ) -> None:
        self.v = v
        self.w = w
        self.mode_code = mode_code
        self.theta_star = theta_star
        self.range = range_
        self.los = los
        self.los_rate = los_rate
        self.detour_code = detour_code
        self.scalar_rows = scalar_rows
        self._context = context

    @property
    def mode(self) -> npt.NDArray[np.str_]:
        """Mode names (N,): 'pursuit' | 'avoidance' | 'captured' | 'inactive'."""
        return _MODE_NAMES[self.mode_code]

    def __len__(self) -> int:
        return len(self.v)

    def decision(self, i: int) -> Decision:
        """Row i as the `Decision` a scalar `Pursuer` would have returned."""
        code = int(self.mode_code[i])
        mode = MODES[code]
        r = float(self.range[i])
        los = float(self.los[i])
        rate = float(self.los_rate[i])
        v = float(self.v[i])
        w = float(self.w[i])
        ts = float(self.theta_star[i])
        if code in (CODE_CAPTURED, CODE_INACTIVE):
            return Decision(v, w, mode, ts, None, None, r, los, rate, ())
        ctx = self._context
        circles = ctx.circles([i]).get(i, [])
        if not circles and ctx.side[i] == 0:
            return Decision(v, w, mode, ts, None, None, r, los, rate, (escape_sector(los),))
        a = ctx.assess(i, circles)
        blocked = a.diagram.blocked()
        if code != CODE_AVOIDANCE or a.plan is None:
            return Decision(v, w, mode, ts, None, None, r, los, rate, blocked)
        return Decision(v, w, mode, ts, a.plan.side, a.plan.waypoint, r, los, rate, blocked)


class _CircleSet:
    """One family of circles (static obstacles, or robots), and the (row, col) pairs of
    rows and the circles that may be nearer than the row's look-ahead, sorted by row, then
    by column; velocity (K, 2) m/s of moving circles, None for fixed ones."""

    def __init__(
        self,
        circles: FloatArray,
        rows: IntArray,
        cols: IntArray,
        velocity: FloatArray | None = None,
    ) -> None:
        self.circles = circles
        self.rows = rows
        self.cols = cols
        self.velocity = velocity


class _StepContext:
    """What one step saw, kept so that rows' circles and scalar assessments can be made
    after the step. `side` is the committed side before the step; `theta_star` the law's."""

    def __init__(
        self,
        x: FloatArray,
        y: FloatArray,
        heading: FloatArray,
        los: FloatArray,
        los_rate: FloatArray,
        theta_star: FloatArray,
        look_ahead: FloatArray,
        side: npt.NDArray[np.int8],
        pursuer: BatchPursuer,
        families: tuple[FloatArray, FloatArray, FloatArray | None],
        pairs: tuple[IntArray, IntArray, npt.NDArray[np.int8]],
    ) -> None:
        self.x = x
        self.y = y
        self.heading = heading
        self.los = los
        self.los_rate = los_rate
        self.theta_star = theta_star
        self.look_ahead = look_ahead
        self.side = side
        self.pursuer = pursuer
        #: (static obstacles, robots, the robots' velocities or None) and the (row, column,
        #: family) pairs of `batch_kernel.step_rows`, split into `_CircleSet`s on first use.
        self._families = families
        self._pairs = pairs
        self._sets: tuple[_CircleSet, _CircleSet] | None = None

    @property
    def sets(self) -> tuple[_CircleSet, _CircleSet]:
        """The static obstacles' and the robots' `_CircleSet`."""
        if self._sets is None:
            obs, oth, velocity = self._families
            prow, pcol, pfam = self._pairs
            static = pfam == 0
            self._sets = (
                _CircleSet(obs, prow[static], pcol[static]),
                _CircleSet(oth, prow[~static], pcol[~static], velocity),
            )
        return self._sets

    def circles(self, rows: Sequence[int]) -> dict[int, list[Circle]]:
        """Each row's enlarged circles (x, y, d) that may matter, static obstacles first."""
        idx = np.unique(np.asarray(rows, dtype=np.int64))
        enlarge = self.pursuer.enlarge
        out: dict[int, list[Circle]] = {}
        for cs in self.sets:
            prow, pcol = cs.rows, cs.cols
            if len(prow) == 0:
                continue
            starts = np.searchsorted(prow, idx, "left").tolist()
            ends = np.searchsorted(prow, idx, "right").tolist()
            vel = cs.velocity
            for r, lo, hi in zip(idx.tolist(), starts, ends, strict=True):
                if hi <= lo:
                    continue
                data = cs.circles[pcol[lo:hi]]
                d = data[:, 2] + enlarge[r]
                found: list[Circle] = list(
                    zip(data[:, 0].tolist(), data[:, 1].tolist(), d.tolist(), strict=True)
                )
                if vel is not None:
                    # As `near_circles`: a moving neighbour carries its velocity.
                    for k, (vx, vy) in enumerate(vel[pcol[lo:hi]].tolist()):
                        if vx != 0.0 or vy != 0.0:
                            found[k] = (*found[k], vx, vy)
                out[r] = out[r] + found if r in out else found
        return out

    def assess(self, i: int, circles: list[Circle]) -> Assessment:
        """The scalar `assess` of row i, as `Pursuer` would have run it this step."""
        p = self.pursuer
        return assess(
            float(self.x[i]),
            float(self.y[i]),
            float(self.heading[i]),
            float(p.speed[i]),
            float(self.los[i]),
            float(self.los_rate[i]),
            float(self.theta_star[i]),
            float(self.look_ahead[i]),
            circles,
            _SIDE_NAME[int(self.side[i])],
            p.params.detour_margin,
            float(p.turn_room[i]),
        )


class BatchPursuer:
    """Guidance of N robots, row i with `specs[i]`; agrees with N `Pursuer`s (tested)."""

    def __init__(self, specs: Sequence[RobotSpec], params: GuidanceParams) -> None:
        validate_params(params)
        for s in specs:
            validate_spec(s)
            make_law(s.law, alpha=s.alpha, pn_gain=params.pn_gain)  # checks name and α₀
        self.specs = tuple(specs)
        self.params = params
        n = len(self.specs)
        self.n = n
        #: Per row (N,): speed m/s, max turn rate rad/s, enlargement d_R + margin (m), and
        #: the turn room (m) of `avoidance.turn_room`.
        self.speed = np.array([s.speed for s in specs], dtype=np.float64)
        self.max_rate = np.array([s.max_turn_rate for s in specs], dtype=np.float64)
        radius = np.array([s.radius for s in specs], dtype=np.float64)
        self.enlarge = radius + params.safety_margin
        self.turn_room = np.array(
            [turn_room(s.speed, s.max_turn_rate) for s in specs], dtype=np.float64
        )
        self._alpha = np.array(
            [s.alpha if law_class(s.law).name == "dpgl" else 0.0 for s in specs],
            dtype=np.float64,
        )
        self._pn_gain = np.full(n, params.pn_gain, dtype=np.float64)
        self._moving = params.robot_avoidance == "velocity"
        groups: dict[str, list[int]] = {}
        for i, s in enumerate(specs):
            groups.setdefault(s.law, []).append(i)
        self._groups: list[tuple[LawClass, IntArray | None]] = [
            (law_class(name), None if len(idx) == n else np.asarray(idx, dtype=np.int64))
            for name, idx in groups.items()
        ]
        self.reset()

    def reset(self) -> None:
        """Forget every row's LOS history and detour commitment."""
        self._prev_los = np.zeros(self.n, dtype=np.float64)
        self._prev_stamp = np.full(self.n, np.nan, dtype=np.float64)
        self._side = np.zeros(self.n, dtype=np.int8)
        #: Room for (row, circle) pairs in `batch_kernel.step_rows`, grown when a step needs more.
        self._pair_room = 64 * max(1, self.n)
        self._lists = _NeighbourLists(self.params, self.enlarge)

    def step(
        self,
        stamp: float,
        poses: npt.ArrayLike,
        goals: npt.ArrayLike,
        obstacles: npt.ArrayLike,
        others: npt.ArrayLike,
        self_index: npt.ArrayLike,
        goal_velocity: npt.ArrayLike | None = None,
        active: npt.ArrayLike | None = None,
        other_velocity: npt.ArrayLike | None = None,
    ) -> BatchDecision:
        """One guidance step of all rows at `stamp` (sim s).

        poses (N, 3) [x, y, θ]; goals (N, 2) each row's observed goal; obstacles (M, 3) raw
        static circles [x, y, radius]; others (P, 3) [x, y, radius] robots that count as
        obstacles; self_index (N,) each row's own index in `others` or −1; goal_velocity
        (N, 2) or None; active (N,) bool or None (all); other_velocity (P, 2) [vx, vy] m/s of
        `others` or None (fixed circles), as `Perception.neighbor_velocities`. Inactive rows
        keep their state.
        """
        n = self.n
        params = self.params
        pose = np.asarray(poses, dtype=np.float64)
        goal = np.asarray(goals, dtype=np.float64)
        if pose.shape != (n, 3) or goal.shape != (n, 2):
            raise InvalidPerceptionError(
                "poses/goals", f"expected ({n}, 3) and ({n}, 2), got {pose.shape}, {goal.shape}"
            )
        obs = _circles_array(obstacles, "obstacles")
        oth = _circles_array(others, "others")
        oth_v: FloatArray | None = None
        if other_velocity is not None and self._moving and len(oth):
            oth_v = np.asarray(other_velocity, dtype=np.float64)
            if oth_v.shape != (len(oth), 2):
                raise InvalidPerceptionError(
                    "other_velocity", f"expected ({len(oth)}, 2), got {oth_v.shape}"
                )
            if not np.isfinite(oth_v).all():
                raise InvalidPerceptionError("other_velocity", "non-finite velocity")
        # Contiguous: numba compiles (and caches) one version per array layout.
        own = np.ascontiguousarray(np.asarray(self_index, dtype=np.int64).reshape(-1))
        if own.shape != (n,):
            raise InvalidPerceptionError("self_index", f"expected ({n},), got {own.shape}")
        act = np.ones(n, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        if act.shape != (n,):
            raise InvalidPerceptionError("active", f"expected ({n},), got {act.shape}")
        x = pose[:, 0].copy()
        y = pose[:, 1].copy()
        heading = pose[:, 2].copy()
        finite = np.isfinite(x + y + heading + goal[:, 0] + goal[:, 1])
        if not np.all(finite | ~act) or not math.isfinite(stamp):
            raise InvalidPerceptionError("pose/goal/stamp", "non-finite value")
        if not finite.all():
            # Inactive rows may carry anything; keep it out of the arithmetic (and the grid).
            goal = goal.copy()
            for a in (x, y, heading, goal[:, 0], goal[:, 1]):
                a[~finite] = 0.0

        dx = goal[:, 0] - x
        dy = goal[:, 1] - y
        rng = np.hypot(dx, dy)
        los = np.arctan2(dy, dx)

        # λ̇ by differencing; eq. 11 (or 0) on a row's first step or when stamps do not advance.
        dt = stamp - self._prev_stamp
        fresh = dt > 0.0  # NaN (no previous sample) compares False
        los_rate = np.zeros(n, dtype=np.float64)
        if fresh.any():
            los_rate[fresh] = wrap_angle(los[fresh] - self._prev_los[fresh]) / dt[fresh]
        if goal_velocity is not None:
            gv = np.asarray(goal_velocity, dtype=np.float64)
            if gv.shape != (n, 2):
                raise InvalidPerceptionError("goal_velocity", f"expected ({n}, 2), got {gv.shape}")
            late = ~fresh & act
            if late.any():
                los_rate[late] = self._eq11_rate(
                    gv[late], rng[late], los[late], heading[late], late
                )
        los_rate[~act] = 0.0
        self._prev_los[act] = los[act]
        self._prev_stamp[act] = stamp

        theta_star = np.empty(n, dtype=np.float64)
        w = np.empty(n, dtype=np.float64)
        k = params.heading_gain
        for cls, idx in self._groups:
            if idx is None:
                theta_star[:], w[:] = cls.compute_array(
                    los, los_rate, heading, k, self._alpha, self._pn_gain
                )
            else:
                theta_star[idx], w[idx] = cls.compute_array(
                    los[idx], los_rate[idx], heading[idx], k, self._alpha[idx], self._pn_gain[idx]
                )

        captured = act & (rng <= params.capture_radius)
        live = act & ~captured
        mode = np.full(n, CODE_PURSUIT, dtype=np.int8)
        mode[captured] = CODE_CAPTURED
        mode[~act] = CODE_INACTIVE
        self._side[captured] = 0
        look_ahead = np.minimum(rng, params.sensing_range)

        has_velocity = oth_v is not None
        velocity = np.ascontiguousarray(oth_v) if oth_v is not None else np.zeros((len(oth), 2))
        committed = self._side.copy()
        kernel = _kernel()
        while True:
            pairs, code, plan_heading, plan_rate, side, factor, prow, pcol, pfam = kernel.step_rows(
                x,
                y,
                heading,
                theta_star,
                look_ahead,
                los,
                live,
                committed,
                self.speed,
                self.enlarge,
                self.max_rate,
                self.turn_room,
                obs,
                oth,
                velocity,
                *self._lists.get(kernel, x, y, obs, oth, own),
                self._moving,
                # Floats and C-ordered arrays only: numba compiles (for ~10 s) a version of
                # the kernel per argument type, an int from a scenario file included.
                float(params.detour_margin),
                float(params.heading_gain),
                0.5 * float(params.safety_margin),
                float(params.brake_horizon),
                self._pair_room,
            )
            if pairs <= self._pair_room:
                break
            self._pair_room = 2 * pairs  # the rows see more circles than last time
        context = _StepContext(
            x,
            y,
            heading,
            los,
            los_rate,
            theta_star.copy(),
            look_ahead,
            committed,
            self,
            (obs, oth, velocity if has_velocity else None),
            (prow[:pairs], pcol[:pairs], pfam[:pairs]),
        )
        self._side[:] = side
        avoid = code == kernel.AVOID
        mode[avoid] = CODE_AVOIDANCE
        theta_star[avoid] = plan_heading[avoid]
        w[avoid] = plan_rate[avoid]
        scalar = np.flatnonzero(code == kernel.SCALAR).tolist()
        if scalar:
            self._assess_rows(scalar, context, w, theta_star, mode)

        np.clip(w, -self.max_rate, self.max_rate, out=w)
        v = np.where(live, self.speed, 0.0)
        if self._moving:
            v *= factor
        w[~live] = 0.0
        detour = np.where(act, self._side, 0).astype(np.int8)
        return BatchDecision(
            v, w, mode, theta_star, rng, los, los_rate, detour, context, len(scalar)
        )

    def _eq11_rate(
        self, gv: FloatArray, r: FloatArray, los: FloatArray, heading: FloatArray, rows: BoolArray
    ) -> FloatArray:
        """Eq. 11's λ̇ for the given rows (the scalar `first_los_rate`, elementwise)."""
        goal_speed = np.hypot(gv[:, 0], gv[:, 1])
        goal_heading = np.arctan2(gv[:, 1], gv[:, 0])
        a_g = goal_heading - los
        a_r = heading - los
        num = goal_speed * np.sin(a_g) - self.speed[rows] * np.sin(a_r)
        safe = np.where(r > 0.0, r, 1.0)
        return np.where(r > 0.0, num / safe, 0.0)

    def _assess_rows(
        self,
        rows: list[int],
        context: _StepContext,
        w: FloatArray,
        theta_star: FloatArray,
        mode: npt.NDArray[np.int8],
    ) -> None:
        """The scalar avoidance decision for each row in `rows`, written into the arrays."""
        k = self.params.heading_gain
        circles = context.circles(rows)
        for i in rows:
            plan = context.assess(i, circles.get(i, [])).plan
            if plan is None:
                self._side[i] = 0
                continue
            self._side[i] = _SIDE_CODE[plan.side]
            mode[i] = CODE_AVOIDANCE
            theta_star[i] = plan.heading
            w[i] = plan_turn_rate(plan, float(context.heading[i]), k, float(self.max_rate[i]))


class _NeighbourLists:
    """Each row's candidate circles of both families (`batch_kernel.neighbour_lists`), built
    with a margin (`skin`, m) beyond the largest distance that can matter (sensing range +
    enlarged radius) and kept while the rows and the circles have moved less than the
    margin between them since: robots move a few cm per tick, so a list serves tens of
    ticks. A change of the circles' count, radii or the rows' own indices rebuilds."""

    SKIN_SHARE = 0.08
    """The margin as a share of the sensing range: 1.2 m at 15 m, about 50 ticks of two
    robots closing at 1.25 m/s each with dt = 0.01 s, for ~17 % more candidates."""

    def __init__(self, params: GuidanceParams, enlarge: FloatArray) -> None:
        self.skin = self.SKIN_SHARE * params.sensing_range
        self.reach = params.sensing_range + enlarge + self.skin + _SLACK
        self._built: list[tuple[Any, ...] | None] = [None, None]

    def get(
        self,
        kernel: ModuleType,
        x: FloatArray,
        y: FloatArray,
        obs: FloatArray,
        oth: FloatArray,
        own: IntArray,
    ) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """(obstacle starts, obstacle columns, robot starts, robot columns) for this step."""
        out: list[IntArray] = []
        for family, (circles, skip) in enumerate(((obs, None), (oth, own))):
            built = self._built[family]
            if built is None or not self._valid(kernel, built, x, y, circles, skip):
                mine = np.full(len(x), -1, dtype=np.int64) if skip is None else skip
                cell = float(self.reach.max() + (circles[:, 2].max() if len(circles) else 0.0))
                start, cols = kernel.neighbour_lists(x, y, self.reach, circles, mine, cell)
                built = (
                    x.copy(),
                    y.copy(),
                    circles.copy(),
                    None if skip is None else skip.copy(),
                    start,
                    cols,
                )
                self._built[family] = built
            out += [built[4], built[5]]
        return out[0], out[1], out[2], out[3]

    def _valid(
        self,
        kernel: ModuleType,
        built: tuple[Any, ...],
        x: FloatArray,
        y: FloatArray,
        circles: FloatArray,
        skip: IntArray | None,
    ) -> bool:
        """Whether the lists `built` from earlier positions still hold every candidate."""
        x0, y0, c0, skip0 = built[:4]
        if len(x0) != len(x) or c0.shape != circles.shape:
            return False
        if skip is not None and not np.array_equal(skip0, skip):
            return False
        return bool(kernel.moved_within(x, y, x0, y0, circles, c0, self.skin))


def load_kernel() -> None:
    """Compile `batch_kernel` (or load it from numba's cache) now rather than in the first
    `BatchPursuer.step`: one step of two robots with every kind of circle."""
    specs = [RobotSpec("a", "vpgl"), RobotSpec("b", "vpgl")]
    batch = BatchPursuer(specs, GuidanceParams(robot_avoidance="velocity"))
    poses = np.array([[0.0, 0.0, 0.0], [2.0, 0.1, math.pi]])
    batch.step(
        0.0,
        poses,
        np.array([[10.0, 0.0], [-10.0, 0.0]]),
        np.array([[5.0, 0.0, 1.0]]),
        np.column_stack([poses[:, :2], [0.3, 0.3]]),
        np.arange(2),
        other_velocity=np.array([[1.0, 0.0], [-1.0, 0.0]]),
    )


def grid_cell(params: GuidanceParams, enlarge: FloatArray, circles: FloatArray) -> float:
    """Grid cell size: no circle farther than this can matter (sensing range + max d_i)."""
    return float(params.sensing_range + enlarge.max() + circles[:, 2].max()) + 2.0 * _SLACK


__all__ = ["MODE_CAPTURED", "BatchDecision", "BatchPursuer", "load_kernel"]
