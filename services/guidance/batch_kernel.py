"""`BatchPursuer.step` compiled (numba): one call per step checks the inputs, computes every
row's range, LOS, λ̇ and law, and runs the neighbours, pre-filter, avoidance plan and braking
of every row in one pass, with the arithmetic of the scalar `Pursuer`.

numpy pays a fixed cost per call (about a µs), and a step needed some hundred calls: at 20
robots they were most of a step, at 1000 robots the avoidance's calls on arrays of pairs
alone cost several µs per robot. Here each row walks its candidate circles once
(`neighbour_lists`, from a grid, kept over the ticks in which nothing moved farther than
their margin allows): the circles of both families (static obstacles, then robots, each in
its array's order, as `Pursuer` lists them) that may be nearer than the look-ahead, the
conservative test whether θ* may be blocked, the moving neighbours' velocity-obstacle beams
(`velocity_obstacle`), the time-to-contact braking (`braking`), and, for a row that may be
blocked, `avoidance.assess`: the diagram, the blocking beam, the merge of beams into
sectors, eq. 45 with the committed side, point A's direction, the feed-forward rate, the
turning sense and the turn rate, with its two rare cases (blocked sectors covering the whole
circle: back away from the nearest obstacle; a committed edge that itself lies in the escape
half: the free direction of H closest to λ). A row that no beam may block pursues, and its
committed detour ends, as in `assess`.

`statuses` makes, for the rows whose full Decision is asked for after a step, what `step`
does not keep: the blocked sectors of H (`PolarDiagram.blocked`) and point A, from the step's
own inputs and pairs, with the same parts (`_beams`, `_blocking_beam`, `_merge_beams`,
`_h_merge`, `_plan_beams`).

The code runs one row after another in a fixed order and never uses fast-math, so a step
gives the same floats on every run. numba's `math` functions may differ from numpy's and the
`math` module's in the last bit; the commands agree with the scalar `Pursuer` to rounding
(tested). Compiled code is cached in this package's `__pycache__` (numba's `cache=True`), so
only the first run on a machine pays the compilation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PI = math.pi
TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
#: Codes of a row's outcome: pursue (θ* free), avoid (plan below), or left to `assess`.
PURSUE, AVOID = 0, 1
#: `step`'s status: done; the neighbour lists of the families in the low bits to rebuild
#: first; or a non-finite input, nothing done.
OK, REBUILD, BAD_OBSTACLES, BAD_OTHERS, BAD_VELOCITY, BAD_POSE = 0, 4, 8, 9, 10, 11
#: What each `BAD_` status says (`InvalidPerceptionError`'s field and reason).
BAD = {
    BAD_OBSTACLES: ("obstacles", "non-finite circle"),
    BAD_OTHERS: ("others", "non-finite circle"),
    BAD_VELOCITY: ("other_velocity", "non-finite velocity"),
    BAD_POSE: ("pose/goal/stamp", "non-finite value"),
}
#: Mode codes, indices into `types.MODES` (as `batch.CODE_*`).
CODE_PURSUIT, CODE_AVOIDANCE, CODE_CAPTURED, CODE_INACTIVE = range(4)
# Slack of the pre-filter (m), as `batch`: it must keep every circle the exact test finds.
SLACK = 1e-6
_ROOM = 1e-9  # `velocity_obstacle._ROOM`
_SHARE = 0.5  # `velocity_obstacle.SHARE`
# Largest grid table (cells); a wider spread of points gets larger cells.
_CELLS = 1 << 20


@njit(cache=True)
def _mod(a: float) -> float:
    """a % 2π with Python's semantics, without the slow fmod for |a| < 4π (every angle
    here is a sum of two or three wrapped ones): a − 2π and a + 2π are then exact
    (Sterbenz) where fmod subtracts, and the final + 2π of a negative rest is the one
    Python rounds too."""
    if a >= TWO_PI:
        if a > 2.0 * TWO_PI:
            return a % TWO_PI
        a -= TWO_PI
        return a if a < TWO_PI else a % TWO_PI
    if a < 0.0:
        if a < -2.0 * TWO_PI:
            return a % TWO_PI
        if a <= -TWO_PI:
            a += TWO_PI
        if a < 0.0:
            a += TWO_PI
    return a


@njit(cache=True)
def _wrap(a: float) -> float:
    """`geometry.wrap_angle`."""
    if -PI < a <= PI:
        return a
    r = PI - _mod(PI - a)
    return r + TWO_PI if r <= -PI else r


@njit(cache=True)
def _in_arc(angle: float, start: float, width: float) -> bool:
    return _mod(angle - start) <= width


@njit(cache=True)
def _grid(circles, cell):
    """Circles (K, 3) [x, y, radius] binned by centre in square cells of side >= `cell` (m):
    (cell, i0, j0, ni, nj, first, order, binned) with the circles of cell (i, j) at
    order[first[c]:first[c + 1]], c = (i − i0) * nj + (j − j0), in increasing index, and
    `binned` = circles[order] (read in that order, contiguously)."""
    px = circles[:, 0]
    py = circles[:, 1]
    k = len(px)
    if k == 0:
        empty = np.zeros(0, dtype=np.int64)
        return cell, 0, 0, 1, 1, np.zeros(2, dtype=np.int64), empty, np.zeros((0, 3))
    xmin = px.min()
    ymin = py.min()
    span = max(px.max() - xmin, py.max() - ymin)
    while (span / cell + 2.0) ** 2 > _CELLS:
        cell *= 2.0
    i0 = math.floor(xmin / cell)
    j0 = math.floor(ymin / cell)
    ni = math.floor(px.max() / cell) - i0 + 1
    nj = math.floor(py.max() / cell) - j0 + 1
    key = np.empty(k, dtype=np.int64)
    count = np.zeros(ni * nj + 1, dtype=np.int64)
    for q in range(k):
        c = (math.floor(px[q] / cell) - i0) * nj + (math.floor(py[q] / cell) - j0)
        key[q] = c
        count[c + 1] += 1
    for c in range(ni * nj):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(k, dtype=np.int64)
    for q in range(k):
        order[fill[key[q]]] = q
        fill[key[q]] += 1
    binned = np.empty((k, 3))
    for s in range(k):
        binned[s, 0] = circles[order[s], 0]
        binned[s, 1] = circles[order[s], 1]
        binned[s, 2] = circles[order[s], 2]
    return cell, i0, j0, ni, nj, count, order, binned


@njit(cache=True)
def moved_within(x, y, x0, y0, circles, circles0, skin):
    """Whether rows now at (x, y), built at (x0, y0), and circles now `circles`, built as
    `circles0` (same count), moved at most `skin` m together (the largest row move plus the
    largest circle move), the circles' radii unchanged: then every circle within a distance
    of a row is still within that distance plus `skin` of where the lists were built."""
    rows = 0.0
    for i in range(len(x)):
        rows = max(rows, (x[i] - x0[i]) ** 2 + (y[i] - y0[i]) ** 2)
    them = 0.0
    for j in range(len(circles)):
        if circles[j, 2] != circles0[j, 2]:
            return False
        them = max(
            them, (circles[j, 0] - circles0[j, 0]) ** 2 + (circles[j, 1] - circles0[j, 1]) ** 2
        )
    return math.sqrt(rows) + math.sqrt(them) <= skin


@njit(cache=True, inline="always")
def _take(i, x, y, la, enlarge, circles, start, cols, pf, pi, n, cap):
    """Append row i's circles of one family (its `neighbour_lists` candidates, in index
    order) that may be nearer than its look-ahead `la` (m) to the pair arrays from index n
    on; returns the new count (which may exceed `cap`: then nothing past it was written)."""
    for s in range(start[i], start[i + 1]):
        q = cols[s]
        dx = circles[q, 0] - x
        dy = circles[q, 1] - y
        d = circles[q, 2] + enlarge
        near = la + d + SLACK
        if dx * dx + dy * dy <= near * near:
            if n < cap:
                pi[0, n] = q
                pf[0, n] = dx
                pf[1, n] = dy
                pf[2, n] = d
            n += 1
    return n


@njit(cache=True)
def neighbour_lists(x, y, reach, circles, own, cell):
    """Each row's candidate circles: those whose centre is within reach[i] plus the
    circle's radius (m) of the row (x[i], y[i]), the row's own robot own[i] left out (−1:
    none), through a grid of `cell` m (at least the largest such distance). Returns (start
    (N + 1,), cols): row i's circles are cols[start[i]:start[i + 1]], in increasing index."""
    n = len(x)
    start = np.zeros(n + 1, dtype=np.int64)
    if len(circles) == 0:
        return start, np.zeros(0, dtype=np.int64)
    c, i0, j0, ni, nj, first, order, binned = _grid(circles, cell)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                start[i + 1] += start[i]
            cols = np.empty(start[n], dtype=np.int64)
        for i in range(n):
            ci = math.floor(x[i] / c) - i0
            cj = math.floor(y[i] / c) - j0
            m0 = start[i]
            m = m0
            for a in range(max(ci - 1, 0), min(ci + 2, ni)):
                for b in range(max(cj - 1, 0), min(cj + 2, nj)):
                    cc = a * nj + b
                    for q in range(first[cc], first[cc + 1]):
                        j = order[q]
                        if j == own[i]:
                            continue
                        dx = binned[q, 0] - x[i]
                        dy = binned[q, 1] - y[i]
                        r = reach[i] + binned[q, 2]
                        if dx * dx + dy * dy <= r * r:
                            if sweep == 0:
                                start[i + 1] += 1
                            else:
                                k = m
                                while k > m0 and cols[k - 1] > j:
                                    cols[k] = cols[k - 1]
                                    k -= 1
                                cols[k] = j
                                m += 1
    return start, cols


