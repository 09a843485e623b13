"""Time-to-contact braking (docs/METHOD.md §5): the robot slows down before it touches anything.

The paper's robot keeps its speed. A unicycle that starts next to an obstacle, or that meets
another robot head on, cannot always turn away in time at full speed, whatever its heading
law. So the robot looks ahead along its current heading: t_c is the time until its disc,
moving at full speed relative to the circle (a fixed obstacle, or a neighbour with that
neighbour's velocity), touches the circle enlarged by the robot's radius and half the safety
margin (the contact circle, inside the avoidance circle). Within the braking horizon T the
speed is scaled by t_c / T, down to 0 (turning in place) when contact is imminent or the robot
is already closing in inside the contact circle. Two robots closing in on each other see the
same t_c and brake alike. A robot whose heading misses every contact circle, which is the
case whenever it tracks a heading outside the polar diagram's beams, is not slowed: the
paper's runs are unchanged.

`contact_time` is the rule; `batch_kernel` runs the same arithmetic compiled, per row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def contact_time(dx: float, dy: float, rho: float, ux: float, uy: float) -> float:
    """Time (s) until a point at the robot, moving at (ux, uy) m/s relative to a circle with
    centre (dx, dy) m from the robot and radius `rho` m, reaches the circle; 0 if it is
    inside and closing in, inf if it never does."""
    closing = dx * ux + dy * uy  # p · u
    if closing <= 0.0:
        return math.inf
    gap = dx * dx + dy * dy - rho * rho
    if gap <= 0.0:
        return 0.0
    u2 = ux * ux + uy * uy
    disc = closing * closing - u2 * gap
    if disc < 0.0:
        return math.inf
    return gap / (closing + math.sqrt(disc))  # the smaller root, without cancellation


def brake_factor(
    x: float,
    y: float,
    heading: float,
    speed: float,
    circles: Sequence[tuple[float, ...]],
    shrink: float,
    horizon: float,
) -> float:
    """Speed factor in [0, 1]: min over `circles` (x, y, d[, vx, vy]) of t_c / `horizon` (s),
    the contact circle of radius d − `shrink` (m)."""
    vx = speed * math.cos(heading)
    vy = speed * math.sin(heading)
    reach = speed * horizon
    factor = 1.0
    for c in circles:
        dx = c[0] - x
        dy = c[1] - y
        rho = c[2] - shrink
        ux, uy = (vx - c[3], vy - c[4]) if len(c) > 3 else (vx, vy)
        # Farther than the horizon's travel at the closing speed: no contact within it.
        span = reach + math.hypot(ux - vx, uy - vy) * horizon + rho
        if dx * dx + dy * dy > span * span:
            continue
        t = contact_time(dx, dy, rho, ux, uy)
        if t < horizon:
            factor = min(factor, t / horizon)
    return factor
