"""Guidance of N robots at once; decides as N scalar `Pursuer`s would.

A step is one call of the compiled `batch_kernel.step`, row by row: the inputs checked, range,
LOS, λ̇ and the law; then each row's candidate circles from neighbour lists (built through a
uniform grid and kept over the ticks in which nothing moved farther than their margin, so the
cost grows with the neighbours in range rather than with N × P), the conservative test whether
θ* may be blocked, the velocity obstacles, the braking, and `avoidance.assess` compiled
(`batch_kernel._plan`) for the rows that may be blocked. Here only the arguments are shaped
and the lists rebuilt when the kernel asks. A row's full `Decision` (blocked sectors, point A)
is built on request, many rows in one compiled call (`batch_kernel.statuses`) from what the
step saw.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from services.guidance.avoidance import turn_room
from services.guidance.errors import InvalidPerceptionError
from services.guidance.geometry import FloatArray
from services.guidance.laws import law_class, make_law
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
SIDE_NAME: dict[int, str | None] = {0: None, 1: LEFT, -1: RIGHT}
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
    return arr  # `batch_kernel.step` checks that it is finite


class BatchDecision:
    """Outputs of one `BatchPursuer.step` for N rows; `decision(i)` builds row i's full
    `Decision` (blocked sectors, detour, waypoint) on request.

    Arrays (N,): v m/s, w rad/s, mode_code (index into `MODES`), theta_star rad, range m,
    los rad, los_rate rad/s, detour_code (+1 left, −1 right, 0 none). Inactive rows: v = w = 0,
    mode 'inactive', los_rate 0.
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
    ) -> None:
        self.v = v
        self.w = w
        self.mode_code = mode_code
        self.theta_star = theta_star
        self.range = range_
        self.los = los
        self.los_rate = los_rate
        self.detour_code = detour_code
        self._context = context
        self._done: dict[int, Decision] = {}

    @property
    def mode(self) -> npt.NDArray[np.str_]:
        """Mode names (N,): 'pursuit' | 'avoidance' | 'captured' | 'inactive'."""
        return _MODE_NAMES[self.mode_code]

    def __len__(self) -> int:
        return len(self.v)

    def decision(self, i: int) -> Decision:
        """Row i as the `Decision` a scalar `Pursuer` would have returned."""
        return self.decisions([i])[0]

    def decisions(self, rows: Sequence[int]) -> list[Decision]:
        """`decision` of each of `rows`, their blocked sectors and points A made in one call
        of the compiled `batch_kernel.statuses` (from what the step saw, as
        `avoidance.assess` makes them; tested against it)."""
        want = np.ascontiguousarray(np.asarray(rows, dtype=np.int64).reshape(-1))
        if want.size and (want.min() < 0 or want.max() >= len(self.v)):
            raise IndexError(f"rows out of 0..{len(self.v) - 1}")
        offsets, sectors, waypoint = self._context.statuses(want, self.mode_code)
        bounds = offsets.tolist()
        starts, ends = sectors.tolist() if sectors.size else ([], [])
        wx, wy = waypoint.tolist()
        v, w, ts = self.v[want].tolist(), self.w[want].tolist(), self.theta_star[want].tolist()
        r, los = self.range[want].tolist(), self.los[want].tolist()
        rate = self.los_rate[want].tolist()
        codes, sides = self.mode_code[want].tolist(), self.detour_code[want].tolist()
        out = []
        for a in range(len(want)):
            lo, hi = bounds[a], bounds[a + 1]
            blocked = tuple(zip(starts[lo:hi], ends[lo:hi], strict=True))
            avoiding = codes[a] == CODE_AVOIDANCE
            side = SIDE_NAME[sides[a]] if avoiding else None
            point = (wx[a], wy[a]) if avoiding and not math.isnan(wx[a]) else None
            mode = MODES[codes[a]]
            out.append(
                Decision(v[a], w[a], mode, ts[a], side, point, r[a], los[a], rate[a], blocked)
            )
        return out

    def brief(self, i: int) -> Decision:
        """Row i's command, mode, detour side and LOS as a `Decision` without its blocked
        sectors and point A (those `decision(i)` makes)."""
        code = int(self.mode_code[i])
        side = SIDE_NAME[int(self.detour_code[i])] if code == CODE_AVOIDANCE else None
        return Decision(
            float(self.v[i]), float(self.w[i]), MODES[code], float(self.theta_star[i]), side,
            None, float(self.range[i]), float(self.los[i]), float(self.los_rate[i]), (),
        )  # fmt: skip

    def deferred(self, i: int) -> DeferredDecision:
        """A call that gives `decision(i)` later (`make_together` makes many at once)."""
        return DeferredDecision(self, i)

    def _made(self, i: int) -> Decision:
        if i not in self._done:
            self._done[i] = self.decisions([i])[0]
        return self._done[i]


