"""Obstacle avoidance mode of docs/METHOD.md §3: blocking test, detour side (eq. 45), point A.

`assess()` is the single source of truth for the mode decision near obstacles; the scalar
`Pursuer` and the numpy `BatchPursuer` both call it for every robot that may be blocked, so
they decide identically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from services.guidance.geometry import (
    HALF_PI,
    PI,
    TWO_PI,
    angle_in_arc,
    fixed_point_los_rate,
    wrap_angle,
)
from services.guidance.laws import saturate
from services.guidance.polar_diagram import ESCAPE_EDGE, Arc, Beam, PolarDiagram
from services.guidance.types import LEFT, RIGHT
from services.guidance.velocity_obstacle import apex, velocity_beam

Circle = tuple[float, ...]
"""An enlarged obstacle (x, y, d) in m, or a moving neighbour (x, y, d, vx, vy) with its
velocity in m/s (its beam is a velocity obstacle, `velocity_obstacle`)."""


_new_beam = tuple.__new__  # Beam(...) without the generated __new__'s extra call


class AvoidancePlan(NamedTuple):
    """What to steer in avoidance mode.

    heading: desired heading θ* (rad): the direction to point A, or straight away from the
        centre of an obstacle the robot is inside. heading_rate: its feed-forward rate (rad/s).
    side: committed detour side or None. waypoint: point A (x, y), or the exit point on the
        enlarged surface when escaping, or None.
    """

    heading: float
    heading_rate: float
    side: str | None
    waypoint: tuple[float, float] | None
    turn: int = 0  # +1 / −1: turn ccw / cw to `heading` even if it is the longer way; 0: shorter


def turn_room(speed: float, max_turn_rate: float) -> float:
    """How near (m) an obstacle must be for the turning direction to matter: twice the
    distance covered during a half turn at full rate."""
    return 2.0 * speed * math.pi / max_turn_rate


def plan_turn_rate(plan: AvoidancePlan, heading: float, gain: float, max_rate: float) -> float:
    """w towards the plan's heading: its feed-forward rate plus k_θ times the heading error
    (taken the long way round when the plan says so), saturated."""
    error = wrap_angle(plan.heading - heading)
    if plan.turn > 0 and error < 0.0:
        error += TWO_PI
    elif plan.turn < 0 and error > 0.0:
        error -= TWO_PI
    return saturate(plan.heading_rate + gain * error, max_rate)


def turn_sense(heading: float, target: float, diagram: PolarDiagram, near: float) -> int:
    """0 to turn the shorter way to `target`; ±1 to go the longer way round when the shorter
    sweep would point the robot at a nearer obstacle (within `near` m) than the longer."""
    e = wrap_angle(target - heading)
    short = _nearest_swept(heading, e, diagram, near)
    if short < near:
        longer = e - math.copysign(TWO_PI, e)
        if _nearest_swept(heading, longer, diagram, near) > short:
            return 1 if longer > 0.0 else -1
    return 0


def _nearest_swept(heading: float, turn: float, diagram: PolarDiagram, near: float) -> float:
    """Free distance of the nearest beam (within `near`) that turning by `turn` sweeps."""
    start, width = (heading, turn) if turn >= 0.0 else (heading + turn, -turn)
    start = wrap_angle(start)
    nearest = math.inf
    for b in diagram.beams:
        if b.free_distance >= min(near, nearest):
            continue
        lo = wrap_angle(b.direction - b.half_width)
        if angle_in_arc(lo, start, width) or angle_in_arc(start, lo, 2.0 * b.half_width):
            nearest = b.free_distance
    return nearest


class Assessment(NamedTuple):
    """The polar diagram at this pose and the avoidance plan; `plan` None means pursuit."""

    diagram: PolarDiagram
    plan: AvoidancePlan | None


def detour_side(los: float, sector: Arc) -> str:
    """Eq. 45: ε1 = |wrap(λ − ρ1)|, ε2 = |wrap(λ − ρ2)|; left (θ > ρ2) if ε2 < ε1, else right."""
    eps1 = abs(wrap_angle(los - sector.start))
    eps2 = abs(wrap_angle(los - sector.end))
    return LEFT if eps2 < eps1 else RIGHT


def edge_rate(b: Beam, sign: int, speed: float, heading: float) -> float:
    """Rate of the tangent direction λ_i ± β_i while the robot moves (fixed obstacle).

    λ̇_i from eq. 11 with v_G = 0; β̇_i = d/dt asin(d_i/r_i) = −d_i ṙ_i / (r_i t_i) with
    ṙ_i = −v cos(θ − λ_i) and t_i the tangent distance (floored: it vanishes at the surface).
    """
    lam_rate = fixed_point_los_rate(b.distance, b.direction, speed, heading)
    t = max(b.tangent_distance, 0.05 * b.radius, 1e-6)
    beta_rate = b.radius * speed * math.cos(heading - b.direction) / (b.distance * t)
    return lam_rate + sign * beta_rate


def blocking_beam(diagram: PolarDiagram, theta_star: float) -> int | None:
    """Index of the nearest beam that contains θ* (θ* is blocked), or None (θ* is free)."""
    best: int | None = None
    nearest = math.inf
    for i, (direction, half_width, free_distance, _, _, _) in enumerate(diagram.beams):
        off = theta_star - direction
        if not -PI < off <= PI:
            off = wrap_angle(off)
        if abs(off) <= half_width and free_distance < nearest:
            best = i
            nearest = free_distance
    return best


def diagram_at(
    x: float,
    y: float,
    los: float,
    look_ahead: float,
    circles: Sequence[Circle],
    heading: float = 0.0,
    speed: float = 0.0,
) -> tuple[PolarDiagram, Circle | None, float]:
    """The diagram of the circles nearer than the look-ahead (l_i < L), and the circle the
    robot is deepest inside (r_i ≤ d_i) with its range, if any. A moving neighbour's beam is
    its velocity obstacle for the robot's heading (rad) and speed (m/s)."""
    beams: list[Beam] = []
    inside: Circle | None = None
    inside_range = 0.0
    depth = -1.0
    for circle in circles:
        cx, cy, d = circle[0], circle[1], circle[2]
        dx = cx - x
        dy = cy - y
        r = math.hypot(dx, dy)
        if r - d >= look_ahead:
            continue
        if r <= d:
            if d - r > depth:
                depth = d - r
                inside = (cx, cy, d)
                inside_range = r
            continue
        lam = math.atan2(dy, dx)
        beta = math.asin(d / r)
        moving = False
        if len(circle) > 3:
            ax, ay = apex(circle[3], circle[4], heading, speed)
            lam, beta, moving = velocity_beam(lam, beta, ax, ay, speed)
        beams.append(_new_beam(Beam, (lam, beta, r - d, r, d, moving)))
    return PolarDiagram(los, beams), inside, inside_range