@njit(cache=True)
def _swept(heading, turn, nb, f1, near):
    """`avoidance._nearest_swept`: the free distance of the nearest beam within `near` that
    turning by `turn` from `heading` sweeps (inf when none)."""
    if turn >= 0.0:
        start = heading
        width = turn
    else:
        start = heading + turn
        width = -turn
    start = _wrap(start)
    nearest = math.inf
    for j in range(nb):
        if f1[2, j] >= min(near, nearest):
            continue
        lo = _wrap(f1[0, j] - f1[1, j])
        if _in_arc(lo, start, width) or _in_arc(start, lo, 2.0 * f1[1, j]):
            nearest = f1[2, j]
    return nearest


@njit(cache=True)
def _turn_crosses(heading, target, start, width):
    """`avoidance._turn_crosses`: whether turning the shorter way from `heading` to `target`
    sweeps across the sector from `start` spanning `width` (rad)."""
    e = _wrap(target - heading)
    if e >= 0.0:
        a, span = heading, e
    else:
        a, span = target, -e
    return _in_arc(a, start, width) or _in_arc(start, a, span)


@njit(cache=True)
def _h_merge(a_start, a_width, a_first, a_last):
    """`merge_arcs` of arcs (start rad, width rad, first and last beam): starts unrolled to
    [0, 2π), sorted (stably), swept; then the wrap-around. Returns (first, last, c0, cw, cf,
    cl): the merged arcs first..last, each's start as given, width, first and last beam
    (H is full when cw[last] ≥ 2π)."""
    m = len(a_start)
    key = np.empty(m)
    order = np.empty(m, dtype=np.int64)
    for j in range(m):
        key[j] = _mod(a_start[j])
        k = j
        while k > 0 and key[order[k - 1]] > key[j]:
            order[k] = order[k - 1]
            k -= 1
        order[k] = j
    cs = np.empty(m)
    ce = np.empty(m)
    cw = np.empty(m)
    cf = np.empty(m, dtype=np.int64)
    cl = np.empty(m, dtype=np.int64)
    c0 = np.empty(m)
    ng = -1
    for k in range(m):
        j = order[k]
        if ng >= 0 and key[j] <= ce[ng]:
            end = key[j] + a_width[j]
            if end > ce[ng]:
                ce[ng] = end
                cw[ng] = end - cs[ng]
                cl[ng] = a_last[j]
        else:
            ng += 1
            cs[ng] = key[j]
            ce[ng] = key[j] + a_width[j]
            cw[ng] = a_width[j]
            cf[ng] = a_first[j]
            cl[ng] = a_last[j]
            c0[ng] = a_start[j]
    last = ng
    first = 0
    while last > first and ce[last] >= cs[first] + TWO_PI:
        if ce[first] + TWO_PI > ce[last]:
            end = ce[first] + TWO_PI
            ce[last] = end
            cw[last] = end - cs[last]
            cl[last] = cl[first]
        first += 1
    return first, last, c0, cw, cf, cl


