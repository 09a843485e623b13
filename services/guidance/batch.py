"""Guidance of N robots at once with numpy; decides as N scalar `Pursuer`s would.

The common path (range, LOS, λ̇, the law, and the test whether θ* may be blocked by any
circle) runs on arrays. Rows that may be blocked, or that are committed to a detour, go
through `avoidance_rows.plan_rows`, the scalar `avoidance.assess` on arrays; the few rows
it leaves (rare geometric cases) go through `assess` itself. The array test only has to be
conservative. Robots as obstacles are paired with the rows through a uniform grid (cell =
sensing range + the largest enlarged radius) when there are many, so the cost grows with
the neighbours in range rather than with N × P. A row's full `Decision` (polar diagram,
point A) is built on request by the scalar code from what the step saw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from services.guidance.avoidance import Assessment, Circle, assess, plan_turn_rate, turn_room
from services.guidance.avoidance_rows import (
    AVOID,
    SCALAR,
    VelocityBeams,
    plan_rows,
    plan_turn_rates,
)
from services.guidance.braking import contact_times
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
from services.guidance.velocity_obstacle import apexes, velocity_beams

IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: `BatchDecision.mode_code` values index `MODES`.
CODE_PURSUIT, CODE_AVOIDANCE, CODE_CAPTURED, CODE_INACTIVE = range(4)
_SIDE_CODE = {None: 0, LEFT: 1, RIGHT: -1}
_SIDE_NAME: dict[int, str | None] = {0: None, 1: LEFT, -1: RIGHT}
_MODE_NAMES = np.asarray(MODES)

# Slack of the array pre-filter (m): it must keep every circle the exact scalar test could
# find blocking; rounding differences are ~1e-15 of the coordinates.
_SLACK = 1e-6
# Above this many row × circle pairs, pair through the grid instead of a dense matrix.
_DENSE_LIMIT = 200_000
# Largest grid (cells) indexed through a table rather than by binary search.
_CELL_TABLE_LIMIT = 1_000_000


def _circles_array(a: npt.ArrayLike, what: str) -> FloatArray:
    arr = np.array(a, dtype=np.float64, copy=True)
    if arr.size == 0:
        return np.zeros((0, 3), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidPerceptionError(what, f"expected shape (K, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidPerceptionError(what, "non-finite circle")
    return arr


def grid_pairs(
    px: FloatArray, py: FloatArray, qx: FloatArray, qy: FloatArray, cell: float
) -> tuple[IntArray, IntArray]:
    """All (row, col) pairs of points p and q in the same or adjacent grid cells of size
    `cell`: a superset of the pairs closer than `cell`."""
    pi = np.floor(px / cell).astype(np.int64)
    pj = np.floor(py / cell).astype(np.int64)
    qi = np.floor(qx / cell).astype(np.int64)
    qj = np.floor(qy / cell).astype(np.int64)
    i0 = min(int(pi.min()), int(qi.min())) - 1
    j0 = min(int(pj.min()), int(qj.min())) - 1
    width = max(int(pj.max()), int(qj.max())) - j0 + 2
    qkey = (qi - i0) * width + (qj - j0)
    order = np.argsort(qkey, kind="stable")
    skey = qkey[order]
    pkey = (pi - i0) * width + (pj - j0)
    offsets = np.array([di * width + dj for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    keys = (pkey[None, :] + offsets[:, None]).ravel()
    cells = (max(int(pi.max()), int(qi.max())) - i0 + 2) * width
    if cells <= _CELL_TABLE_LIMIT:
        # A table of each cell's first point and count: O(1) per look-up.
        counts_in = np.bincount(skey, minlength=cells)
        starts_in = np.cumsum(counts_in) - counts_in
        lo = starts_in[keys]
        counts = counts_in[keys]
    else:  # very sparse points over a huge area: binary search instead
        lo = np.searchsorted(skey, keys, "left")
        counts = np.searchsorted(skey, keys, "right") - lo
    total = int(counts.sum())
    rows = np.repeat(np.tile(np.arange(len(px)), len(offsets)), counts)
    first = np.cumsum(counts) - counts
    pos = np.arange(total) - np.repeat(first - lo, counts)
    return rows, order[pos]


def dense_pairs(
    x: FloatArray, y: FloatArray, circles: FloatArray, reach: FloatArray
) -> tuple[IntArray, IntArray]:
    """(row, col) pairs with |c_col − p_row| ≤ reach_row, conservatively, without building
    the (N, K) difference arrays: |c − p|² = |c|² − 2 p·c + |p|² (one matrix product)."""
    p2 = x * x + y * y
    c2 = circles[:, 0] * circles[:, 0] + circles[:, 1] * circles[:, 1]
    g = np.column_stack((x, y)) @ circles[:, :2].T
    g *= -2.0
    g += c2[None, :]
    # The expansion loses ~1e-16 of |p|² + |c|²; the slack keeps the test conservative.
    bound = reach * reach - p2 + 1e-9 * (p2 + float(c2.max()) + 1.0)
    rows, cols = np.nonzero(g <= bound[:, None])
    return rows.astype(np.int64), cols.astype(np.int64)


def _may_block(
    dx: FloatArray,
    dy: FloatArray,
    d: FloatArray,
    r2: FloatArray,
    cos_t: FloatArray,
    sin_t: FloatArray,
) -> BoolArray:
    """Conservatively, whether a circle's beam may contain θ* or the robot may be inside it.
    dx, dy: circle centre minus robot (m); d enlarged radius (m); r2 = dx² + dy².

    θ* lies in the beam of a circle at range r > d iff the circle's centre projects ahead
    (dx cos θ* + dy sin θ* > 0) within d of the ray (|dy cos θ* − dx sin θ*| ≤ d): no trig.
    """
    along = dx * cos_t + dy * sin_t
    across = np.abs(dy * cos_t - dx * sin_t)
    ds = d + _SLACK
    hit: BoolArray = ((along > -_SLACK) & (across <= ds)) | (r2 <= ds * ds)
    return hit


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
    """One family of circles (static obstacles, or robots) and the (row, col) pairs of rows
    and the circles that may be nearer than the row's look-ahead, with the circle centre
    minus the robot (dx, dy, m) and the enlarged radius d (m) of each pair, computed as
    `Pursuer` computes them."""

    def __init__(
        self,
        circles: FloatArray,
        rows: IntArray | None = None,
        cols: IntArray | None = None,
        dx: FloatArray | None = None,
        dy: FloatArray | None = None,
        d: FloatArray | None = None,
        velocity: FloatArray | None = None,
    ) -> None:
        empty_i = np.zeros(0, dtype=np.int64)
        empty_f = np.zeros(0, dtype=np.float64)
        self.circles = circles
        self.rows = empty_i if rows is None else rows
        self.cols = empty_i if cols is None else cols
        self.dx = empty_f if dx is None else dx
        self.dy = empty_f if dy is None else dy
        self.d = empty_f if d is None else d
        #: (K, 2) the circles' velocities (m/s), None for fixed circles.
        self.velocity = velocity
        n = len(self.rows)
        #: Per pair: the circle's velocity (m/s), whether its beam is a velocity obstacle
        #: (`velocity_obstacle`) and that beam's direction and half-width (rad).
        self.vx = np.zeros(n)
        self.vy = np.zeros(n)
        self.vo = np.zeros(n, dtype=bool)
        self.vo_lam = np.zeros(n)
        self.vo_beta = np.zeros(n)
        self._by_row: tuple[IntArray, IntArray] | None = None

    def sorted_pairs(self) -> tuple[IntArray, IntArray]:
        """(rows, cols) sorted by row, then by the family's order."""
        if self._by_row is None:
            order = np.argsort(self.rows * max(1, len(self.circles)) + self.cols)
            self._by_row = (self.rows[order], self.cols[order])
        return self._by_row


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
        sets: tuple[_CircleSet, _CircleSet],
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
        self.sets = sets

    def pairs(
        self, wanted: BoolArray
    ) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, VelocityBeams]:
        """(row, dx, dy, d, velocity-obstacle beams) of the wanted rows' pairs, sorted by row,
        static obstacles before robots, each family in its order: the order `Pursuer` lists a
        robot's circles."""
        parts = []
        span = max(len(cs.circles) for cs in self.sets)
        for family, cs in enumerate(self.sets):
            keep = np.flatnonzero(wanted[cs.rows])
            parts.append((cs.rows[keep], cs.cols[keep] + family * span, keep, cs))
        rows = np.concatenate([p[0] for p in parts])
        # One integer key (row, family, column): unique, so any sort gives the same order.
        order = np.argsort(rows * (2 * span) + np.concatenate([p[1] for p in parts]))
        dx = np.concatenate([p[3].dx[p[2]] for p in parts])[order]
        dy = np.concatenate([p[3].dy[p[2]] for p in parts])[order]
        d = np.concatenate([p[3].d[p[2]] for p in parts])[order]
        vo = VelocityBeams(
            np.concatenate([p[3].vo[p[2]] for p in parts])[order],
            np.concatenate([p[3].vo_lam[p[2]] for p in parts])[order],
            np.concatenate([p[3].vo_beta[p[2]] for p in parts])[order],
        )
        return rows[order], dx, dy, d, vo

    def circles(self, rows: Sequence[int]) -> dict[int, list[Circle]]:
        """Each row's enlarged circles (x, y, d) that may matter, static obstacles first."""
        idx = np.unique(np.asarray(rows, dtype=np.int64))
        enlarge = self.pursuer.enlarge
        out: dict[int, list[Circle]] = {}
        for cs in self.sets:
            prow, pcol = cs.sorted_pairs()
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
        own = np.asarray(self_index, dtype=np.int64).reshape(-1)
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

        flagged, sets = self._prefilter(
            x, y, heading, theta_star, look_ahead, obs, oth, oth_v, own, live
        )
        context = _StepContext(
            x,
            y,
            heading,
            los,
            los_rate,
            theta_star.copy(),
            look_ahead,
            self._side.copy(),
            self,
            sets,
        )
        exact = live & (flagged | (self._side != 0))
        scalar_rows = 0
        if exact.any():
            scalar_rows = self._avoid(exact, context, w, theta_star, mode)

        np.clip(w, -self.max_rate, self.max_rate, out=w)
        v = np.where(live, self.speed, 0.0)
        if self._moving:
            self._brake(v, live, x, y, heading, sets)
        w[~live] = 0.0
        detour = np.where(act, self._side, 0).astype(np.int8)
        return BatchDecision(
            v, w, mode, theta_star, rng, los, los_rate, detour, context, scalar_rows
        )

    def _avoid(
        self,
        exact: BoolArray,
        context: _StepContext,
        w: FloatArray,
        theta_star: FloatArray,
        mode: npt.NDArray[np.int8],
    ) -> int:
        """The avoidance decision of the `exact` rows, written into the arrays and the
        committed sides; returns how many rows the scalar `assess` decided."""
        rows = np.flatnonzero(exact)
        prow, dx, dy, d, vo = context.pairs(exact)
        rank = np.cumsum(exact) - 1
        heading = context.heading[rows]
        plans = plan_rows(
            rank[prow],
            dx,
            dy,
            d,
            heading,
            self.speed[rows],
            context.los[rows],
            context.los_rate[rows],
            context.theta_star[rows],
            context.look_ahead[rows],
            context.side[rows],
            self.params.detour_margin,
            self.turn_room[rows],
            vo,
        )
        self._side[rows] = plans.side
        avoid = plans.code == AVOID
        if avoid.any():
            rates = plan_turn_rates(plans, heading, self.params.heading_gain, self.max_rate[rows])
            sel = rows[avoid]
            mode[sel] = CODE_AVOIDANCE
            theta_star[sel] = plans.heading[avoid]
            w[sel] = rates[avoid]
        scalar = rows[plans.code == SCALAR].tolist()
        if scalar:
            self._assess_rows(scalar, context, w, theta_star, mode)
        return len(scalar)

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

    def _prefilter(
        self,
        x: FloatArray,
        y: FloatArray,
        heading: FloatArray,
        theta_star: FloatArray,
        look_ahead: FloatArray,
        obs: FloatArray,
        oth: FloatArray,
        oth_v: FloatArray | None,
        own: IntArray,
        live: BoolArray,
    ) -> tuple[BoolArray, tuple[_CircleSet, _CircleSet]]:
        """Rows that may be blocked (or inside a circle), and the circles each row may see."""
        flagged = np.zeros(self.n, dtype=bool)
        if not live.any() or (len(obs) == 0 and len(oth) == 0):
            return flagged, (_CircleSet(obs), _CircleSet(oth, velocity=oth_v))
        cos_t = np.cos(theta_star)
        sin_t = np.sin(theta_star)
        static = self._scan(obs, None, x, y, cos_t, sin_t, look_ahead, flagged)
        robots = self._scan(oth, own, x, y, cos_t, sin_t, look_ahead, flagged)
        if oth_v is not None:
            self._velocity_beams(robots, oth_v, heading, theta_star, flagged)
        return flagged & live, (static, robots)

    def _velocity_beams(
        self,
        cs: _CircleSet,
        velocity: FloatArray,
        heading: FloatArray,
        theta_star: FloatArray,
        flagged: BoolArray,
    ) -> None:
        """Give `cs` its circles' `velocity` (K, 2) m/s and the velocity-obstacle beams of its
        moving circles' pairs (outside the circle); OR the rows whose θ* one of them may
        contain into `flagged`."""
        cs.velocity = velocity
        cs.vx = velocity[cs.cols, 0]
        cs.vy = velocity[cs.cols, 1]
        r = np.hypot(cs.dx, cs.dy)
        sel = np.flatnonzero(((cs.vx != 0.0) | (cs.vy != 0.0)) & (r > cs.d))
        if len(sel) == 0:
            cs.vo = np.zeros(len(cs.rows), dtype=bool)
            return
        rows = cs.rows[sel]
        speed = self.speed[rows]
        ax, ay = apexes(cs.vx[sel], cs.vy[sel], heading[rows], speed)
        lam0 = np.arctan2(cs.dy[sel], cs.dx[sel])
        beta0 = np.arcsin(cs.d[sel] / r[sel])
        lam, beta, used = velocity_beams(lam0, beta0, ax, ay, speed)
        n = len(cs.rows)
        cs.vo = np.zeros(n, dtype=bool)
        cs.vo[sel] = used
        cs.vo_lam = np.zeros(n)
        cs.vo_lam[sel] = lam
        cs.vo_beta = np.zeros(n)
        cs.vo_beta[sel] = beta
        hit = used & (np.abs(wrap_angle(theta_star[rows] - lam)) <= beta + _SLACK)
        flagged[rows[hit]] = True

    def _brake(
        self,
        v: FloatArray,
        live: BoolArray,
        x: FloatArray,
        y: FloatArray,
        heading: FloatArray,
        sets: tuple[_CircleSet, _CircleSet],
    ) -> None:
        """`Pursuer`'s braking before contact (`braking.brake_factor`), for every live row
        with circles near, written into v."""
        p = self.params
        shrink = 0.5 * p.safety_margin
        horizon = p.brake_horizon
        cos_h = np.cos(heading)
        sin_h = np.sin(heading)
        for cs in sets:
            if len(cs.rows) == 0:
                continue
            rows = cs.rows
            ux = self.speed[rows] * cos_h[rows]
            uy = self.speed[rows] * sin_h[rows]
            if cs.velocity is not None:
                ux = ux - cs.vx
                uy = uy - cs.vy
            t = contact_times(cs.dx, cs.dy, cs.d - shrink, ux, uy)
            soon = np.flatnonzero((t < horizon) & live[rows])
            if len(soon):
                factor = np.ones(self.n)
                np.minimum.at(factor, rows[soon], t[soon] / horizon)
                v *= factor

    def _scan(
        self,
        circles: FloatArray,
        own: IntArray | None,
        x: FloatArray,
        y: FloatArray,
        cos_t: FloatArray,
        sin_t: FloatArray,
        look_ahead: FloatArray,
        flagged: BoolArray,
    ) -> _CircleSet:
        """Test one family of circles against every row (dense or through the grid), OR the
        rows that may be blocked into `flagged`; `own` drops each row's own robot."""
        k = len(circles)
        if k == 0:
            return _CircleSet(circles)
        if self.n * k <= _DENSE_LIMIT:
            # Rows' reach: the look-ahead plus the largest enlarged radius of the family.
            reach = look_ahead + self.enlarge + float(circles[:, 2].max()) + _SLACK
            rows, cols = dense_pairs(x, y, circles, reach)
        else:
            cell = grid_cell(self.params, self.enlarge, circles)
            rows, cols = grid_pairs(x, y, circles[:, 0], circles[:, 1], cell)
        dx = circles[cols, 0] - x[rows]
        dy = circles[cols, 1] - y[rows]
        d = circles[cols, 2] + self.enlarge[rows]
        r2 = dx * dx + dy * dy
        reach = look_ahead[rows] + d + _SLACK
        near = r2 <= reach * reach
        if own is not None:
            near &= cols != own[rows]
        keep = np.flatnonzero(near)
        rows, cols, dx, dy, d, r2 = rows[keep], cols[keep], dx[keep], dy[keep], d[keep], r2[keep]
        hit = _may_block(dx, dy, d, r2, cos_t[rows], sin_t[rows])
        flagged[rows[hit]] = True
        return _CircleSet(circles, rows, cols, dx, dy, d)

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


def grid_cell(params: GuidanceParams, enlarge: FloatArray, circles: FloatArray) -> float:
    """Grid cell size: no circle farther than this can matter (sensing range + max d_i)."""
    return float(params.sensing_range + enlarge.max() + circles[:, 2].max()) + 2.0 * _SLACK


__all__ = ["MODE_CAPTURED", "BatchDecision", "BatchPursuer", "grid_pairs"]
