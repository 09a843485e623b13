"""The compiled per-tick arithmetic of a world of two or more robots (numba): the exact
unicycle kinematics (`World` docstring), the clearance tracker's distances, the clearance
statistics and the ranges to the goal, each in one pass over the robots.

numpy pays a fixed cost per call (~1 µs), and a tick needed some forty calls on arrays of
20 robots: that was most of a small world's step. Here each function walks its robots once,
with the same floating-point operations in the same order as the array code it replaces, so
a run gives the same bits (tested against that code): no fast-math, no fused multiply-add
(numba never asks LLVM for contraction), `math.sin`/`math.cos` of the C library, as numpy
and the `math` module use, and numpy's `minimum`/`maximum` semantics (on equal operands the
second one is returned, which only shows on signed zeros). Compiled code is cached in this
package's `__pycache__` (numba's `cache=True`): only the first run on a machine compiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

PI = math.pi
TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _maximum(a, b):
    """`np.maximum(a, b)` for non-NaN operands."""
    return a if a > b else b


@njit(cache=True)
def _minimum(a, b):
    """`np.minimum(a, b)` for non-NaN operands."""
    return a if a < b else b


@njit(cache=True)
def first_non_finite(v, w):
    """Index of the first robot whose command v or w (N,) is not finite, or -1."""
    for i in range(v.shape[0]):
        if not (math.isfinite(v[i]) and math.isfinite(w[i])):
            return i
    return -1


@njit(cache=True)
def move(v, w, speed, wmax, active, all_active, dt, pose, vw, path_length, travel, rows, bodies):
    """Saturate the commands v, w (N,) to [0, speed] and ±wmax (captured robots, `active`
    False, get 0 unless `all_active`), move every robot one `dt` along its arc and record:
    `pose (N, 3)` [x, y, θ] (m, m, rad), `vw (N, 2)` the saturated commands, `path_length` and
    `travel` (N,) += v dt (m), and x, y into row `rows[i]` of `bodies (B, 2)` (pymunk's
    batch records). Angles are wrapped to (−π, π] on a step where one leaves that range,
    all of them, as the array code did."""
    n = v.shape[0]
    half_dt = 0.5 * dt
    out_of_range = False
    for i in range(n):
        vi = _maximum(_minimum(v[i], speed[i]), 0.0)
        wi = _maximum(_minimum(w[i], wmax[i]), -wmax[i])
        if not all_active:
            flag = 1.0 if active[i] else 0.0
            vi *= flag
            wi *= flag
        half = half_dt * wi
        step = vi * dt
        # sin(h)/h, and 1 for h = 0: a straight line.
        ratio = math.sin(half) / half if half != 0.0 else 1.0
        chord = step * ratio
        th = pose[i, 2]
        mid = th + half
        x = pose[i, 0] + chord * math.cos(mid)
        y = pose[i, 1] + chord * math.sin(mid)
        th += 2.0 * half
        out_of_range |= abs(th) > PI
        pose[i, 2] = th
        pose[i, 0] = x
        pose[i, 1] = y
        vw[i, 0] = vi
        vw[i, 1] = wi
        path_length[i] += step
        travel[i] += step
        bodies[rows[i], 0] = x
        bodies[rows[i], 1] = y
    if out_of_range:
        for i in range(n):
            pose[i, 2] = PI - _mod(PI - pose[i, 2])


@njit(cache=True)
def _mod(a):
    """`a % 2π` with Python's (and `np.remainder`'s) semantics, which numba's `%` keeps."""
    return a % TWO_PI