@njit(cache=True)
def _h_arcs(los, lead, tail, nb, f1, i1):
    """The arcs H is merged from (`PolarDiagram.h_sectors`): H1's sectors lead..tail when
    they were merged (lead ≤ tail), else the nb raw beams; then the escape half. (start,
    width, first beam, last beam) arrays."""
    m = (tail - lead + 2) if lead <= tail else nb + 1
    a_start = np.empty(m)
    a_width = np.empty(m)
    a_first = np.empty(m, dtype=np.int64)
    a_last = np.empty(m, dtype=np.int64)
    if lead <= tail:
        for g in range(lead, tail + 1):
            a_start[g - lead] = f1[10, g]
            a_width[g - lead] = f1[9, g]
            a_first[g - lead] = i1[2, g]
            a_last[g - lead] = i1[3, g]
    else:
        for j in range(nb):  # `PolarDiagram._beam_arcs`
            a = f1[0, j] - f1[1, j]
            a_start[j] = a + TWO_PI if a <= -PI else a
            a_width[j] = 2.0 * f1[1, j]
            a_first[j] = j
            a_last[j] = j
    a_start[m - 1] = _wrap(los + HALF_PI)  # `escape_arc`
    a_width[m - 1] = PI
    a_first[m - 1] = -1
    a_last[m - 1] = -1
    return a_start, a_width, a_first, a_last


@njit(cache=True)
def _free_closest(los, margin, lead, tail, f1, i1):
    """`PolarDiagram.free_direction_closest(λ, margin)` from H1's sectors lead..tail (start,
    width, first and last beam): H is merged from them and the escape half as `merge_arcs`
    does. Returns (found, direction, edge, sign): edge a beam index, −1 for the escape
    half, −2 when λ itself is free (sign 0); found False when H is full."""
    a_start, a_width, a_first, a_last = _h_arcs(los, lead, tail, 0, f1, i1)
    first, last, c0, cw, cf, cl = _h_merge(a_start, a_width, a_first, a_last)
    if cw[last] >= TWO_PI:  # H is full: no free direction
        return False, 0.0, -2, 0
    holder = -1
    for g in range(first, last + 1):
        if _in_arc(los, c0[g], cw[g]):
            holder = g
            break
    if holder < 0:
        return True, los, -2, 0
    start = c0[holder]
    width = cw[holder]
    if last > first:
        prev = holder - 1 if holder > first else last
        nxt = holder + 1 if holder < last else first
        before = _mod(start - (c0[prev] + cw[prev]))
        after = _mod(c0[nxt] - (start + width))
    else:
        before = TWO_PI - width
        after = before
    to_start = _mod(los - start)
    if width - to_start < to_start:
        return True, _wrap(start + width + min(margin, 0.5 * after)), cl[holder], 1
    return True, _wrap(start - min(margin, 0.5 * before)), cf[holder], -1


@njit(cache=True)
def _beams(s, e, pf, pi, velocity, moving, ch, sh, speed, look_ahead, f1, mv):
    """`avoidance.diagram_at` of pairs s..e−1 (as `_plan`): the beams nearer than the
    look-ahead into f1[0:5] (direction, half-width, free distance, range, enlarged radius)
    and mv (a velocity obstacle's); returns (their count, the pair of the circle the robot
    is deepest inside or −1)."""
    # Inside a circle: the deepest (the first on a tie).
    nb = 0
    deepest = -1
    depth = -1.0
    for k in range(s, e):
        r = math.sqrt(pf[0, k] * pf[0, k] + pf[1, k] * pf[1, k])  # hypot's value to an ulp, faster
        d = pf[2, k]
        if not r - d < look_ahead:
            continue
        if r <= d:
            if d - r > depth:
                depth = d - r
                deepest = k
            continue
        used = False
        if moving and pi[2, k] == 1:
            vx = velocity[pi[0, k], 0]
            vy = velocity[pi[0, k], 1]
            if vx != 0.0 or vy != 0.0:
                vlam, vbeta, used = _velocity_beam(
                    pf[0, k], pf[1, k], r, d, vx, vy, speed * ch, speed * sh, speed
                )
        if used:
            f1[0, nb] = vlam
            f1[1, nb] = vbeta
        else:
            f1[0, nb] = math.atan2(pf[1, k], pf[0, k])
            f1[1, nb] = math.asin(d / r)
        mv[nb] = used
        f1[2, nb] = r - d
        f1[3, nb] = r
        f1[4, nb] = d
        nb += 1
    return nb, deepest


