"""Avoidance mode of docs/METHOD.md §3 for many robots at once: `avoidance.assess` on numpy arrays.

`plan_rows` takes every (row, circle) pair of the rows that may be blocked and returns what
`assess` would decide for each row: pursuit, or avoidance with its heading θ*, feed-forward
rate, detour side and turning sense. All rows are handled together: beams (λ_i, β_i =
asin(d_i/r_i), l_i) for all pairs, the blocking beam per row, the merge of overlapping beams
into sectors per row (a sort by start angle within each row and a segmented running maximum
of the ends, with the wrap-around at 2π), the sector holding θ*, eq. 45 with the committed
side, point A's direction and the turning sense.

The arithmetic is the scalar code's, operation for operation, so the results agree to
rounding (numpy's and `math`'s elementary functions may differ in the last bit). Two rare
cases are left to the scalar `assess` (code `SCALAR`): blocked sectors covering the whole
circle, and a committed edge that itself lies in the escape half (the free-direction search
of H).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from services.guidance.geometry import HALF_PI, PI, TWO_PI, FloatArray, wrap_angle

IntArray = npt.NDArray[np.int64]
CodeArray = npt.NDArray[np.int8]
BoolArray = npt.NDArray[np.bool_]

#: `RowPlans.code` values.
PURSUE, AVOID, SCALAR = 0, 1, 2


class VelocityBeams(NamedTuple):
    """Per pair (P,): whether the circle's beam is a moving neighbour's velocity obstacle
    (`velocity_obstacle`), and that beam's direction and half-width (rad)."""

    used: BoolArray
    direction: FloatArray
    half_width: FloatArray


class RowPlans(NamedTuple):
    """Per row (R,): code (`PURSUE` | `AVOID` | `SCALAR`); for `AVOID` rows the plan's
    heading θ* (rad), heading_rate (rad/s), side (+1 left, −1 right) and turn (+1 ccw, −1 cw,
    0 the shorter way), as `avoidance.AvoidancePlan` holds them."""

    code: CodeArray
    heading: FloatArray
    heading_rate: FloatArray
    side: CodeArray
    turn: CodeArray


def _starts(seg: IntArray) -> IntArray:
    """Indices where a non-decreasing segment id array begins a new segment."""
    if len(seg) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.concatenate(([True], seg[1:] != seg[:-1])))


def _running_max(values: FloatArray, seg: IntArray) -> FloatArray:
    """Inclusive running maximum of `values` within each segment of sorted `seg` (a
    segmented Hillis–Steele scan: log2 of the longest segment passes)."""
    out = values.copy()
    n = len(out)
    k = 1
    while k < n:
        same = seg[k:] == seg[:-k]
        if not same.any():
            break
        shifted = np.maximum(out[k:], out[:-k])
        out[k:] = np.where(same, shifted, out[k:])
        k *= 2
    return out


def _in_arc(angle: FloatArray, start: FloatArray, width: FloatArray) -> BoolArray:
    """`geometry.angle_in_arc` elementwise."""
    return np.mod(angle - start, TWO_PI) <= width


def _nearest_swept(
    heading: FloatArray,
    turn: FloatArray,
    bseg: IntArray,
    bstarts: IntArray,
    lo: FloatArray,
    width2: FloatArray,
    free: FloatArray,
    near: FloatArray,
) -> FloatArray:
    """`avoidance._nearest_swept` per row: the free distance of the nearest beam within
    `near` that turning by `turn` from `heading` sweeps (inf when none). Beams are grouped by
    row (`bseg`, segment starts `bstarts`, one segment per row)."""
    start = np.where(turn >= 0.0, heading, heading + turn)
    width = np.where(turn >= 0.0, turn, -turn)
    start = wrap_angle(start)
    s = start[bseg]
    swept = _in_arc(lo, s, width[bseg]) | _in_arc(s, lo, width2)
    masked = np.where(swept & (free < near[bseg]), free, np.inf)
    return np.minimum.reduceat(masked, bstarts)