@njit(cache=True)
def clearances(pose, candidates, counts, prims, clear, min_clearance, radius, margin, max_step):
    """Distance (m) from each robot centre to its nearest candidate primitive into `clear`
    (N,), and `min_clearance` (N,) lowered to max(clear, 0). Robot i's candidates are
    `candidates[i, :counts[i]]`, rows of `prims (P, 6)` [ax, ay, ux, uy, 1/|u|², radius]
    (`ClearanceTracker`).

    Returns whether no robot can touch an obstacle: each one's new distance exceeds its
    `radius` + `margin` (m) and its longest step, `max_step` (N,, m), is shorter than its
    distance before the step (so a centre outside every polygon, where the distance is
    unsigned, cannot have jumped inside one)."""
    apart = True
    for i in range(pose.shape[0]):
        x = pose[i, 0]
        y = pose[i, 1]
        best = math.inf
        for k in range(counts[i]):
            p = candidates[i, k]
            dx = x - prims[p, 0]
            dy = y - prims[p, 1]
            ux = prims[p, 2]
            uy = prims[p, 3]
            t = dx * ux
            t += dy * uy
            t *= prims[p, 4]
            t = _minimum(_maximum(t, 0.0), 1.0)
            dx -= t * ux
            dy -= t * uy
            d = math.sqrt(dx * dx + dy * dy) - prims[p, 5]
            best = d if k == 0 else _minimum(best, d)
        if best <= radius[i] + margin or max_step[i] >= clear[i]:
            apart = False
        clear[i] = best
        min_clearance[i] = _minimum(min_clearance[i], _maximum(best, 0.0))
    return apart


@njit(cache=True)
def goal_ranges(pose, gx, gy, capture_radius, ranges):
    """Range (m) from each robot to the goal (gx, gy) into `ranges` (N,); True if one is
    within `capture_radius` (m)."""
    near = False
    for i in range(pose.shape[0]):
        dx = gx - pose[i, 0]
        dy = gy - pose[i, 1]
        r = math.sqrt(dx * dx + dy * dy)
        ranges[i] = r
        near |= r <= capture_radius
    return near


# Cell coordinates are clamped to this (cells): monotone, so neighbouring cells stay neighbours.
_CELL_LIMIT = float(2**52)


@njit(cache=True)
def _cell(c, width):
    return np.int64(min(max(math.floor(c / width), -_CELL_LIMIT), _CELL_LIMIT))


@njit(cache=True)
def _bucket(cx, cy, mask):
    # The low 32 bits of each coordinate, so that the products cannot overflow.
    return (((cx & 0xFFFFFFFF) * 73856093) ^ ((cy & 0xFFFFFFFF) * 19349663)) & mask


@njit(cache=True)
def _hashed_grid(x, y, width):
    """Robots (centres x, y (N,), m) in square cells `width` (m) wide, hashed into buckets:
    returns (head, chain, cx, cy, mask), where head[b] is a bucket's first robot (-1: none),
    chain[i] the next robot of robot i's bucket, cx, cy each robot's cell and mask the bucket
    of a cell being `_bucket(cx, cy, mask)`."""
    n = x.shape[0]
    size = 1
    while size < 2 * n:
        size *= 2
    mask = size - 1
    head = np.full(size, -1, dtype=np.int64)
    chain = np.empty(n, dtype=np.int64)
    cx = np.empty(n, dtype=np.int64)
    cy = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx[i] = _cell(x[i], width)
        cy[i] = _cell(y[i], width)
        b = _bucket(cx[i], cy[i], mask)
        chain[i] = head[b]
        head[b] = i
    return head, chain, cx, cy, mask


@njit(cache=True)
def close_pairs(x, y, radius, reach, pairs):
    """Every robot pair (i < j) whose centres (x, y (N,), m) are closer than radius_i +
    radius_j + reach (m) into `pairs (K, 2)`, found through a grid of cells as wide as the
    farthest such pair, hashed into buckets (each a chain of robots). Returns how many there
    are; more than K means `pairs` was too small (only the first K are written)."""
    n = x.shape[0]
    width = 2.0 * radius.max() + reach
    head, chain, cx, cy, mask = _hashed_grid(x, y, width)
    found = 0
    for i in range(n):
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                qx = cx[i] + ox
                qy = cy[i] + oy
                j = head[_bucket(qx, qy, mask)]
                while j >= 0:
                    if j > i and cx[j] == qx and cy[j] == qy:
                        dx = x[j] - x[i]
                        dy = y[j] - y[i]
                        touch = radius[i] + radius[j] + reach
                        if dx * dx + dy * dy < touch * touch:
                            if found < pairs.shape[0]:
                                pairs[found, 0] = i
                                pairs[found, 1] = j
                            found += 1
                    j = chain[j]
    return found