@njit(cache=True)
def _blocking_beam(nb, theta_star, f1):
    """`avoidance.blocking_beam`: the nearest beam containing θ*, the first one on a tie;
    −1 when θ* is free."""
    hit = -1
    best = math.inf
    for j in range(nb):
        if abs(_wrap(theta_star - f1[0, j])) <= f1[1, j] and f1[2, j] < best:
            best = f1[2, j]
            hit = j
    return hit


@njit(cache=True)
def _merge_beams(nb, f1, i1):
    """`merge_arcs` of the nb beams: H1's sectors lead..tail into f1[7:11] (unrolled start,
    unrolled end, width, start as wrapped) and i1[2:4] (first and last beam), each beam's
    sector in i1[1] (sorted order in i1[0]); returns (lead, tail)."""
    for j in range(nb):
        a = f1[0, j] - f1[1, j]
        f1[6, j] = a + TWO_PI if a <= -PI else a
        f1[5, j] = _mod(f1[6, j])
        m = j
        while m > 0 and f1[5, i1[0, m - 1]] > f1[5, j]:
            i1[0, m] = i1[0, m - 1]
            m -= 1
        i1[0, m] = j
    ng = -1
    for m in range(nb):
        j = i1[0, m]
        w = 2.0 * f1[1, j]
        if ng >= 0 and f1[5, j] <= f1[8, ng]:
            end = f1[5, j] + w
            if end > f1[8, ng]:
                f1[8, ng] = end
                f1[9, ng] = end - f1[7, ng]
                i1[3, ng] = j
        else:
            ng += 1
            f1[7, ng] = f1[5, j]
            f1[8, ng] = f1[5, j] + w
            f1[9, ng] = w
            i1[2, ng] = j
            i1[3, ng] = j
            f1[10, ng] = f1[6, j]
        i1[1, j] = ng
    tail = ng
    lead = 0
    while tail > lead and f1[8, tail] >= f1[7, lead] + TWO_PI:
        if f1[8, lead] + TWO_PI > f1[8, tail]:
            end = f1[8, lead] + TWO_PI
            f1[8, tail] = end
            f1[9, tail] = end - f1[7, tail]
            i1[3, tail] = i1[3, lead]
        lead += 1
    return lead, tail


@njit(cache=True)
def _plan(
    s,
    e,
    pf,
    pi,
    velocity,
    moving,
    heading,
    ch,
    sh,
    speed,
    los,
    los_rate,
    theta_star,
    look_ahead,
    committed,
    margin,
    turn_room,
    f1,
    i1,
    mv,
):
    """`avoidance.assess` of one row from its pairs s..e−1 (pf: circle centre minus robot
    and enlarged radius, m; pi: the circle's index, the row, the family, 1 for robots,
    whose `velocity` (m/s) makes a velocity obstacle when `moving`): `_beams`, then
    `_plan_beams`. f1 (11, ·), i1 (4, ·) and mv are scratch of at least e − s columns: few
    array arguments, because each costs reference counting on every call (with one array
    per quantity, the call cost more than the plan)."""
    nb, deepest = _beams(s, e, pf, pi, velocity, moving, ch, sh, speed, look_ahead, f1, mv)
    return _plan_beams(
        nb, deepest, pf, heading, speed, los, los_rate, theta_star, look_ahead, committed,
        margin, turn_room, f1, i1, mv,
    )  # fmt: skip


