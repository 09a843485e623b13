"""Beams of moving neighbours (docs/METHOD.md §5): reciprocal velocity obstacles as headings.

The paper's polar diagram treats every obstacle as a fixed circle: its beam is the cone of
directions (λ_i ± β_i, β_i = asin(d_i/r_i)) that hit it. Another robot moves, so the headings
that lead to a collision with it are a different cone: robot R at speed v on heading θ
collides with neighbour j (relative position p, combined enlarged radius d) when its velocity
relative to j's points into the collision cone of p. That set of velocities is j's velocity
obstacle, the cone (λ_i ± β_i) with its apex moved to j's velocity v_j.

Both robots avoid, so each takes half the effort, as reciprocal velocity obstacles do: the
apex sits at c = v_j + ½ (v_R − v_j), v_R the robot's current velocity. Both robots then keep
clear of each other while each picks a heading outside its own cone, with no oscillation
between the two sides. A neighbour at rest (v_j = 0: captured, stopped) gets the paper's beam
of a fixed circle, and the robot does all the avoiding.

With the speed fixed at v, the velocities v·(cos θ, sin θ) form a circle around the origin;
when c lies inside it (|c| < v, always the case for neighbours no faster than the robot) each
edge ray c + t·(cos(λ_i ± β_i), sin(λ_i ± β_i)), t ≥ 0, leaves the circle exactly once, and the
headings of the two exit points bound one ccw arc: the beam. Otherwise (a faster neighbour)
the beam falls back to the fixed circle's. The beam keeps the circle's free distance
l_i = r_i − d_i, which decides whether it is near enough to count.

`velocity_beam` is the rule; `batch_kernel` runs the same arithmetic compiled, per row (with
the cone's edge directions from the centre's direction turned by ±β without trigonometry).
"""

from __future__ import annotations

import math

from services.guidance.geometry import TWO_PI, wrap_angle

SHARE = 0.5
"""The robot's part of the avoidance between two moving robots (reciprocal: one half)."""

_ROOM = 1e-9
"""Relative room (of v²) the apex must leave inside the speed circle: nearer its rim the two
exit points meet and rounding could turn a sliver of an arc into the whole circle."""


def apex(vx: float, vy: float, heading: float, speed: float) -> tuple[float, float]:
    """The apex c (m/s) of a neighbour's velocity obstacle: its velocity (vx, vy) moved by
    `SHARE` of the way to the robot's own velocity (speed, heading)."""
    return (
        vx + SHARE * (speed * math.cos(heading) - vx),
        vy + SHARE * (speed * math.sin(heading) - vy),
    )


def velocity_beam(
    lam: float, beta: float, ax: float, ay: float, speed: float
) -> tuple[float, float, bool]:
    """(direction, half-width) in rad of the headings whose velocity at `speed` (m/s) lies in
    the cone λ ± β (rad) with apex (ax, ay) (m/s), and True; (λ, β, False) when the apex is
    not inside the speed circle."""
    v2 = speed * speed
    room = v2 - (ax * ax + ay * ay)
    if not room > _ROOM * v2:
        return lam, beta, False
    edges = []
    for angle in (lam - beta, lam + beta):
        ex = math.cos(angle)
        ey = math.sin(angle)
        b = ax * ex + ay * ey
        t = math.sqrt(b * b + room) - b
        edges.append(math.atan2(ay + t * ey, ax + t * ex))
    width = (edges[1] - edges[0]) % TWO_PI
    return wrap_angle(edges[0] + 0.5 * width), 0.5 * width, True
