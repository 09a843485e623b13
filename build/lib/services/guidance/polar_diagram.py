"""The polar diagram of docs/METHOD.md §3: obstacle beams H1, the escape half H2, and H = H1 ∪ H2.

Sectors are held exactly, as unions of circular arcs: an `Arc` is a ccw arc from `start`
spanning `width` ∈ [0, 2π] rad. Overlapping beams are merged into one sector.

Beam half-width: the exact tangent angle β = asin(d/r) of a circle of radius d seen from
range r. The paper's eq. 40 writes tan β = d/r, which gives a narrower cone (atan(d/r) <
asin(d/r) for every 0 < d < r, by about 11 % of β at d/r = 0.5 and up to π/4 vs π/2 at the surface),
so directions it calls free can still hit the obstacle; we use asin.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import NamedTuple

from services.guidance.geometry import HALF_PI, PI, TWO_PI, angle_in_arc, wrap_angle

#: Edge marker of an arc side that is a boundary of the escape half, not of a beam.
ESCAPE_EDGE = -1


class Beam(NamedTuple):
    """Beam of one enlarged obstacle O_i = (x_i, y_i, d_i) seen from the robot (docs/METHOD.md §3;
    β_i is eq. 40 corrected to the exact tangent angle)."""

    direction: float  # λ_i, rad: direction of the obstacle's centre
    half_width: float  # β_i = asin(d_i / r_i), rad
    free_distance: float  # l_i = r_i − d_i, m
    distance: float  # r_i, m: range to the centre
    radius: float  # d_i, m: enlarged radius
    moving: bool = False  # a moving neighbour's velocity-obstacle beam (`velocity_obstacle`)

    @property
    def tangent_distance(self) -> float:
        """Distance from the robot to the tangent points, sqrt(r_i² − d_i²) (m)."""
        return math.sqrt(max(self.distance * self.distance - self.radius * self.radius, 0.0))

    def contains(self, angle: float) -> bool:
        """Whether direction `angle` lies in the beam, |wrap(γ − λ_i)| ≤ β_i."""
        return abs(wrap_angle(angle - self.direction)) <= self.half_width


def beam(x: float, y: float, cx: float, cy: float, d: float) -> Beam | None:
    """Beam of circle (cx, cy, d) seen from (x, y); None when (x, y) is inside (r ≤ d)."""
    dx = cx - x
    dy = cy - y
    r = math.hypot(dx, dy)
    if r <= d:
        return None
    return Beam(math.atan2(dy, dx), math.asin(d / r), r - d, r, d)


class Arc(NamedTuple):
    """A ccw sector from `start` (rad, wrapped) spanning `width` rad; `first`/`last` name the
    beams (indices into the diagram's beam list, or `ESCAPE_EDGE`) that bound it."""

    start: float
    width: float
    first: int
    last: int

    @property
    def end(self) -> float:
        """The ccw end direction, wrapped."""
        return wrap_angle(self.start + self.width)

    @property
    def is_full(self) -> bool:
        return self.width >= TWO_PI

    def contains(self, angle: float) -> bool:
        return angle_in_arc(angle, self.start, self.width)

    def as_pair(self) -> tuple[float, float]:
        """(start, end) ccw, wrapped; the full circle is (−π, π)."""
        if self.is_full:
            return (-PI, PI)
        return (self.start, self.end)


def beam_arc(b: Beam, index: int) -> Arc:
    """The sector [λ_i − β_i, λ_i + β_i] of a beam."""
    return Arc(wrap_angle(b.direction - b.half_width), 2.0 * b.half_width, index, index)


def escape_arc(los: float) -> Arc:
    """H2's blocked half: directions at least π/2 from the LOS (λ + π/2 .. λ + 3π/2)."""
    return Arc(wrap_angle(los + HALF_PI), PI, ESCAPE_EDGE, ESCAPE_EDGE)


def escape_sector(los: float) -> tuple[float, float]:
    """`escape_arc(los).as_pair()`, cheaply, for the obstacle-free hot path."""
    start = wrap_angle(los + HALF_PI)
    return (start, wrap_angle(start + PI))


def merge_arcs(arcs: Iterable[tuple[float, float, int, int]]) -> tuple[Arc, ...]:
    """Union of arcs as disjoint arcs sorted by start in [0, 2π); touching arcs merge.

    An arc that overlaps no other comes back unchanged (same floats)."""
    # Sweep over starts unrolled to [0, 2π); the last arc may wrap past 2π onto the first.
    keyed = [(a[0] % TWO_PI, a) for a in arcs]
    if not keyed:
        return ()
    keyed.sort(key=_first)
    # Entries: (unrolled start, unrolled end, width, first, last, original wrapped start);
    # the width is kept apart so that an arc nothing overlaps keeps its exact float.
    merged: list[tuple[float, float, float, int, int, float]] = []
    s, a = keyed[0]
    cs, ce, cw, cf, cl, c0 = s, s + a[1], a[1], a[2], a[3], a[0]
    for s, a in keyed[1:]:
        if s <= ce:
            e = s + a[1]
            if e > ce:
                ce = e
                cw = e - cs
                cl = a[3]
        else:
            merged.append((cs, ce, cw, cf, cl, c0))
            cs, ce, cw, cf, cl, c0 = s, s + a[1], a[1], a[2], a[3], a[0]
    merged.append((cs, ce, cw, cf, cl, c0))
    while len(merged) > 1 and merged[-1][1] >= merged[0][0] + TWO_PI:
        head = merged.pop(0)
        tail = merged[-1]
        if head[1] + TWO_PI > tail[1]:
            end = head[1] + TWO_PI
            merged[-1] = (tail[0], end, end - tail[0], tail[3], head[4], tail[5])
    last = merged[-1]
    if last[2] >= TWO_PI:
        return (Arc(-PI, TWO_PI, last[3], last[4]),)
    return tuple(_new_arc(Arc, (m[5], m[2], m[3], m[4])) for m in merged)


def _first(item: tuple[float, object]) -> float:
    return item[0]


_new_arc = tuple.__new__


class FreeDirection(NamedTuple):
    """A free direction of H and what bounds it: `edge` is a beam index, `ESCAPE_EDGE`, or
    None when the queried direction itself is free; `sign` is +1 past a sector's ccw end,
    −1 before its start, 0 when `edge` is None."""

    direction: float
    edge: int | None
    sign: int


class PolarDiagram:
    """H1 from the given beams, H2 from the LOS, H = H1 ∪ H2 (docs/METHOD.md §3)."""

    def __init__(self, los: float, beams: Sequence[Beam]) -> None:
        self.los = los
        self.beams = tuple(beams)
        self._sectors: tuple[Arc, ...] | None = None
        self._h_sectors: tuple[Arc, ...] | None = None

    @property
    def sectors(self) -> tuple[Arc, ...]:
        """H1's blocked sectors: the beams, merged where they overlap (built on first use)."""
        if self._sectors is None:
            self._sectors = merge_arcs(self._beam_arcs())
        return self._sectors

    def _beam_arcs(self) -> list[tuple[float, float, int, int]]:
        arcs = []
        for i, b in enumerate(self.beams):
            start = b[0] - b[1]
            if start <= -PI:  # b[0] ∈ (−π, π] and b[1] ≤ π/2, so one turn suffices
                start += TWO_PI
            arcs.append((start, 2.0 * b[1], i, i))
        return arcs

    def h1(self, angle: float) -> int:
        """H1(γ): the number of beams covering direction γ."""
        return sum(1 for b in self.beams if b.contains(angle))

    def h2(self, angle: float) -> int:
        """H2(γ): 0 on the pursuit half (λ − π/2, λ + π/2), 1 on the escape half."""
        return 0 if abs(wrap_angle(angle - self.los)) < HALF_PI else 1

    def h(self, angle: float) -> int:
        """H(γ) = H1 ∪ H2: 1 where blocked, 0 where free."""
        return 1 if self.h2(angle) or self.h1(angle) else 0

    def is_free(self, angle: float) -> bool:
        return self.h(angle) == 0

    def h_sectors(self) -> tuple[Arc, ...]:
        """The blocked sectors of H: H1's sectors merged with the escape half."""
        if self._h_sectors is None:
            # One merge of the raw beams when H1's sectors were not needed.
            arcs = self._beam_arcs() if self._sectors is None else list(self._sectors)
            arcs.append(escape_arc(self.los))
            self._h_sectors = merge_arcs(arcs)
        return self._h_sectors

    def blocked(self) -> tuple[tuple[float, float], ...]:
        """`h_sectors()` as ccw (start, end) pairs, the form `Decision.blocked` carries."""
        return tuple(a.as_pair() for a in self.h_sectors())

    def sector_containing(self, angle: float) -> Arc | None:
        """The merged H1 sector that contains direction γ, if any."""
        for a in self.sectors:
            if a.contains(angle):
                return a
        return None

    def sector_of_beam(self, index: int) -> Arc:
        """The merged H1 sector that beam `index` belongs to."""
        found = self.sector_containing(self.beams[index].direction)
        if found is None:  # unreachable: a beam's centre is inside its own sector
            raise RuntimeError(f"beam {index} is in no sector")
        return found

    def gaps(self, sector: Arc, sectors: Sequence[Arc] | None = None) -> tuple[float, float]:
        """Free angular gaps (rad) before `sector`'s start (cw) and after its end (ccw)."""
        arcs = self.sectors if sectors is None else sectors
        if len(arcs) <= 1:
            g = TWO_PI - sector.width
            return g, g
        i = next(k for k, a in enumerate(arcs) if a is sector or a == sector)
        prev = arcs[i - 1]
        nxt = arcs[(i + 1) % len(arcs)]
        before = (sector.start - (prev.start + prev.width)) % TWO_PI
        after = (nxt.start - (sector.start + sector.width)) % TWO_PI
        return before, after

    def edge_direction(
        self, sector: Arc, sign: int, margin: float, sectors: Sequence[Arc] | None = None
    ) -> float:
        """The direction `margin` rad past `sector`'s end (sign +1) or before its start (−1),
        kept inside the neighbouring free gap (at most half of it)."""
        before, after = self.gaps(sector, sectors)
        if sign > 0:
            return wrap_angle(sector.start + sector.width + min(margin, 0.5 * after))
        return wrap_angle(sector.start - min(margin, 0.5 * before))

    def free_direction_closest(self, target: float, margin: float) -> FreeDirection | None:
        """The free direction of H closest to `target`: `target` itself when free, else just
        past the nearer edge of the blocked H-sector containing it; None when H is full."""
        arcs = self.h_sectors()
        holder = next((a for a in arcs if a.contains(target)), None)
        if holder is None:
            return FreeDirection(target, None, 0)
        if holder.is_full:
            return None
        to_start = (target - holder.start) % TWO_PI
        to_end = holder.width - to_start
        if to_end < to_start:
            return FreeDirection(self.edge_direction(holder, 1, margin, arcs), holder.last, 1)
        return FreeDirection(self.edge_direction(holder, -1, margin, arcs), holder.first, -1)