@njit(cache=True)
def _plan_beams(
    nb,
    deepest,
    pf,
    heading,
    speed,
    los,
    los_rate,
    theta_star,
    look_ahead,
    committed,
    margin,
    turn_room,
    f1,
    i1,
    mv,
):
    """`_plan` from the row's nb beams in f1 and the pair it is deepest inside (`_beams`):
    (code, θ*, feed-forward rate, side, turn, point A's distance from the robot along θ*,
    m, or NaN: none)."""
    if deepest >= 0:
        # `escape_plan`: point A is the exit point on the deepest circle's surface, d − r
        # from the robot straight away from the centre.
        dx = pf[0, deepest]
        dy = pf[1, deepest]
        d = pf[2, deepest]
        r = math.sqrt(dx * dx + dy * dy)
        away = math.atan2(-dy, -dx) if r > 0.0 else heading
        return AVOID, away, 0.0, committed, 0, d - r

    hit = _blocking_beam(nb, theta_star, f1)
    if hit < 0:
        return PURSUE, theta_star, 0.0, 0, 0, math.nan
    lead, tail = _merge_beams(nb, f1, i1)
    if f1[9, tail] >= TWO_PI:
        # H1 covers every direction (`avoidance.boxed_plan`): back away from the nearest
        # obstacle, on the side of eq. 45 for the full sector [−π, π].
        side = committed
        if side == 0:
            side = 1 if abs(_wrap(los - PI)) < abs(_wrap(los + PI)) else -1
        nearest = 0
        for j in range(1, nb):
            if f1[2, j] < f1[2, nearest]:
                nearest = j
        return AVOID, _wrap(f1[0, nearest] + PI), 0.0, side, 0, math.nan

    # The sector holding the blocking beam and the free gaps on either side of it.
    sg = i1[1, hit]
    if sg < lead:  # absorbed by the wrapping last sector
        sg = tail
    sec_start = f1[10, sg]
    sec_width = f1[9, sg]
    if tail > lead:
        prev = sg - 1 if sg > lead else tail
        nxt = sg + 1 if sg < tail else lead
        before = _mod(sec_start - (f1[10, prev] + f1[9, prev]))
        after = _mod(f1[10, nxt] - (sec_start + sec_width))
    else:
        before = TWO_PI - sec_width
        after = before

    # Eq. 45 unless committed (hysteresis); point A's direction just past the edge.
    eps1 = abs(_wrap(los - sec_start))
    eps2 = abs(_wrap(los - _wrap(sec_start + sec_width)))
    side = committed
    if side == 0:
        side = 1 if eps2 < eps1 else -1
    sign = float(side)
    if side > 0:
        direction = _wrap(sec_start + sec_width + min(margin, 0.5 * after))
        edge = i1[3, sg]
    else:
        direction = _wrap(sec_start - min(margin, 0.5 * before))
        edge = i1[2, sg]
    if abs(_wrap(direction - los)) >= HALF_PI:
        rho = sec_start + sec_width if side > 0 else sec_start
        if abs(_wrap(rho - los)) >= HALF_PI:
            # The edge itself points away from the goal: the free direction of H closest to
            # λ, unless turning to it sweeps the heading across the sector.
            got, to, bound, turn_sign = _free_closest(los, margin, lead, tail, f1, i1)
            if got and not _turn_crosses(heading, to, sec_start, sec_width):
                direction = to
                edge = bound
                sign = float(turn_sign)
        else:
            room = _mod(sign * (los + sign * HALF_PI - rho))
            gap = after if side > 0 else before
            direction = _wrap(rho + sign * min(min(margin, 0.5 * gap), 0.5 * room))

    # Feed-forward: the rate of the edge beam's tangent direction (`avoidance.edge_rate`);
    # a velocity obstacle's edge has none. Point A: at the edge beam's tangent distance.
    rate = 0.0
    distance = look_ahead
    if edge < 0:  # bounded by the escape half, or λ itself free: it turns with the LOS
        rate = los_rate
    else:
        distance = math.sqrt(max(f1[3, edge] * f1[3, edge] - f1[4, edge] * f1[4, edge], 0.0))
    if edge >= 0 and not mv[edge]:
        e_lam = f1[0, edge]
        e_r = f1[3, edge]
        e_d = f1[4, edge]
        lam_rate = -speed * math.sin(heading - e_lam) / e_r
        t = max(max(distance, 0.05 * e_d), 1e-6)
        rate = lam_rate + sign * (e_d * speed * math.cos(heading - e_lam) / (e_r * t))

    # turn_sense: the longer way round when the shorter sweeps a nearer obstacle.
    turn = 0
    err = _wrap(direction - heading)
    short = _swept(heading, err, nb, f1, turn_room)
    if short < turn_room:
        longer = err - math.copysign(TWO_PI, err)
        if _swept(heading, longer, nb, f1, turn_room) > short:
            turn = 1 if longer > 0.0 else -1
    return AVOID, direction, rate, side, turn, distance


@njit(cache=True)
def _velocity_beam(dx, dy, r, d, vx, vy, ux, uy, speed):
    """`velocity_obstacle.velocity_beam` of a neighbour at (dx, dy) m from the robot (range
    r, enlarged radius d < r, m) moving at (vx, vy) m/s, for the robot moving at (ux, uy)
    m/s with `speed`, with the apex of `velocity_obstacle.apex`: (direction, half-width,
    True), or (0, 0, False) when the apex is not inside the speed circle. The cone's edge
    directions λ ∓ β are the centre's direction turned by ∓β, cos β = sqrt(r² − d²)/r and
    sin β = d/r: no trigonometry but one atan2 and one asin."""
    ax = vx + _SHARE * (ux - vx)
    ay = vy + _SHARE * (uy - vy)
    v2 = speed * speed
    room = v2 - (ax * ax + ay * ay)
    if not room > _ROOM * v2:  # the same test as the pre-filter of `_rows`
        return 0.0, 0.0, False
    tangent = math.sqrt(max(r * r - d * d, 0.0))
    r2 = r * r
    # The exit points q0, q1 of the cone's edges on the speed circle.
    ex = (dx * tangent + dy * d) / r2
    ey = (dy * tangent - dx * d) / r2
    b = ax * ex + ay * ey
    t = math.sqrt(b * b + room) - b
    q0x = ax + t * ex
    q0y = ay + t * ey
    ex = (dx * tangent - dy * d) / r2
    ey = (dy * tangent + dx * d) / r2
    b = ax * ex + ay * ey
    t = math.sqrt(b * b + room) - b
    q1x = ax + t * ex
    q1y = ay + t * ey
    # The arc from q0 ccw to q1: its half-width from the half chord (asin is cheaper than a
    # second atan2 and well conditioned below 0.9), its direction that of the chord's
    # midpoint, or the opposite when the arc is longer than half a turn (q0 × q1 < 0).
    cx = q1x - q0x
    cy = q1y - q0y
    half = 0.5 * math.sqrt(cx * cx + cy * cy) / speed
    if half < 0.9:
        beta = math.asin(half)
        if q0x * q1y - q0y * q1x >= 0.0:
            return _wrap(math.atan2(q0y + q1y, q0x + q1x)), beta, True
        return _wrap(math.atan2(-(q0y + q1y), -(q0x + q1x))), PI - beta, True
    e0 = math.atan2(q0y, q0x)
    width = _mod(math.atan2(q1y, q1x) - e0)
    return _wrap(e0 + 0.5 * width), 0.5 * width, True


@njit(cache=True, inline="always")
def _contact_time(dx, dy, rho, ux, uy):
    """`braking.contact_time`."""
    closing = dx * ux + dy * uy
    if closing <= 0.0:
        return math.inf
    gap = dx * dx + dy * dy - rho * rho
    if gap <= 0.0:
        return 0.0
    disc = closing * closing - (ux * ux + uy * uy) * gap
    if disc < 0.0:
        return math.inf
    return gap / (closing + math.sqrt(disc))