def escape_plan(
    x: float, y: float, heading: float, circle: Circle, r: float, side: str | None
) -> AvoidancePlan:
    """Inside an enlarged obstacle: steer straight away from its centre (docs/METHOD.md §3)."""
    cx, cy, d = circle
    away = math.atan2(y - cy, x - cx) if r > 0.0 else heading
    exit_point = (cx + d * math.cos(away), cy + d * math.sin(away))
    return AvoidancePlan(away, 0.0, side, exit_point)


def assess(
    x: float,
    y: float,
    heading: float,
    speed: float,
    los: float,
    los_rate: float,
    theta_star: float,
    look_ahead: float,
    circles: Sequence[Circle],
    committed: str | None,
    margin: float,
    turn_room: float = 0.0,
) -> Assessment:
    """Decide pursuit or avoidance at pose (x, y, θ) (docs/METHOD.md §3).

    Pursuit while θ* is free up to the look-ahead L: no beam with l_i < L contains it.
    Otherwise detour around the merged sector [ρ1, ρ2] containing θ*, on the side chosen by
    eq. 45 unless `committed` already names one (hysteresis), towards point A: at the edge
    obstacle's tangent distance, `margin` rad past the sector edge (at most half the free gap
    beyond it). If that direction lies in the escape half, take the free direction of H
    closest to λ on the committed side (between the edge and the escape half); when the edge
    itself is in the escape half there is none there: take the free direction of H closest to
    λ unless the turn to it sweeps across the sector, else keep to the edge.
    """
    diagram, inside, inside_range = diagram_at(x, y, los, look_ahead, circles, heading, speed)
    if inside is not None:
        return Assessment(diagram, escape_plan(x, y, heading, inside, inside_range, committed))
    hit = blocking_beam(diagram, theta_star)
    if hit is None:
        return Assessment(diagram, None)
    sector = diagram.sector_of_beam(hit)
    side = committed if committed is not None else detour_side(los, sector)
    if sector.is_full:
        return Assessment(diagram, boxed_plan(x, y, heading, diagram, side))
    sign = 1 if side == LEFT else -1
    direction = diagram.edge_direction(sector, sign, margin)
    edge: int | None = sector.last if sign > 0 else sector.first
    if diagram.h2(direction):
        rho = sector.start + sector.width if sign > 0 else sector.start
        if not diagram.h2(rho):
            # The edge is in the pursuit half: the free direction of H closest to λ on this
            # side lies between the edge and the escape half; stay in the middle of it.
            room = (sign * (los + sign * HALF_PI - rho)) % TWO_PI
            before, after = diagram.gaps(sector)
            gap = after if sign > 0 else before
            direction = wrap_angle(rho + sign * min(margin, 0.5 * gap, 0.5 * room))
        else:
            # The edge itself points away from the goal: no free direction of H on this side.
            # Take the free direction closest to λ, unless turning to it would sweep the
            # heading across the sector (through the obstacle being rounded): then keep to
            # the edge, and λ leaves the sector as the robot gets round.
            free = diagram.free_direction_closest(los, margin)
            if free is not None and not _turn_crosses(heading, free.direction, sector):
                direction, edge, sign = free
    if edge is None or edge == ESCAPE_EDGE:
        # Bounded by the escape half (or λ itself is free): it turns with the LOS.
        rate = los_rate
        distance = look_ahead
    else:
        b = diagram.beams[edge]
        # A velocity obstacle's edge has no fixed-circle rate to feed forward.
        rate = 0.0 if b.moving else edge_rate(b, sign, speed, heading)
        distance = b.tangent_distance
    waypoint = (x + distance * math.cos(direction), y + distance * math.sin(direction))
    turn = turn_sense(heading, direction, diagram, turn_room)
    return Assessment(diagram, AvoidancePlan(direction, rate, side, waypoint, turn))


def _turn_crosses(heading: float, target: float, sector: Arc) -> bool:
    """Whether turning the shorter way from `heading` to `target` sweeps across `sector`."""
    e = wrap_angle(target - heading)
    start, width = (heading, e) if e >= 0.0 else (target, -e)
    return angle_in_arc(start, sector.start, sector.width) or angle_in_arc(
        sector.start, start, width
    )


def boxed_plan(
    x: float, y: float, heading: float, diagram: PolarDiagram, side: str | None
) -> AvoidancePlan:
    """No free direction at all: back away from the nearest obstacle."""
    nearest = min(diagram.beams, key=lambda b: b.free_distance)
    return AvoidancePlan(wrap_angle(nearest.direction + math.pi), 0.0, side, None)