def plan_rows(
    seg: IntArray,
    dx: FloatArray,
    dy: FloatArray,
    d: FloatArray,
    heading: FloatArray,
    speed: FloatArray,
    los: FloatArray,
    los_rate: FloatArray,
    theta_star: FloatArray,
    look_ahead: FloatArray,
    committed: CodeArray,
    margin: float,
    turn_room: FloatArray,
    vo: VelocityBeams | None = None,
) -> RowPlans:
    """What `assess` decides for R rows.

    Pairs (P,): seg the row (0..R−1, non-decreasing; within a row, in the order the scalar
    pursuer lists the row's circles), dx, dy the circle centre minus the robot (m), d the
    enlarged radius (m). Rows (R,): heading θ, speed v, los λ, los_rate λ̇, theta_star the
    law's θ*, look_ahead L, committed side (+1, −1, 0), turn_room (m); margin (rad) is
    `detour_margin`; vo the pairs' velocity-obstacle beams, or None (all fixed circles).
    """
    n_rows = len(heading)
    code = np.zeros(n_rows, dtype=np.int8)
    plan_heading = theta_star.copy()
    plan_rate = np.zeros(n_rows, dtype=np.float64)
    side = np.zeros(n_rows, dtype=np.int8)
    turn = np.zeros(n_rows, dtype=np.int8)
    if len(seg) == 0:
        return RowPlans(code, plan_heading, plan_rate, side, turn)

    # diagram_at: circles nearer than the look-ahead; inside one (r ≤ d), escape_plan: steer
    # straight away from the centre of the deepest (the first on a tie), keep the side.
    r = np.hypot(dx, dy)
    keep = r - d < look_ahead[seg]
    inside = keep & (r <= d)
    escaping = np.zeros(n_rows, dtype=bool)
    if inside.any():
        depth = np.where(inside, d - r, -1.0)
        row_depth = np.full(n_rows, -1.0)
        np.maximum.at(row_depth, seg, depth)
        deepest = np.flatnonzero(inside & (depth == row_depth[seg]))
        deepest = deepest[_starts(seg[deepest])]
        e_rows = seg[deepest]
        escaping[e_rows] = True
        away = np.arctan2(-dy[deepest], -dx[deepest])  # y − c_y = −(c_y − y) exactly
        code[e_rows] = AVOID
        plan_heading[e_rows] = np.where(r[deepest] > 0.0, away, heading[e_rows])
        side[e_rows] = committed[e_rows]
    b = np.flatnonzero(keep & ~inside)
    bseg, bdx, bdy, br, bd = seg[b], dx[b], dy[b], r[b], d[b]
    lam = np.arctan2(bdy, bdx)
    beta = np.arcsin(bd / br)
    free = br - bd
    moving = np.zeros(len(b), dtype=bool)
    if vo is not None:
        moving = vo.used[b]
        lam = np.where(moving, vo.direction[b], lam)
        beta = np.where(moving, vo.half_width[b], beta)

    # blocking_beam: the nearest beam containing θ*, the first one on a tie.
    contains = np.abs(wrap_angle(theta_star[bseg] - lam)) <= beta
    masked = np.where(contains, free, np.inf)
    row_min = np.full(n_rows, np.inf)
    np.minimum.at(row_min, bseg, masked)
    blocked_rows = np.isfinite(row_min) & ~escaping
    if not blocked_rows.any():
        return RowPlans(code, plan_heading, plan_rate, side, turn)

    # From here on only the beams of the blocked rows, renumbered 0..B−1 by row.
    sel = np.flatnonzero(blocked_rows[bseg])
    rows = np.flatnonzero(blocked_rows)
    rank = np.cumsum(blocked_rows) - 1
    bseg, lam, beta, free, br, bd, moving = (
        rank[bseg[sel]],
        lam[sel],
        beta[sel],
        free[sel],
        br[sel],
        bd[sel],
        moving[sel],
    )
    contains = contains[sel]
    bstarts = _starts(bseg)
    hit_mask = contains & (free == row_min[rows][bseg])
    hits = np.flatnonzero(hit_mask)
    hit = hits[_starts(bseg[hits])]  # first nearest containing beam of each row

    # merge_arcs: starts unrolled to [0, 2π), sorted stably within rows, swept.
    start = lam - beta
    start = np.where(start <= -PI, start + TWO_PI, start)
    width = 2.0 * beta
    key = np.mod(start, TWO_PI)
    # By start within each row: the second sort is stable, so rows keep the first's order
    # (exactly equal starts may come in either order; they merge to the same arc).
    by_key = np.argsort(key)
    order = by_key[np.argsort(bseg[by_key], kind="stable")]
    s_seg = bseg[order]
    s_key = key[order]
    s_w = width[order]
    s_end = s_key + s_w
    reach = _running_max(s_end, s_seg)
    first_in_row = np.concatenate(([True], s_seg[1:] != s_seg[:-1]))
    prev_reach = np.concatenate(([-np.inf], reach[:-1]))
    new = first_in_row | (s_key > prev_reach)
    group = np.cumsum(new) - 1
    g0 = np.flatnonzero(new)
    g_seg = s_seg[g0]
    g_cs = s_key[g0]
    g_start = start[order[g0]]  # the arc's wrapped start, as the scalar keeps it
    g_first = order[g0]
    g_ce = np.maximum.reduceat(s_end, g0)
    g_cw = np.where(s_end[g0] == g_ce, s_w[g0], g_ce - g_cs)
    at_max = np.flatnonzero(s_end == g_ce[group])
    g_last = order[at_max[_starts(group[at_max])]]  # first beam reaching the group's end

    # Each row's groups [head, tail]; the tail may wrap past 2π onto the head.
    row_g0 = _starts(g_seg)
    head = row_g0
    tail = np.concatenate((row_g0[1:], [len(g_seg)])) - 1
    # merge_arcs' wrap-around: while the last group reaches past 2π over the first standing
    # one, that one joins it.
    lead = head.copy()
    absorbed = np.zeros(len(g_seg), dtype=bool)
    while True:
        cand = np.flatnonzero((tail > lead) & (g_ce[tail] >= g_cs[lead] + TWO_PI))
        if len(cand) == 0:
            break
        wt, wh = tail[cand], lead[cand]
        longer = g_ce[wh] + TWO_PI > g_ce[wt]
        lw, lh = wt[longer], wh[longer]
        end = g_ce[lh] + TWO_PI
        g_ce[lw] = end
        g_cw[lw] = end - g_cs[lw]
        g_last[lw] = g_last[lh]
        absorbed[wh] = True
        lead[cand] += 1
    scalar_b = g_cw[tail] >= TWO_PI  # H1 covers every direction: boxed in

    # The sector containing the blocking beam, and the free gaps on either side of it.
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    sg = group[inverse[hit]]
    sg = np.where(absorbed[sg], tail, sg)
    sec_start = g_start[sg]
    sec_width = g_cw[sg]
    standing = tail - lead + 1
    prev = np.where(sg > lead, sg - 1, tail)
    nxt = np.where(sg < tail, sg + 1, lead)
    alone = TWO_PI - sec_width
    before = np.where(standing > 1, np.mod(sec_start - (g_start[prev] + g_cw[prev]), TWO_PI), alone)
    after = np.where(standing > 1, np.mod(g_start[nxt] - (sec_start + sec_width), TWO_PI), alone)

    # Eq. 45 unless committed (hysteresis).
    b_los = los[rows]
    b_heading = heading[rows]
    b_speed = speed[rows]
    eps1 = np.abs(wrap_angle(b_los - sec_start))
    eps2 = np.abs(wrap_angle(b_los - wrap_angle(sec_start + sec_width)))
    chosen = np.where(eps2 < eps1, 1, -1).astype(np.int8)
    b_side = np.where(committed[rows] != 0, committed[rows], chosen).astype(np.int8)
    left = b_side > 0
    sign = b_side.astype(np.float64)

    # Point A's direction: just past the committed edge.
    direction = np.where(
        left,
        wrap_angle(sec_start + sec_width + np.minimum(margin, 0.5 * after)),
        wrap_angle(sec_start - np.minimum(margin, 0.5 * before)),
    )
    edge = np.where(left, g_last[sg], g_first[sg])
    escape = np.abs(wrap_angle(direction - b_los)) >= HALF_PI
    if escape.any():
        rho = np.where(left, sec_start + sec_width, sec_start)
        rho_escape = np.abs(wrap_angle(rho - b_los)) >= HALF_PI
        scalar_b |= escape & rho_escape
        room = np.mod(sign * (b_los + sign * HALF_PI - rho), TWO_PI)
        gap = np.where(left, after, before)
        between = wrap_angle(rho + sign * np.minimum(np.minimum(margin, 0.5 * gap), 0.5 * room))
        direction = np.where(escape & ~rho_escape, between, direction)

    # Feed-forward: the rate of the edge beam's tangent direction (edge_rate).
    e_lam, e_r, e_d = lam[edge], br[edge], bd[edge]
    lam_rate = -b_speed * np.sin(b_heading - e_lam) / e_r
    tangent = np.sqrt(np.maximum(e_r * e_r - e_d * e_d, 0.0))
    t = np.maximum(np.maximum(tangent, 0.05 * e_d), 1e-6)
    beta_rate = e_d * b_speed * np.cos(b_heading - e_lam) / (e_r * t)
    # A velocity obstacle's edge has no fixed-circle rate to feed forward.
    rate = np.where(moving[edge], 0.0, lam_rate + sign * beta_rate)

    # turn_sense: the longer way round when the shorter sweeps a nearer obstacle.
    near = turn_room[rows]
    lo = wrap_angle(lam - beta)
    err = wrap_angle(direction - b_heading)
    short = _nearest_swept(b_heading, err, bseg, bstarts, lo, width, free, near)
    longer_turn = err - np.copysign(TWO_PI, err)
    long_ = _nearest_swept(b_heading, longer_turn, bseg, bstarts, lo, width, free, near)
    b_turn = np.where((short < near) & (long_ > short), np.where(longer_turn > 0.0, 1, -1), 0)

    ok = ~scalar_b
    done = rows[ok]
    code[done] = AVOID
    code[rows[scalar_b]] = SCALAR
    plan_heading[done] = direction[ok]
    plan_rate[done] = rate[ok]
    side[done] = b_side[ok]
    turn[done] = b_turn[ok].astype(np.int8)
    return RowPlans(code, plan_heading, plan_rate, side, turn)


def plan_turn_rates(
    plans: RowPlans, heading: FloatArray, gain: float, max_rate: FloatArray
) -> FloatArray:
    """`avoidance.plan_turn_rate` elementwise: feed-forward plus k_θ times the heading error,
    the long way round where `turn` says so, saturated."""
    error = wrap_angle(plans.heading - heading)
    error = np.where((plans.turn > 0) & (error < 0.0), error + TWO_PI, error)
    error = np.where((plans.turn < 0) & (error > 0.0), error - TWO_PI, error)
    return np.clip(plans.heading_rate + gain * error, -max_rate, max_rate)