class DeferredDecision:
    """Row `row`'s full Decision of a step, made when called (`BatchDecision.deferred`)."""

    __slots__ = ("batch", "row")

    def __init__(self, batch: BatchDecision, row: int) -> None:
        self.batch = batch
        self.row = row

    def __call__(self) -> Decision:
        return self.batch._made(self.row)


def make_together(calls: Iterable[object]) -> None:
    """Make the decisions of the `DeferredDecision`s among `calls` before they are called:
    one `BatchDecision.decisions` call per step (other calls are left alone)."""
    by_step: dict[int, tuple[BatchDecision, list[int]]] = {}
    for call in calls:
        if isinstance(call, DeferredDecision) and call.row not in call.batch._done:
            by_step.setdefault(id(call.batch), (call.batch, []))[1].append(call.row)
    for batch, rows in by_step.values():
        batch._done.update(zip(rows, batch.decisions(rows), strict=True))


class _StepContext:
    """What one step saw, kept so that rows' full decisions (`BatchDecision.decisions`) can
    be made after the step: per row (N,) the position, heading, LOS, λ̇, the law's θ*, the
    look-ahead and the committed side before the step; the circles (static obstacles,
    robots and the robots' velocities, zero for fixed circles) and the (row, column,
    family) pairs of `batch_kernel.step`."""

    def __init__(
        self,
        out: FloatArray,
        side: npt.NDArray[np.int8],
        pursuer: BatchPursuer,
        families: tuple[FloatArray, FloatArray, FloatArray],
        pairs: IntArray,
    ) -> None:
        self.out = out
        self.side = side
        self.pursuer = pursuer
        self.families = families
        self.pairs = pairs

    def statuses(
        self, want: IntArray, mode: npt.NDArray[np.int8]
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """`batch_kernel.statuses` of rows `want`."""
        out, p = self.out, self.pursuer
        obstacles, others, velocity = self.families
        return _kernel().statuses(
            want,
            out[6],
            out[7],
            out[8],
            p.speed,
            out[4],
            out[5],
            out[9],
            out[10],
            self.side,
            mode,
            p.enlarge,
            p.turn_room,
            obstacles,
            others,
            velocity,
            self.pairs,
            p._moving,
            float(p.params.detour_margin),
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
        alpha = [s.alpha if law_class(s.law).name == "dpgl" else 0.0 for s in specs]
        #: The kernel's per-row constants (6, N): speed, enlarge, max turn rate, turn room,
        #: α₀ (0 but for DPGL: VPGL is DPGL's expression with α₀ = 0, which rounds alike),
        #: PN gain; and the law code (1: PN).
        self._rows = np.ascontiguousarray(
            [self.speed, self.enlarge, self.max_rate, self.turn_room, alpha, [params.pn_gain] * n],
            dtype=np.float64,
        ).reshape(6, n)
        self._law = np.array([law_class(s.law).name == "pn" for s in specs], dtype=np.int8)
        self._moving = params.robot_avoidance == "velocity"
        self._all_active = np.ones(n, dtype=np.bool_)
        self._no_goal_velocity = np.zeros((n, 2))
        #: `batch_kernel.step`'s params; [8:11] are set per step.
        self._kernel_params = np.array(
            [
                params.capture_radius,
                params.sensing_range,
                params.detour_margin,
                params.heading_gain,
                0.5 * params.safety_margin,
                params.brake_horizon,
                _NeighbourLists.SKIN_SHARE * params.sensing_range,
                1.0 if self._moving else 0.0,
                0.0,
                0.0,
                0.0,
            ],
            dtype=np.float64,
        )
        self.reset()

    def reset(self) -> None:
        """Forget every row's LOS history and detour commitment."""
        self._prev_los = np.zeros(self.n, dtype=np.float64)
        self._prev_stamp = np.full(self.n, np.nan, dtype=np.float64)
        self._side = np.zeros(self.n, dtype=np.int8)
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
        # C-ordered float64 (int64, bool) arrays only: numba compiles (for ~10 s) a version
        # of the kernel per argument type.
        pose = np.ascontiguousarray(poses, dtype=np.float64)
        goal = np.ascontiguousarray(goals, dtype=np.float64)
        if pose.shape != (n, 3) or goal.shape != (n, 2):
            raise InvalidPerceptionError(
                "poses/goals", f"expected ({n}, 3) and ({n}, 2), got {pose.shape}, {goal.shape}"
            )
        obs = _circles_array(obstacles, "obstacles")
        oth = _circles_array(others, "others")
        if other_velocity is not None and self._moving and len(oth):
            velocity = np.ascontiguousarray(other_velocity, dtype=np.float64)
            if velocity.shape != (len(oth), 2):
                raise InvalidPerceptionError(
                    "other_velocity", f"expected ({len(oth)}, 2), got {velocity.shape}"
                )
        else:
            velocity = np.zeros((len(oth), 2))
        own = np.ascontiguousarray(np.asarray(self_index, dtype=np.int64).reshape(-1))
        if own.shape != (n,):
            raise InvalidPerceptionError("self_index", f"expected ({n},), got {own.shape}")
        if active is None:
            act = self._all_active
        else:
            act = np.ascontiguousarray(active, dtype=np.bool_)
            if act.shape != (n,):
                raise InvalidPerceptionError("active", f"expected ({n},), got {act.shape}")
        params = self._kernel_params
        if goal_velocity is None:
            gv = self._no_goal_velocity
            params[8] = 0.0
        else:
            gv = np.ascontiguousarray(goal_velocity, dtype=np.float64)
            if gv.shape != (n, 2):
                raise InvalidPerceptionError("goal_velocity", f"expected ({n}, 2), got {gv.shape}")
            params[8] = 1.0
        kernel = _kernel()
        lists = self._lists
        while True:
            params[9:11] = lists.built
            status, out, codes, pairs = kernel.step(
                float(stamp),
                pose,
                goal,
                gv,
                act,
                obs,
                oth,
                velocity,
                own,
                self._rows,
                self._law,
                self._prev_los,
                self._prev_stamp,
                self._side,
                params,
                *lists.arrays,
            )
            if status < kernel.REBUILD:
                break
            if status < kernel.BAD_OBSTACLES:
                lists.build(kernel, status - kernel.REBUILD, out[6], out[7], obs, oth, own)
                continue
            raise InvalidPerceptionError(*kernel.BAD[status])
        context = _StepContext(out, codes[2], self, (obs, oth, velocity), pairs)
        return BatchDecision(
            out[0], out[1], codes[0], out[2], out[3], out[4], out[5], codes[1], context
        )


class _NeighbourLists:
    """Each row's candidate circles of both families (`batch_kernel.neighbour_lists`), built
    with a margin (`skin`, m) beyond the largest distance that can matter (sensing range +
    enlarged radius) and kept while the rows and the circles have moved less than the
    margin between them since (`batch_kernel.step` checks that first): robots move a few
    cm per tick, so a list serves tens of ticks. A change of the circles' count, radii or
    the rows' own indices rebuilds."""

    SKIN_SHARE = 0.08
    """The margin as a share of the sensing range: 1.2 m at 15 m, about 50 ticks of two
    robots closing at 1.25 m/s each with dt = 0.01 s, for ~17 % more candidates."""

    def __init__(self, params: GuidanceParams, enlarge: FloatArray) -> None:
        self.skin = self.SKIN_SHARE * params.sensing_range
        self.reach = params.sensing_range + enlarge + self.skin + _SLACK
        n = len(enlarge)
        empty = np.zeros(0)
        nowhere = np.zeros((0, 3))
        starts = np.zeros(n + 1, dtype=np.int64)
        cols = np.zeros(0, dtype=np.int64)
        #: Per family (static obstacles, robots): (x, y of the rows, circles, own indices
        #: (robots only), start, cols) of the last build, or None.
        self._built: list[tuple[Any, ...] | None] = [None, None]
        #: A family's arguments before its first build.
        self._empty = (empty, empty, nowhere, np.zeros(n, dtype=np.int64), starts, cols)
        #: `batch_kernel.step`'s list arguments, and whether each family's were built.
        self.arrays: tuple[Any, ...] = (*self._empty[:3], *self._empty[4:], *self._empty)
        self.built = (0.0, 0.0)

    def build(
        self,
        kernel: ModuleType,
        families: int,
        x: FloatArray,
        y: FloatArray,
        obs: FloatArray,
        oth: FloatArray,
        own: IntArray,
    ) -> None:
        """Build the lists of the families in the bits of `families` (1: static obstacles,
        2: robots) for rows at (x, y) m."""
        for family, (circles, skip) in enumerate(((obs, None), (oth, own))):
            if not families & (1 << family):
                continue
            mine = np.full(len(x), -1, dtype=np.int64) if skip is None else skip
            if len(x):
                cell = float(self.reach.max() + (circles[:, 2].max() if len(circles) else 0.0))
                start, cols = kernel.neighbour_lists(x, y, self.reach, circles, mine, cell)
            else:  # no rows: nothing to list (and no reach to size a grid by)
                start, cols = np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int64)
            self._built[family] = (
                x.copy(),
                y.copy(),
                circles.copy(),
                None if skip is None else skip.copy(),
                start,
                cols,
            )
        o, r = self._built
        e = self._empty
        self.arrays = (
            *(e[:3] + e[4:] if o is None else (*o[:3], *o[4:])),
            *(e if r is None else r),
        )
        self.built = (0.0 if o is None else 1.0, 0.0 if r is None else 1.0)


def load_kernel() -> None:
    """Compile `batch_kernel` (or load it from numba's cache) now rather than in the first
    `BatchPursuer.step` and the first full decision: one step of two robots with every kind
    of circle, and their decisions."""
    specs = [RobotSpec("a", "vpgl"), RobotSpec("b", "vpgl")]
    batch = BatchPursuer(specs, GuidanceParams(robot_avoidance="velocity"))
    poses = np.array([[0.0, 0.0, 0.0], [2.0, 0.1, math.pi]])
    out = batch.step(
        0.0,
        poses,
        np.array([[10.0, 0.0], [-10.0, 0.0]]),
        np.array([[5.0, 0.0, 1.0]]),
        np.column_stack([poses[:, :2], [0.3, 0.3]]),
        np.arange(2),
        other_velocity=np.array([[1.0, 0.0], [-1.0, 0.0]]),
    )
    out.decisions([0, 1])


__all__ = [
    "MODE_CAPTURED",
    "BatchDecision",
    "BatchPursuer",
    "DeferredDecision",
    "load_kernel",
    "make_together",
]