@njit(cache=True)
def pairs_apart(pose, radius, margin, pairs, count, x0, y0, half_skin):
    """Whether no robot can touch another: 1 if every pair in `pairs[:count]` is farther
    apart than radius_i + radius_j + margin (m) and no robot has moved `half_skin` (m) or
    more from where it was, (x0, y0), when the pairs were listed; 0 if a listed pair is that
    close; -1 if the list is stale (a robot moved too far)."""
    limit = half_skin * half_skin
    for i in range(pose.shape[0]):
        dx = pose[i, 0] - x0[i]
        dy = pose[i, 1] - y0[i]
        if dx * dx + dy * dy >= limit:
            return -1
    for k in range(count):
        i = pairs[k, 0]
        j = pairs[k, 1]
        dx = pose[j, 0] - pose[i, 0]
        dy = pose[j, 1] - pose[i, 1]
        touch = radius[i] + radius[j] + margin
        if dx * dx + dy * dy <= touch * touch:
            return 0
    return 1


# Declared types: the pursuers are a strided view of the poses, or a copy of the active rows
# once a robot is captured; one compiled version takes both.
@njit("Tuple((intp, float64))(float64[:, :], float64, float64)", cache=True)
def nearest(xy, gx, gy):
    """(index, squared distance m²) of the point of `xy (K, 2)`, K >= 1, nearest to (gx, gy),
    the first of equals (`np.argmin` of (x − gx)² + (y − gy)²)."""
    best = 0
    best_d2 = math.inf
    for k in range(xy.shape[0]):
        dx = xy[k, 0] - gx
        dy = xy[k, 1] - gy
        d2 = dx * dx + dy * dy
        if k == 0 or d2 < best_d2:
            best = k
            best_d2 = d2
    return best, best_d2


@njit(cache=True)
def sensed_obstacles(x, y, reach, circles, rows, cols):
    """(robot, obstacle) pairs, by robot then obstacle, where obstacle k's enclosing circle
    `circles[k]` [x, y, r] (m) has its surface within `reach[i]` (m) of robot i's centre
    (x[i], y[i]) (`World.sense`), into `rows`, `cols` (K,). Returns how many there are;
    more than K means the arrays were too small (only the first K are written)."""
    found = 0
    room = rows.shape[0]
    for i in range(x.shape[0]):
        for k in range(circles.shape[0]):
            dx = circles[k, 0] - x[i]
            dy = circles[k, 1] - y[i]
            if math.sqrt(dx * dx + dy * dy) - circles[k, 2] <= reach[i]:
                if found < room:
                    rows[found] = i
                    cols[found] = k
                found += 1
    return found


@njit(cache=True)
def sensed_robots(x, y, radius, reach, width, rows, cols):
    """(robot i, robot j) pairs, i != j, by i then j, where robot j's disc is within
    `reach[i]` (m) of robot i's centre (`World.sense`), into `rows`, `cols` (K,). Only the
    robots of i's grid cell and the neighbouring ones are measured: `width` (m) must be at
    least the largest reach plus the largest radius. Returns how many pairs there are; more
    than K means the arrays were too small (only the first K are written)."""
    n = x.shape[0]
    head, chain, cx, cy, mask = _hashed_grid(x, y, width)
    near = np.empty(n, dtype=np.int64)
    found = 0
    room = rows.shape[0]
    for i in range(n):
        count = 0
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                qx = cx[i] + ox
                qy = cy[i] + oy
                j = head[_bucket(qx, qy, mask)]
                while j >= 0:
                    if j != i and cx[j] == qx and cy[j] == qy:
                        dx = x[j] - x[i]
                        dy = y[j] - y[i]
                        if math.sqrt(dx * dx + dy * dy) - radius[j] <= reach[i]:
                            # Insertion into the row's sorted list: it holds a few dozen.
                            at = count
                            while at > 0 and near[at - 1] > j:
                                near[at] = near[at - 1]
                                at -= 1
                            near[at] = j
                            count += 1
                    j = chain[j]
        for c in range(count):
            if found < room:
                rows[found] = i
                cols[found] = near[c]
            found += 1
    return found
