"""Per-tick distance from every robot centre to the nearest obstacle surface, kept cheap.

Each robot carries a short candidate list of obstacle primitives (a Verlet list, as in
molecular dynamics): at a refresh, with d_min the distance to the nearest primitive, every
primitive closer than d_min + 2·SKIN is kept. While the robot has travelled less than SKIN
since (path length bounds displacement), no other primitive can be the nearest, so the distance
over the candidates is exact. A tick then costs O(N·K) with K the few nearby primitives instead
of O(N·P) over all of them. The distance to a polygon is unsigned here (0 on its boundary);
a centre inside a polygon is only possible while the robot overlaps it, which the world sees
as a pymunk contact and answers with the exact signed distance.
"""

from __future__ import annotations

import numpy as np

from sim_world.geometry import FloatArray, IntArray, ObstacleGeometry, point_segment_distance

SKIN = 0.4
"""Travel (m) after which a robot's candidate list is rebuilt: small keeps the lists short
(they are padded to the longest one); refreshes are cheap and batched (see `update`)."""


class ClearanceTracker:
    """`max_step (N,)` bounds each robot's travel per update (speed · dt, m)."""

    def __init__(self, geometry: ObstacleGeometry, xy: FloatArray, max_step: FloatArray) -> None:
        self.geometry = geometry
        n = len(xy)
        # Refreshes run every `every` updates, for the robots that could exceed SKIN before
        # the next one: fewer, larger numpy calls than a handful of rows on every tick.
        top = float(np.max(max_step)) if n else 0.0
        self.every = max(1, int(SKIN / (4.0 * top))) if top > 0.0 else 1
        self.early: FloatArray = SKIN - self.every * np.asarray(max_step, dtype=np.float64)
        self._count = 0
        self.travel: FloatArray = np.zeros(n)
        self.cand: IntArray = np.full((n, 1), geometry.n_prims, dtype=np.intp)
        # The candidates' primitive rows, gathered at refresh: (6, K, N), so each component is
        # a contiguous (K, N) array and the minimum over candidates is elementwise.
        self.table: FloatArray = self._gather(self.cand)
        self._rows: list[tuple[float, float, float, float, float, float]] = []
        self._travel_one = 0.0
        self._refresh(np.arange(n), xy)
        # Spread the refreshes over ticks: robots moving at equal speeds would otherwise all
        # refresh on the same tick. Starting with some travel only refreshes earlier (safe).
        self.travel[:] = SKIN * ((np.arange(n) * 0.6180339887498949) % 1.0)

    def _refresh(self, rows: IntArray, xy: FloatArray) -> None:
        g = self.geometry
        d = g.primitive_distance(xy[rows])  # (R, P)
        keep = d <= d.min(axis=1, keepdims=True) + 2.0 * SKIN
        k_new = int(keep.sum(axis=1).max())
        if k_new > self.cand.shape[1]:
            pad = np.full((len(self.cand), k_new - self.cand.shape[1]), g.n_prims, dtype=np.intp)
            self.cand = np.concatenate([self.cand, pad], axis=1)
            self.table = self._gather(self.cand)
        k = self.cand.shape[1]
        order = np.argsort(np.where(keep, d, np.inf), axis=1, kind="stable")[:, :k]
        kept = np.take_along_axis(keep, order, axis=1)
        self.cand[rows] = np.where(kept, order, g.n_prims)
        self.table[:, :, rows] = self._gather(self.cand[rows])
        self.travel[rows] = 0.0
        self._travel_one = 0.0
        if len(self.travel) == 1:
            self._rows = [
                tuple(float(c) for c in g.prims[p])  # type: ignore[misc]
                for p in self.cand[0]
                if p < g.n_prims
            ]

    def _gather(self, cand: IntArray) -> FloatArray:
        return np.ascontiguousarray(np.transpose(self.geometry.prims[cand], (2, 1, 0)))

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
        ax, ay, ux, uy, inv, r = self.table
        dx = xy[:, 0] - ax
        dy = xy[:, 1] - ay
        t = dx * ux
        t += dy * uy
        t *= inv
        np.clip(t, 0.0, 1.0, out=t)
        dx -= t * ux
        dy -= t * uy
        # sqrt of squares: np.hypot is several times slower here.
        dx *= dx
        dy *= dy
        dx += dy
        d: FloatArray = np.sqrt(dx, out=dx)
        d -= r
        best: FloatArray = d[0].copy()
        for row in d[1:]:
            np.minimum(best, row, out=best)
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
