"""Per-tick distance from every robot centre to the nearest obstacle surface, kept cheap.

Each robot carries a short candidate list of obstacle primitives (a Verlet list, as in
molecular dynamics): at a refresh, with d_min the distance to the nearest primitive, every
primitive closer than d_min + 2·SKIN is kept. While the robot has travelled less than SKIN
since (path length bounds displacement), no other primitive can be the nearest, so the distance
over the candidates is exact. A tick then costs O(S), S the total number of (robot, nearby
primitive) pairs (a few per robot), instead of O(N·P). The pairs are stored flat, sorted by
robot, and reduced with `np.minimum.reduceat`.

The distance to a polygon is unsigned here (0 on its boundary): a centre inside a polygon is
only possible while the robot overlaps it, which the world sees as a pymunk contact and
answers with the exact signed distance.
"""

from __future__ import annotations

import numpy as np

from sim_world.geometry import FloatArray, IntArray, ObstacleGeometry, point_segment_distance

SKIN = 0.5
"""Travel (m) after which a robot's candidate list is rebuilt."""


class ClearanceTracker:
    """`max_step (N,)` bounds each robot's travel per update (speed · dt, m)."""

    def __init__(self, geometry: ObstacleGeometry, xy: FloatArray, max_step: FloatArray) -> None:
        self.geometry = geometry
        n = len(xy)
        self.n = n
        # Refreshes run every `every` updates, for the robots that could exceed SKIN before
        # the next one: fewer, larger numpy calls than a handful of rows on every tick.
        top = float(np.max(max_step)) if n else 0.0
        self.every = max(1, int(SKIN / (4.0 * top))) if top > 0.0 else 1
        self.early: FloatArray = SKIN - self.every * np.asarray(max_step, dtype=np.float64)
        self._count = 0
        self.travel: FloatArray = np.zeros(n)
        self._cols: FloatArray = np.ascontiguousarray(geometry.prims[: geometry.n_prims].T)
        self._robot: IntArray = np.zeros(0, dtype=np.intp)  # pair -> robot, sorted
        self._prim: IntArray = np.zeros(0, dtype=np.intp)  # pair -> primitive
        self._rows: list[tuple[float, float, float, float, float, float]] = []
        self._travel_one = 0.0
        self._refresh(np.arange(n), xy)
        # Spread the refreshes over ticks: robots moving at equal speeds would otherwise all
        # refresh on the same tick. Starting with some travel only refreshes earlier (safe).
        self.travel[:] = SKIN * ((np.arange(n) * 0.6180339887498949) % 1.0)

    def _refresh(self, rows: IntArray, xy: FloatArray) -> None:
        g = self.geometry
        c = self._cols
        px = xy[rows, 0:1]
        py = xy[rows, 1:2]
        dx = px - c[0]
        dy = py - c[1]
        t = np.clip((dx * c[2] + dy * c[3]) * c[4], 0.0, 1.0)
        ex = dx - t * c[2]
        ey = dy - t * c[3]
        d = np.sqrt(ex * ex + ey * ey) - c[5]  # (R, P)
        keep = d <= d.min(axis=1, keepdims=True) + 2.0 * SKIN
        new_row, new_prim = np.nonzero(keep)
        refreshed = np.zeros(self.n, dtype=bool)
        refreshed[rows] = True
        old = ~refreshed[self._robot]
        robot = np.concatenate([self._robot[old], rows[new_row]])
        prim = np.concatenate([self._prim[old], new_prim])
        order = np.argsort(robot, kind="stable")
        self._robot = robot[order]
        self._prim = prim[order]
        counts = np.bincount(self._robot, minlength=self.n)  # every robot keeps >= 1 pair
        self._starts: IntArray = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        self._table: FloatArray = np.ascontiguousarray(self._cols[:, self._prim])  # (6, S)
        self.travel[rows] = 0.0
        self._travel_one = 0.0
        if self.n == 1:
            self._rows = [
                tuple(float(v) for v in g.prims[p])  # type: ignore[misc]
                for p in self._prim.tolist()
            ]

    def update(self, xy: FloatArray, step_length: FloatArray) -> FloatArray:
        """Distances (m) from robot centres `xy (N, 2)` to the nearest primitive, after each
        robot moved `step_length (N,)` m along its path."""
        self.travel += step_length
        self._count += 1
        if self._count >= self.every:
            self._count = 0
            stale = np.flatnonzero(self.travel > self.early)
            if len(stale):
                self._refresh(stale, xy)
        ax, ay, ux, uy, inv, r = self._table
        robot = self._robot
        dx = xy[:, 0][robot]
        dx -= ax
        dy = xy[:, 1][robot]
        dy -= ay
        t = dx * ux
        t += dy * uy
        t *= inv
        np.maximum(t, 0.0, out=t)
        np.minimum(t, 1.0, out=t)
        dx -= t * ux
        dy -= t * uy
        # sqrt of squares: np.hypot is several times slower here.
        dx *= dx
        dy *= dy
        dx += dy
        d = np.sqrt(dx, out=dx)
        d -= r
        best: FloatArray = np.minimum.reduceat(d, self._starts)
        return best

    def update_one(self, x: float, y: float, step_length: float) -> float:
        """The scalar path of `update` for a world of one robot."""
        self._travel_one += step_length
        if self._travel_one > SKIN:
            self._refresh(np.zeros(1, dtype=np.intp), np.array([[x, y]]))
        best = float("inf")
        for ax, ay, ux, uy, inv, r in self._rows:
            d = point_segment_distance(x, y, ax, ay, ux, uy, inv) - r
            if d < best:
                best = d
        return best