@njit(cache=True)
def _lists_valid(x, y, x0, y0, circles, circles0, own, skip0, have, skin):
    """Whether one family's lists, built with the rows at (x0, y0), the circles `circles0`
    and the rows' own indices `skip0` (all empty and `have` False before the first build),
    still hold every candidate (`moved_within`)."""
    if not have or len(x0) != len(x) or len(circles0) != len(circles):
        return False
    for i in range(len(own)):
        if own[i] != skip0[i]:
            return False
    return moved_within(x, y, x0, y0, circles, circles0, skin)


@njit(cache=True)
def _finite_rows(a):
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if not math.isfinite(a[i, j]):
                return False
    return True


@njit(cache=True)
def step(
    stamp,
    pose,
    goal,
    goal_velocity,
    active,
    obstacles,
    others,
    velocity,
    own,
    rows,
    law,
    prev_los,
    prev_stamp,
    side,
    params,
    obs_x0,
    obs_y0,
    obs_circles0,
    obs_start,
    obs_cols,
    oth_x0,
    oth_y0,
    oth_circles0,
    oth_skip0,
    oth_start,
    oth_cols,
):
    """One `BatchPursuer.step` of every row: the inputs checked, range, LOS and λ̇, the
    law, capture, then each live row's avoidance and braking (module docstring), and the
    commands.

    stamp (sim s); rows (N,): pose (N, 3) [x, y, θ], goal (N, 2), goal_velocity (N, 2)
    (used when params[8] is 1), active (bool), own (each row's index in `others` or −1),
    law (0: θ* = wrap(λ + α), w = λ̇ + k wrap(θ* − θ), as VPGL (α = 0) and DPGL; 1: PN);
    rows (6, N): speed m/s, enlarge (d_R + margin, m), max turn rate rad/s, turn room m, α
    rad, PN gain. obstacles (M, 3), others (P, 3) circles [x, y, radius]; velocity (P, 2)
    the others' velocities (m/s), zero for fixed circles. The state, updated in place:
    prev_los (rad), prev_stamp (s, NaN: none), side (int8: the committed side, +1 left, −1
    right, 0). params: capture radius m, sensing range m, `detour_margin` rad,
    `heading_gain` 1/s, braking shrink m, braking horizon s, the lists' margin m, moving
    (1: velocity obstacles and braking), goal velocity given (1), whether each family's
    lists were built (1). Each family's neighbour lists (`neighbour_lists`) with the rows'
    positions, the circles and (robots) the own indices they were built from.

    Returns (status, out, codes, pairs). status: `OK`; `REBUILD` | family bits
    (1 obstacles, 2 robots) when those lists no longer hold, nothing else done, out[6],
    out[7] the rows' positions to build them at; or one of the `BAD_` codes, nothing done.
    out (11, N): v m/s, w rad/s, θ* (final) rad, range m, LOS rad, λ̇ rad/s, x, y, heading,
    the law's θ*, look-ahead m. codes int8 (4, N): mode (index into `MODES`), detour side,
    the side before the step. pairs (3, K): each
    row's circles (row, index, family 0 obstacles / 1 robots), sorted by row, family, index.
    """
    n = len(active)
    out = np.empty((11, n))
    codes = np.zeros((3, n), dtype=np.int8)
    none = np.zeros((3, 0), dtype=np.int64)
    if not _finite_rows(obstacles):
        return BAD_OBSTACLES, out, codes, none
    if not _finite_rows(others):
        return BAD_OTHERS, out, codes, none
    if not _finite_rows(velocity):
        return BAD_VELOCITY, out, codes, none
    if not math.isfinite(stamp):
        return BAD_POSE, out, codes, none
    x = out[6]
    y = out[7]
    heading = out[8]
    gx = np.empty(n)
    gy = np.empty(n)
    for i in range(n):
        a = pose[i, 0]
        b = pose[i, 1]
        c = pose[i, 2]
        p = goal[i, 0]
        q = goal[i, 1]
        if not math.isfinite(a + b + c + p + q):
            if active[i]:
                return BAD_POSE, out, codes, none
            # Inactive rows may carry anything; keep it out of the arithmetic (and the grid).
            a = b = c = p = q = 0.0
        x[i] = a
        y[i] = b
        heading[i] = c
        gx[i] = p
        gy[i] = q
    skin = params[6]
    rebuild = 0
    if not _lists_valid(
        x, y, obs_x0, obs_y0, obstacles, obs_circles0, own, own, params[9] != 0.0, skin
    ):
        rebuild |= 1
    if not _lists_valid(
        x, y, oth_x0, oth_y0, others, oth_circles0, own, oth_skip0, params[10] != 0.0, skin
    ):
        rebuild |= 2
    if rebuild:
        return REBUILD | rebuild, out, codes, none

    capture = params[0]
    sensing = params[1]
    gain = params[3]
    moving = params[7] != 0.0
    has_goal_velocity = params[8] != 0.0
    v_out = out[0]
    w_out = out[1]
    theta_star = out[2]
    range_ = out[3]
    los = out[4]
    los_rate = out[5]
    law_theta = out[9]
    look_ahead = out[10]
    mode = codes[0]
    committed = codes[2]
    speed = rows[0]
    alpha = rows[4]
    pn_gain = rows[5]
    live = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        dx = gx[i] - x[i]
        dy = gy[i] - y[i]
        r = math.hypot(dx, dy)
        lam = math.atan2(dy, dx)
        range_[i] = r
        los[i] = lam
        # λ̇ by differencing; eq. 11 (or 0) on a row's first step or when stamps do not
        # advance (NaN, no previous sample, compares False).
        dt = stamp - prev_stamp[i]
        rate = 0.0
        if not active[i]:
            pass
        elif dt > 0.0:
            rate = _wrap(lam - prev_los[i]) / dt
        elif has_goal_velocity and r > 0.0:
            # `first_los_rate`
            gvx = goal_velocity[i, 0]
            gvy = goal_velocity[i, 1]
            goal_speed = math.hypot(gvx, gvy)
            goal_heading = math.atan2(gvy, gvx)
            num = goal_speed * math.sin(goal_heading - lam) - speed[i] * math.sin(heading[i] - lam)
            rate = num / r
        los_rate[i] = rate
        if active[i]:
            prev_los[i] = lam
            prev_stamp[i] = stamp
        if law[i] == 1:
            ts = heading[i]
            w = pn_gain[i] * rate
        else:
            ts = _wrap(lam + alpha[i])
            w = rate + gain * _wrap(ts - heading[i])
        theta_star[i] = ts
        law_theta[i] = ts
        w_out[i] = w
        if not active[i]:
            mode[i] = CODE_INACTIVE
        elif r <= capture:
            mode[i] = CODE_CAPTURED
            side[i] = 0
        else:
            live[i] = True
        look_ahead[i] = min(r, sensing)
        committed[i] = side[i]

    code = np.zeros(n, dtype=np.int8)
    factor = np.ones(n)
    pairs = _rows(
        x, y, heading, theta_star, w_out, look_ahead, los, los_rate, live, committed, speed,
        rows[1], rows[2], rows[3], obstacles, others, velocity, obs_start, obs_cols,
        oth_start, oth_cols, moving, params[2], gain, params[4], params[5], code, side,
        factor,
    )  # fmt: skip
    detour = codes[1]
    max_rate = rows[2]
    for i in range(n):
        if code[i] == AVOID:
            mode[i] = CODE_AVOIDANCE
        if live[i]:
            v_out[i] = speed[i] * factor[i] if moving else speed[i]
            w_out[i] = max(-max_rate[i], min(max_rate[i], w_out[i]))
        else:
            v_out[i] = 0.0
            w_out[i] = 0.0
        detour[i] = side[i] if active[i] else 0
    return OK, out, codes, pairs


