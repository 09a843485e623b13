"""Obstacle geometry: convex polygons, enclosing circles, distances to real obstacle surfaces.

Units: metres. A circle is `(cx, cy, r)`; a polygon is a sequence of `(x, y)` vertices, convex,
stored counter-clockwise. Every obstacle is decomposed into *primitives*: capsules (a segment
swept by a radius). A circle is a degenerate segment of radius r; a polygon contributes its
edges with radius 0. The unsigned distance from a point to a primitive is
`dist(point, segment) - radius`, which vectorizes over many points and primitives at once.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
Point = tuple[float, float]

_FAR = 1.0e15
"""Coordinate of the padding primitive: farther than anything in a world."""


def polygon_area(points: Sequence[Point]) -> float:
    """Signed area (m²), positive for counter-clockwise vertices (shoelace formula)."""
    total = 0.0
    n = len(points)
    for k in range(n):
        x0, y0 = points[k]
        x1, y1 = points[(k + 1) % n]
        total += x0 * y1 - x1 * y0
    return 0.5 * total


def convex_ccw(points: Sequence[Point]) -> tuple[Point, ...]:
    """The vertices counter-clockwise; ValueError unless they form a strictly convex polygon."""
    if len(points) < 3:
        raise ValueError(f"a polygon needs at least 3 points (got {len(points)})")
    area = polygon_area(points)
    scale = max(max(abs(x), abs(y)) for x, y in points) or 1.0
    if abs(area) <= 1e-12 * scale * scale:
        raise ValueError("polygon has zero area")
    pts = tuple((float(x), float(y)) for x, y in points)
    if area < 0.0:
        pts = pts[::-1]
    n = len(pts)
    for k in range(n):
        ax, ay = pts[k]
        bx, by = pts[(k + 1) % n]
        cx, cy = pts[(k + 2) % n]
        cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        if cross <= 0.0:
            raise ValueError(f"polygon is not strictly convex at vertex {(k + 1) % n}")
    return pts


def _circle_two(a: Point, b: Point) -> tuple[float, float, float]:
    cx, cy = 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])
    return cx, cy, 0.5 * math.dist(a, b)


def _circle_three(a: Point, b: Point, c: Point) -> tuple[float, float, float] | None:
    ax, ay = a
    bx, by = b
    cx, cy = c
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if abs(d) < 1e-12:
        return None
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return ux, uy, math.dist((ux, uy), a)


def enclosing_circle(points: Sequence[Point]) -> tuple[float, float, float]:
    """The smallest circle `(cx, cy, r)` containing every point.

    Brute force over the circles through two and three vertices: polygons here have a handful
    of vertices, and this runs once per obstacle at load time.
    """
    pts = [(float(x), float(y)) for x, y in points]
    best: tuple[float, float, float] | None = None

    def contains(c: tuple[float, float, float]) -> bool:
        tol = 1e-9 * max(1.0, c[2])
        return all(math.dist((c[0], c[1]), p) <= c[2] + tol for p in pts)

    candidates: list[tuple[float, float, float]] = [
        _circle_two(a, b) for a, b in itertools.combinations(pts, 2)
    ]
    for a, b, c in itertools.combinations(pts, 3):
        circle = _circle_three(a, b, c)
        if circle is not None:
            candidates.append(circle)
    for circle in candidates:
        if (best is None or circle[2] < best[2]) and contains(circle):
            best = circle
    if best is None:  # unreachable for >= 2 distinct points; kept for type narrowing
        raise ValueError("cannot enclose the polygon")
    return best


class Shape(NamedTuple):
    """One obstacle's real shape: `points` (CCW) for a polygon, else a circle of `radius`."""

    x: float
    y: float
    radius: float
    points: tuple[Point, ...] | None


def circle_shape(cx: float, cy: float, r: float) -> Shape:
    return Shape(float(cx), float(cy), float(r), None)


def polygon_shape(points: Sequence[Point]) -> Shape:
    """A convex polygon, its `x, y, radius` the enclosing circle (what guidance sees)."""
    ccw = convex_ccw(points)
    cx, cy, r = enclosing_circle(ccw)
    return Shape(cx, cy, r, ccw)


