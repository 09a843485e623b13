"""Per-tick distance from every robot centre to the nearest obstacle surface, kept cheap.

Each robot carries a short candidate list of obstacle primitives (a Verlet list, as in
molecular dynamics): at a refresh, with d_min the distance to the nearest primitive and the
robot's skin s = max(SKIN, FAR_SKIN · d_min), every primitive closer than d_min + 2 s is kept.
While the robot has travelled less than s since (path length bounds displacement), no other
primitive can be the nearest, so the distance over the candidates is exact, whenever the list
was refreshed. A robot far from every obstacle gets a thicker skin: its list stays valid over
a longer path and holds few primitives all the same (measured at 1000 robots, `swarm-1000`:
FAR_SKIN = 0.25 refreshes a list every ~400 ticks instead of ~35). A tick then costs O(S), S the
number of (robot, nearby primitive) pairs (a few per robot), instead of O(N·P). Robot i's
candidates are `candidates[i, :counts[i]]`; a world of several robots measures them in its
compiled step (`step_kernel.clearances`), a world of one robot with `update_one`.

The distance to a polygon is unsigned here (0 on its boundary): a centre inside a polygon is
only possible while the robot overlaps it, which the world sees as a pymunk contact and
answers with the exact signed distance.
"""

from __future__ import annotations

import numpy as np

from sim_world.geometry import FloatArray, IntArray, ObstacleGeometry, point_segment_distance

SKIN = 0.5
"""Least travel (m) after which a robot's candidate list is rebuilt."""
FAR_SKIN = 0.25
"""A robot's skin as a share of its distance to the nearest primitive, when that is more."""


class ClearanceTracker:
    """`max_step (N,)` bounds each robot's travel per update (speed · dt, m).

    `travel (N,)` is each robot's path length (m) since its list was built; the caller adds
    every step to it (`update_one` does for one robot)."""

    def __init__(self, geometry: ObstacleGeometry, xy: FloatArray, max_step: FloatArray) -> None:
        self.geometry = geometry
        n = len(xy)
        self.n = n
        # Refreshes run every `every` updates, for the robots that could exceed SKIN before
        # the next one: fewer, larger numpy calls than a handful of rows on every tick.
        top = float(np.max(max_step)) if n else 0.0
        self.every = max(1, int(SKIN / (4.0 * top))) if top > 0.0 else 1
        self._ahead: FloatArray = self.every * np.asarray(max_step, dtype=np.float64)
        self.skin: FloatArray = np.full(n, SKIN)
        """(N,) each robot's skin (m): its list is exact while it travels less"""
        self.early: FloatArray = self.skin - self._ahead
        self._count = 0
        self.travel: FloatArray = np.zeros(n)
        self.prims: FloatArray = np.ascontiguousarray(geometry.prims)
        """(P + 1, 6) the primitives' table (`ObstacleGeometry.prims`)"""
        self._cols: FloatArray = np.ascontiguousarray(geometry.prims[: geometry.n_prims].T)
        self.candidates: IntArray = np.zeros((n, 1), dtype=np.intp)
        """(N, C) rows of `prims`: robot i's candidates are `candidates[i, :counts[i]]`"""
        self.counts: IntArray = np.zeros(n, dtype=np.intp)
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
        t = np.minimum(
            np.maximum((dx * c[2] + dy * c[3]) * c[4], 0.0), 1.0
        )  # np.clip's wrapper is slow
        ex = dx - t * c[2]
        ey = dy - t * c[3]
        d = np.sqrt(ex * ex + ey * ey) - c[5]  # (R, P)
        nearest = d.min(axis=1, keepdims=True)
        skin = np.maximum(SKIN, FAR_SKIN * nearest)
        keep = d <= nearest + 2.0 * skin
        new_row, new_prim = np.nonzero(keep)  # by row, then by primitive
        counts = np.count_nonzero(keep, axis=1)
        width = int(counts.max())
        if width > self.candidates.shape[1]:
            wider = np.zeros((self.n, width), dtype=np.intp)
            wider[:, : self.candidates.shape[1]] = self.candidates
            self.candidates = wider
        first = np.cumsum(counts) - counts
        self.candidates[rows[new_row], np.arange(len(new_row)) - first[new_row]] = new_prim
        self.counts[rows] = counts
        self.skin[rows] = skin[:, 0]
        self.early[rows] = skin[:, 0] - self._ahead[rows]
        self.travel[rows] = 0.0
        self._travel_one = 0.0
        if self.n == 1:
            self._rows = [
                tuple(float(v) for v in g.prims[p])  # type: ignore[misc]
                for p in self.candidates[0, : self.counts[0]].tolist()
            ]

    def refresh_due(self, xy: FloatArray) -> None:
        """Count one update of robot centres `xy (N, 2)` (m), after `travel` has taken its
        step: on every `every`-th, rebuild the lists of the robots that could travel more
        than SKIN before the next rebuild."""
        self._count += 1
        if self._count >= self.every:
            self._count = 0
            stale = np.flatnonzero(self.travel > self.early)
            if len(stale):
                self._refresh(stale, xy)

    def distance(self, xy: FloatArray) -> FloatArray:
        """(N,) distances (m) from robot centres `xy (N, 2)` to the nearest primitive,
        measured against every primitive (the same floats as the candidates give)."""
        return self.geometry.primitive_distance(xy).min(axis=1)

    def update_one(self, x: float, y: float, step_length: float) -> float:
        """Distance (m) from the one robot's centre (x, y) to the nearest primitive, after
        it moved `step_length` m along its path (a world of one robot)."""
        self._travel_one += step_length
        if self._travel_one > self.skin[0]:
            self._refresh(np.zeros(1, dtype=np.intp), np.array([[x, y]]))
        best = float("inf")
        for ax, ay, ux, uy, inv, r in self._rows:
            d = point_segment_distance(x, y, ax, ay, ux, uy, inv) - r
            if d < best:
                best = d
        return best