@njit(cache=True)
def _rows(
    x,
    y,
    heading,
    theta_star,
    w,
    look_ahead,
    los,
    los_rate,
    live,
    committed,
    speed,
    enlarge,
    max_rate,
    turn_room,
    obstacles,
    others,
    velocity,
    obs_start,
    obs_cols,
    oth_start,
    oth_cols,
    moving,
    margin,
    gain,
    shrink,
    horizon,
    code,
    side,
    factor,
):
    """Every live row's avoidance and braking: for a row that avoids (code `AVOID`) its
    θ* and turn rate written over the law's in `theta_star` and `w`; `side` the side after
    the step, `factor` the braking factor in [0, 1]. Returns the
    rows' circles (as `step`)."""
    n = len(x)
    cap = len(obs_cols) + len(oth_cols)  # every pair is a candidate
    widest = 0
    for i in range(n):
        widest = max(widest, obs_start[i + 1] - obs_start[i] + oth_start[i + 1] - oth_start[i])
    # The pairs: circle centre minus robot (x, y) and enlarged radius (m); circle index,
    # row, family (0 obstacles, 1 robots).
    pf = np.empty((3, cap))
    pi = np.empty((3, cap), dtype=np.int64)
    # Scratch of `_plan`, one row at a time (rows: `_plan`'s beams, sectors and sort).
    f1 = np.empty((11, widest))
    mv = np.empty(widest, dtype=np.bool_)
    i1 = np.empty((4, widest), dtype=np.int64)
    total = 0
    for i in range(n):
        if not live[i]:
            continue
        s = total
        total = _take(
            i, x[i], y[i], look_ahead[i], enlarge[i], obstacles, obs_start, obs_cols, pf, pi, total,
            cap,
        )  # fmt: skip
        split = total
        total = _take(
            i, x[i], y[i], look_ahead[i], enlarge[i], others, oth_start, oth_cols, pf, pi, total,
            cap,
        )  # fmt: skip
        if total == s:
            side[i] = 0  # no circle near: `assess` pursues, and a committed detour ends
            continue
        ch = math.cos(heading[i])
        sh = math.sin(heading[i])
        ct = math.cos(theta_star[i])
        st = math.sin(theta_star[i])
        v = speed[i]
        flagged = False
        brake = 1.0
        for k in range(s, total):
            robot = k >= split
            pi[1, k] = i
            pi[2, k] = 1 if robot else 0
            dx = pf[0, k]
            dy = pf[1, k]
            d = pf[2, k]
            r2 = dx * dx + dy * dy
            ux = v * ch
            uy = v * sh
            cone = False
            if robot and moving:
                vx = velocity[pi[0, k], 0]
                vy = velocity[pi[0, k], 1]
                ux -= vx
                uy -= vy
                if vx != 0.0 or vy != 0.0:
                    # The beam of a moving neighbour is its velocity obstacle when the apex
                    # is inside the speed circle (`velocity_obstacle.velocity_beam`).
                    ax = vx + _SHARE * (v * ch - vx)
                    ay = vy + _SHARE * (v * sh - vy)
                    v2 = v * v
                    cone = v2 - (ax * ax + ay * ay) > _ROOM * v2
            ds = d + SLACK
            if flagged:
                pass
            elif r2 <= ds * ds:  # inside the circle (or at its rim)
                flagged = True
            elif cone:
                # θ* may be in the velocity obstacle: the velocity at θ* relative to the
                # apex points into the collision cone (at most β from the centre's
                # direction, cos β = sqrt(r² − d²)/r), with slack. No trigonometry: the
                # beam itself is built only for the rows that need a plan.
                wx = v * ct - ax
                wy = v * st - ay
                along = wx * dx + wy * dy
                tangent = math.sqrt(r2 - d * d)
                slack = 1e-6 * math.sqrt(r2)
                flagged = along >= (tangent - slack) * math.sqrt(wx * wx + wy * wy)
            else:
                # θ* may be in the fixed circle's beam: the centre projects ahead within d
                # of the ray.
                flagged = dx * ct + dy * st > -SLACK and abs(dy * ct - dx * st) <= ds
            if moving:
                tc = _contact_time(dx, dy, d - shrink, ux, uy)
                if tc < horizon:
                    brake = min(brake, tc / horizon)
        factor[i] = brake
        if not flagged:
            # No beam can hold θ* (the test is conservative) and the row is inside no
            # circle: `assess` would pursue, and a committed detour ends.
            side[i] = 0
            continue
        got, h, ff, sd, turn, _ = _plan(
            s, total, pf, pi, velocity, moving, heading[i], ch, sh, v, los[i], los_rate[i],
            theta_star[i], look_ahead[i], committed[i], margin, turn_room[i], f1, i1, mv,
        )  # fmt: skip
        code[i] = got
        side[i] = sd
        if got == AVOID:
            theta_star[i] = h
            # `avoidance.plan_turn_rate`: the long way round where the plan says so.
            error = _wrap(h - heading[i])
            if turn > 0 and error < 0.0:
                error += TWO_PI
            elif turn < 0 and error > 0.0:
                error -= TWO_PI
            w[i] = max(-max_rate[i], min(max_rate[i], ff + gain * error))
    pairs = np.empty((3, total), dtype=np.int64)
    pairs[0] = pi[1, :total]
    pairs[1] = pi[0, :total]
    pairs[2] = pi[2, :total]
    return pairs


