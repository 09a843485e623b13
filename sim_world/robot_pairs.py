"""Which robots might touch: a list of the robot pairs that are close, kept over the ticks.

The world steps pymunk only on a tick where a contact could exist or begin; this answers the
robot-robot half of that question cheaply. At a listing, every pair whose centres are closer
than r_i + r_j + margin + SKIN is kept (a Verlet list, as the clearance tracker's). While no
robot has moved SKIN / 2 or more from where it was then, a pair not listed is still farther
apart than r_i + r_j + margin, so only the listed pairs need measuring. The compiled
functions are `step_kernel.close_pairs` and `step_kernel.pairs_apart`.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from sim_world.geometry import FloatArray, IntArray

SKIN = 1.0
"""Reach (m) beyond touching of a listed pair; the list is rebuilt after a robot moved half."""


class RobotPairs:
    """`radius (N,)` the robots' radii (m); `margin` (m) the distance beyond touching at
    which a pair counts as possibly touching; `kernel` the `step_kernel` module."""

    def __init__(self, kernel: ModuleType, radius: FloatArray, margin: float) -> None:
        self._kernel = kernel
        self._radius = np.ascontiguousarray(radius, dtype=np.float64)
        self._margin = float(margin)
        n = len(radius)
        self._pairs: IntArray = np.zeros((max(16, 4 * n), 2), dtype=np.intp)
        self._count = 0
        self._x0: FloatArray = np.full(n, np.inf)  # stale until the first listing
        self._y0: FloatArray = np.full(n, np.inf)

    def apart(self, pose: FloatArray) -> bool:
        """True if no two robots at `pose (N, 3)` [x, y, θ] (m, m, rad) are within
        r_i + r_j + margin of each other."""
        status = self._measure(pose)
        if status < 0:
            self._list(pose)
            status = self._measure(pose)
        return bool(status == 1)

    def _measure(self, pose: FloatArray) -> int:
        return int(
            self._kernel.pairs_apart(
                pose,
                self._radius,
                self._margin,
                self._pairs,
                self._count,
                self._x0,
                self._y0,
                0.5 * SKIN,
            )
        )

    def _list(self, pose: FloatArray) -> None:
        x = np.ascontiguousarray(pose[:, 0])
        y = np.ascontiguousarray(pose[:, 1])
        reach = self._margin + SKIN
        found = int(self._kernel.close_pairs(x, y, self._radius, reach, self._pairs))
        if found > len(self._pairs):
            self._pairs = np.zeros((2 * found, 2), dtype=np.intp)
            found = int(self._kernel.close_pairs(x, y, self._radius, reach, self._pairs))
        self._count = found
        self._x0, self._y0 = x, y
