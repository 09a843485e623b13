"""Polar diagram geometry on hand-computed cases (docs/METHOD.md §3), and geometry helpers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.guidance.geometry import relative_rates, wrap_angle
from services.guidance.polar_diagram import (
    ESCAPE_EDGE,
    Arc,
    Beam,
    PolarDiagram,
    beam,
    escape_sector,
    merge_arcs,
)

PI = math.pi


def test_wrap_angle_range_and_arrays() -> None:
    assert wrap_angle(PI) == PI
    assert wrap_angle(-PI) == PI
    assert wrap_angle(3 * PI) == pytest.approx(PI)
    assert wrap_angle(0.3) == 0.3
    assert wrap_angle(2 * PI + 0.3) == pytest.approx(0.3)
    a = np.array([-PI, PI, 7.0, -7.0, 0.1, -1e-18])
    out = wrap_angle(a)
    assert np.all((out > -PI) & (out <= PI))
    assert out == pytest.approx(np.array([PI, PI, 7.0 - 2 * PI, 2 * PI - 7.0, 0.1, -1e-18]))


@given(st.floats(-1e4, 1e4))
def test_wrap_angle_property(a: float) -> None:
    w = wrap_angle(a)
    assert -PI < w <= PI
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)
    assert wrap_angle(np.array([a]))[0] == pytest.approx(w, abs=1e-12)


def test_relative_rates_eq11_matches_finite_difference() -> None:
    # Robot at origin heading 0.3 at 1.25; goal at (4, 3) heading 2.0 at 1.0.
    vr, thr, vg, thg = 1.25, 0.3, 1.0, 2.0
    r0 = 5.0
    lam0 = math.atan2(3.0, 4.0)
    r_dot, lam_dot = relative_rates(r0, lam0, vr, thr, vg, thg)
    h = 1e-6
    gx, gy = 4.0 + vg * math.cos(thg) * h, 3.0 + vg * math.sin(thg) * h
    rx, ry = vr * math.cos(thr) * h, vr * math.sin(thr) * h
    r1 = math.hypot(gx - rx, gy - ry)
    lam1 = math.atan2(gy - ry, gx - rx)
    assert r_dot == pytest.approx((r1 - r0) / h, rel=1e-5)
    assert lam_dot == pytest.approx((lam1 - lam0) / h, rel=1e-5)


def test_beam_uses_exact_tangent_angle() -> None:
    b = beam(0.0, 0.0, 2.0, 0.0, 1.0)
    assert b is not None
    assert b.half_width == pytest.approx(PI / 6)  # asin(1/2), not atan(1/2) ≈ 0.4636
    assert b.half_width > math.atan(0.5)
    assert b.direction == 0.0
    assert b.free_distance == pytest.approx(1.0)
    assert b.tangent_distance == pytest.approx(math.sqrt(3.0))
    # The tangent direction just grazes the circle: distance from centre to that ray is d.
    ray = (math.cos(b.half_width), math.sin(b.half_width))
    assert abs(2.0 * ray[1]) == pytest.approx(1.0)
    assert beam(0.0, 0.0, 0.5, 0.0, 1.0) is None  # inside


def _arc(start: float, width: float, i: int = 0) -> Arc:
    return Arc(start, width, i, i)


def test_merge_overlapping_disjoint_and_touching() -> None:
    merged = merge_arcs([_arc(0.1, 0.2, 1), _arc(0.0, 0.2, 0), _arc(1.0, 0.1, 2)])
    assert np.array([(a.start, a.width) for a in merged]) == pytest.approx(
        np.array([(0.0, 0.3), (1.0, 0.1)])
    )
    assert (merged[0].first, merged[0].last) == (0, 1)
    touching = merge_arcs([_arc(0.0, 0.5), _arc(0.5, 0.5)])
    assert len(touching) == 1
    assert touching[0].width == pytest.approx(1.0)
    nested = merge_arcs([_arc(0.0, 1.0, 0), _arc(0.2, 0.1, 1)])
    assert [(a.start, a.width, a.last) for a in nested] == [(0.0, 1.0, 0)]


def test_merge_across_pi_and_full_circle() -> None:
    # [3.0, 3.5] crosses π; [−3.0, −2.8] (≡ [3.28, 3.48]) lies inside it, [−2.9, −2.5] extends it.
    merged = merge_arcs([_arc(3.0, 0.5, 0), _arc(-3.0, 0.2, 1), _arc(-2.9, 0.4, 2)])
    assert len(merged) == 1
    assert merged[0].start == 3.0
    assert merged[0].end == pytest.approx(-2.5)
    assert merged[0].last == 2
    full = merge_arcs([_arc(0.0, 4.0), _arc(3.5, 3.0)])
    assert len(full) == 1 and full[0].is_full
    assert full[0].as_pair() == (-PI, PI)
    # An isolated arc comes back bit for bit.
    assert merge_arcs([_arc(-1.0, 0.3)]) == (_arc(-1.0, 0.3),)


@given(
    st.lists(st.tuples(st.floats(-PI, PI), st.floats(0.0, 2.0)), max_size=8),
    st.lists(st.floats(-PI, PI), min_size=1, max_size=20),
)
def test_merge_is_the_union(arcs: list[tuple[float, float]], probes: list[float]) -> None:
    items = [_arc(wrap_angle(s), w, i) for i, (s, w) in enumerate(arcs)]
    merged = merge_arcs(items)
    for a, b in itertools.pairwise(merged):  # disjoint, sorted
        assert (a.start % (2 * PI)) + a.width < (b.start % (2 * PI))
    for g in probes:
        in_any = any(a.contains(g) for a in items)
        in_union = any(m.contains(g) for m in merged)
        near_edge = any(
            min(abs(wrap_angle(g - a.start)), abs(wrap_angle(g - a.end))) < 1e-9 for a in items
        )
        assert in_any == in_union or near_edge


def _diagram() -> PolarDiagram:
    # LOS along +x. Beams: [−0.3, 0.1] and [0.0, 0.4] overlap; [1.0, 1.2]; one across π/2.
    beams = [
        Beam(-0.1, 0.2, 3.0, 5.0, 1.0),
        Beam(0.2, 0.2, 4.0, 6.0, 1.2),
        Beam(1.1, 0.1, 5.0, 10.0, 1.0),
        Beam(1.6, 0.1, 6.0, 10.0, 1.0),
    ]
    return PolarDiagram(0.0, beams)


def test_h1_h2_h() -> None:
    d = _diagram()
    assert d.h1(0.05) == 2  # both overlapping beams
    assert d.h1(-0.25) == 1
    assert d.h1(0.7) == 0
    assert d.h2(0.0) == 0 and d.h2(PI) == 1
    assert d.h2(PI / 2) == 1 and d.h2(-PI / 2) == 1  # the pursuit half is open
    assert d.h2(PI / 2 - 1e-9) == 0
    assert d.h(0.7) == 0 and d.is_free(0.7)
    assert d.h(0.05) == 1 and d.h(2.0) == 1 and d.h(-2.0) == 1


def test_sectors_merge_overlapping_beams() -> None:
    d = _diagram()
    # Sorted by start in [0, 2π): [−0.3, 0.4] starts at 2π − 0.3.
    pairs = np.array([(a.start, a.end) for a in d.sectors])
    assert pairs == pytest.approx(np.array([(1.0, 1.2), (1.5, 1.7), (-0.3, 0.4)]))
    s = d.sector_containing(0.05)
    assert s is not None and (s.first, s.last) == (0, 1)
    assert d.sector_containing(0.7) is None
    assert d.sector_of_beam(1) == s
    # H: the beam across π/2 merges into the escape half.
    blocked = d.blocked()
    assert np.array(blocked) == pytest.approx(np.array([(1.0, 1.2), (1.5, -PI / 2), (-0.3, 0.4)]))


def test_gaps_and_edge_directions() -> None:
    d = _diagram()
    s = d.sector_containing(1.1)  # [1.0, 1.2]
    assert s is not None
    before, after = d.gaps(s)
    assert before == pytest.approx(0.6) and after == pytest.approx(0.3)
    assert d.edge_direction(s, 1, 0.1) == pytest.approx(1.3)
    assert d.edge_direction(s, 1, 1.0) == pytest.approx(1.35)  # half the gap at most
    assert d.edge_direction(s, -1, 0.1) == pytest.approx(0.9)


def test_free_direction_queries() -> None:
    d = _diagram()
    free = d.free_direction_closest(0.7, 0.05)
    assert free is not None and free.direction == 0.7 and free.edge is None
    near_start = d.free_direction_closest(-0.2, 0.05)  # in [−0.3, 0.4], nearer its start
    assert near_start is not None
    assert near_start.direction == pytest.approx(-0.35)
    assert (near_start.edge, near_start.sign) == (0, -1)
    near_end = d.free_direction_closest(0.3, 0.05)
    assert near_end is not None
    assert near_end.direction == pytest.approx(0.45)
    assert (near_end.edge, near_end.sign) == (1, 1)
    behind = d.free_direction_closest(PI, 0.05)  # in the escape half: past −π/2
    assert behind is not None
    assert behind.direction == pytest.approx(-PI / 2 + 0.05)
    assert behind.edge == ESCAPE_EDGE
    boxed = PolarDiagram(0.0, [Beam(0.0, PI / 2, 0.1, 1.0, 1.0)])
    assert boxed.free_direction_closest(0.0, 0.05) is None


def test_escape_sector_matches_the_diagram() -> None:
    for los in (-3.0, -1.0, 0.0, 1.5, PI):
        assert PolarDiagram(los, []).blocked() == (escape_sector(los),)