@njit(cache=True)
def statuses(
    want,
    x,
    y,
    heading,
    speed,
    los,
    los_rate,
    law_theta,
    look_ahead,
    committed,
    mode,
    enlarge,
    turn_room,
    obstacles,
    others,
    velocity,
    pairs,
    moving,
    margin,
):
    """What rows `want`'s full Decisions hold beyond `step`'s outputs, from the step's own
    inputs and pairs, as `avoidance.assess` makes them: the blocked sectors of H
    (`PolarDiagram.blocked`: merged from H1's sectors when the robot is inside no circle and
    θ* was blocked, else from the raw beams, and the escape half) and, for a row in
    avoidance, point A.

    Per row (N,), as `step` saw them: x, y, heading, speed, los, los_rate, the law's θ*,
    look-ahead, the side before the step, the mode code, enlargement and turn room; pairs
    (3, K) `step`'s. Returns (offsets (W + 1,) into sectors, sectors (2, S) ccw (start,
    end) rad, waypoint (2, W) m, NaN where there is none); a captured or inactive row has
    no sectors."""
    m = len(want)
    lo = np.searchsorted(pairs[0], want)
    hi = np.searchsorted(pairs[0], want + 1)
    widest = 1
    cap = 0
    for a in range(m):
        widest = max(widest, hi[a] - lo[a])
        cap += hi[a] - lo[a] + 1
    pf = np.empty((3, widest))
    pi = np.empty((3, widest), dtype=np.int64)
    f1 = np.empty((11, widest))
    i1 = np.empty((4, widest), dtype=np.int64)
    mv = np.empty(widest, dtype=np.bool_)
    offsets = np.zeros(m + 1, dtype=np.int64)
    sectors = np.empty((2, cap))
    waypoint = np.full((2, m), math.nan)
    count = 0
    for a in range(m):
        i = want[a]
        if mode[i] == CODE_CAPTURED or mode[i] == CODE_INACTIVE:
            offsets[a + 1] = count
            continue
        n = 0
        for k in range(lo[a], hi[a]):  # as `_take` made them
            q = pairs[1, k]
            circles = obstacles if pairs[2, k] == 0 else others
            pf[0, n] = circles[q, 0] - x[i]
            pf[1, n] = circles[q, 1] - y[i]
            pf[2, n] = circles[q, 2] + enlarge[i]
            pi[0, n] = q
            pi[1, n] = i
            pi[2, n] = pairs[2, k]
            n += 1
        ch = math.cos(heading[i])
        sh = math.sin(heading[i])
        nb, deepest = _beams(
            0, n, pf, pi, velocity, moving, ch, sh, speed[i], look_ahead[i], f1, mv
        )
        lead = 0
        tail = -1
        if deepest < 0 and _blocking_beam(nb, law_theta[i], f1) >= 0:
            lead, tail = _merge_beams(nb, f1, i1)
        a_start, a_width, a_first, a_last = _h_arcs(los[i], lead, tail, nb, f1, i1)
        first, last, c0, cw, _, _ = _h_merge(a_start, a_width, a_first, a_last)
        if cw[last] >= TWO_PI:  # `Arc.as_pair` of the full circle
            sectors[0, count] = -PI
            sectors[1, count] = PI
            count += 1
        else:
            for g in range(first, last + 1):
                sectors[0, count] = c0[g]
                sectors[1, count] = _wrap(c0[g] + cw[g])
                count += 1
        offsets[a + 1] = count
        if mode[i] == CODE_AVOIDANCE:  # the step's plan again, from the same beams
            got, h, _, _, _, distance = _plan_beams(
                nb, deepest, pf, heading[i], speed[i], los[i], los_rate[i], law_theta[i],
                look_ahead[i], committed[i], margin, turn_room[i], f1, i1, mv,
            )  # fmt: skip
            if got == AVOID and not math.isnan(distance):
                waypoint[0, a] = x[i] + distance * math.cos(h)
                waypoint[1, a] = y[i] + distance * math.sin(h)
    return offsets, sectors[:, :count], waypoint