class ObstacleGeometry:
    """Vectorized distances from points to a fixed set of obstacle surfaces.

    `prims` is a `(P + 1, 6)` table `[ax, ay, ux, uy, inv_len2, radius]` of capsules (segment
    from a to a + u), with one far padding row at index P so that padded index arrays need no
    masks. `owner[p]` is the obstacle a primitive belongs to; primitives are grouped by owner.
    """

    def __init__(self, shapes: Sequence[Shape]) -> None:
        self.shapes = tuple(shapes)
        rows: list[tuple[float, float, float, float, float, float]] = []
        owner: list[int] = []
        starts: list[int] = []
        edge_rows: list[tuple[float, float, float]] = []  # outward normal nx, ny, offset
        edge_owner: list[int] = []
        for k, s in enumerate(self.shapes):
            starts.append(len(rows))
            if s.points is None:
                rows.append((s.x, s.y, 0.0, 0.0, 0.0, s.radius))
                owner.append(k)
                continue
            n = len(s.points)
            for j in range(n):
                ax, ay = s.points[j]
                bx, by = s.points[(j + 1) % n]
                ux, uy = bx - ax, by - ay
                length2 = ux * ux + uy * uy
                rows.append((ax, ay, ux, uy, 1.0 / length2, 0.0))
                owner.append(k)
                length = math.sqrt(length2)
                nx, ny = uy / length, -ux / length  # outward for CCW vertices
                edge_rows.append((nx, ny, nx * ax + ny * ay))
                edge_owner.append(k)
        rows.append((_FAR, _FAR, 0.0, 0.0, 0.0, 0.0))
        self.prims: FloatArray = np.array(rows, dtype=np.float64)
        self.owner: IntArray = np.array(owner, dtype=np.intp)
        self.starts: IntArray = np.array(starts, dtype=np.intp)
        self.count = len(self.shapes)
        self.n_prims = len(owner)
        self.circles: FloatArray = np.array(
            [(s.x, s.y, s.radius) for s in self.shapes], dtype=np.float64
        ).reshape(-1, 3)
        self._edges: FloatArray = np.array(edge_rows, dtype=np.float64).reshape(-1, 3)
        self._edge_owner: IntArray = np.array(edge_owner, dtype=np.intp)
        self._polygon_ids: IntArray = np.unique(self._edge_owner)
        self._edge_starts: IntArray = np.searchsorted(self._edge_owner, self._polygon_ids)

    def primitive_distance(self, xy: FloatArray, index: IntArray | None = None) -> FloatArray:
        """Capsule distances (m) from points `xy (K, 2)` to primitives.

        `index` None: all primitives, result `(K, P)`; else an int array `(K, J)` of primitive
        indices per point (P is the far padding row), result `(K, J)`. Distances are negative
        inside a circle, never inside a polygon (edges are unsigned).
        """
        if index is None:
            g = self.prims[None, : self.n_prims, :]
            px = xy[:, 0:1]
            py = xy[:, 1:2]
        else:
            g = self.prims[index]
            px = xy[:, 0:1]
            py = xy[:, 1:2]
        dx = px - g[..., 0]
        dy = py - g[..., 1]
        ux = g[..., 2]
        uy = g[..., 3]
        t = np.clip((dx * ux + dy * uy) * g[..., 4], 0.0, 1.0)
        ex = dx - t * ux
        ey = dy - t * uy
        return np.sqrt(ex * ex + ey * ey) - g[..., 5]

    def surface_distance(self, xy: FloatArray) -> FloatArray:
        """Signed distance (m) from each point `xy (K, 2)` to each obstacle's real surface,
        `(K, M)`: negative inside (circle or convex polygon)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if self.count == 0:
            return np.zeros((len(xy), 0))
        d = np.minimum.reduceat(self.primitive_distance(xy), self.starts, axis=1)
        if len(self._polygon_ids):
            e = self._edges
            side = xy[:, 0:1] * e[:, 0] + xy[:, 1:2] * e[:, 1] - e[:, 2]
            inside = np.maximum.reduceat(side, self._edge_starts, axis=1)  # (K, n_polygons)
            cols = d[:, self._polygon_ids]
            d[:, self._polygon_ids] = np.where(inside < 0.0, inside, cols)
        return d


def point_segment_distance(
    px: float, py: float, ax: float, ay: float, ux: float, uy: float, inv_len2: float
) -> float:
    """Scalar distance (m) from a point to the segment from a to a + u (`math` only)."""
    dx = px - ax
    dy = py - ay
    t = (dx * ux + dy * uy) * inv_len2
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    return math.hypot(dx - t * ux, dy - t * uy)
