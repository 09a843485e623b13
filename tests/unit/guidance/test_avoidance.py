"""Obstacle avoidance (docs/METHOD.md §3): mode switching, eq. 45, hysteresis, escape, random
fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.guidance import (
    GuidanceParams,
    InvalidPerceptionError,
    Perception,
    Pursuer,
    RobotSpec,
)
from services.guidance.avoidance import AvoidancePlan, detour_side, plan_turn_rate, turn_sense
from services.guidance.geometry import FloatArray
from services.guidance.polar_diagram import Arc, Beam, PolarDiagram
from tests.support.guidance import (
    DT,
    NO_CIRCLES,
    fixed_goal,
    make_pursuer,
    simulate,
    straight_goal,
    unicycle_step,
)

D_R = 0.3  # robot radius (RobotSpec default)
MARGIN = 0.2  # GuidanceParams default


def _perceive(
    pose: tuple[float, float, float],
    goal: tuple[float, float],
    obstacles: FloatArray = NO_CIRCLES,
    neighbors: FloatArray = NO_CIRCLES,
    stamp: float = 0.0,
) -> Perception:
    return Perception(stamp, pose, goal, None, obstacles, neighbors)


def _clearance(path: FloatArray, circles: FloatArray) -> float:
    """Smallest distance from the robot centre to any circle grown by d_R (< 0: collision)."""
    d = np.hypot(path[:, None, 0] - circles[None, :, 0], path[:, None, 1] - circles[None, :, 1])
    return float(np.min(d - circles[None, :, 2] - D_R))


def test_detour_side_eq45() -> None:
    sector = Arc(-0.2, 0.7, 0, 0)  # [ρ1, ρ2] = [−0.2, 0.5]
    assert detour_side(0.4, sector) == "left"  # ε2 = 0.1 < ε1 = 0.6
    assert detour_side(-0.1, sector) == "right"  # ε1 = 0.1 < ε2 = 0.6
    assert detour_side(0.15, sector) == "right"  # a tie goes right (left only if ε2 < ε1)
    wrapped = Arc(3.0, 0.5, 0, 0)  # [3.0, −2.78]: ε measured with wrapping
    assert detour_side(-2.9, wrapped) == "left"
    assert detour_side(3.1, wrapped) == "right"


def test_turns_the_long_way_rather_than_across_a_near_obstacle() -> None:
    # Heading 0, target 2.0 rad: the short (ccw) sweep crosses a beam 0.4 m away at 1.0 rad.
    near = PolarDiagram(0.0, [Beam(1.0, 0.3, 0.4, 1.2, 0.8)])
    assert turn_sense(0.0, 2.0, near, 2.5) == -1
    plan = AvoidancePlan(2.0, 0.0, "left", None, -1)
    assert plan_turn_rate(plan, 0.0, 5.0, 3.0) == -3.0  # clockwise, the long way
    # Far obstacles, or ones also in the long sweep at a nearer range, leave the short way.
    assert turn_sense(0.0, 2.0, PolarDiagram(0.0, [Beam(1.0, 0.3, 4.0, 5.0, 1.0)]), 2.5) == 0
    both = PolarDiagram(0.0, [Beam(1.0, 0.3, 0.4, 1.2, 0.8), Beam(-2.0, 0.3, 0.2, 1.0, 0.8)])
    assert turn_sense(0.0, 2.0, both, 2.5) == 0
    assert plan_turn_rate(AvoidancePlan(2.0, 0.0, "left", None), 0.0, 5.0, 3.0) == 3.0


def test_pursuit_until_blocked_then_avoidance() -> None:
    p = make_pursuer("vpgl")
    free = p.step(_perceive((0.0, 0.0, 0.0), (10.0, 0.0), np.array([[5.0, 3.0, 1.0]])))
    assert free.mode == "pursuit" and free.detour is None
    # The beam of the off-axis obstacle is reported, with the escape half.
    beam = math.asin(1.5 / math.hypot(5.0, 3.0))
    lam = math.atan2(3.0, 5.0)
    assert free.blocked[0] == pytest.approx((lam - beam, lam + beam))
    assert free.blocked[1] == pytest.approx((math.pi / 2, -math.pi / 2))
    p.reset()
    d = p.step(_perceive((0.0, 0.0, 0.0), (10.0, 0.0), np.array([[5.0, 0.2, 1.0]])))
    assert d.mode == "avoidance"
    # Obstacle slightly above the LOS: ρ1 is nearer λ, so a right detour, below the sector.
    assert d.detour == "right"
    rho1 = math.atan2(0.2, 5.0) - math.asin(1.5 / math.hypot(5.0, 0.2))
    assert d.theta_star < rho1
    assert d.waypoint is not None
    assert d.v == 1.25


def test_obstacles_beyond_the_look_ahead_do_not_block() -> None:
    p = make_pursuer("vpgl", sensing_range=6.0)
    # Behind the goal (goal at 10, obstacle surface at 12): ignored.
    d = p.step(_perceive((0.0, 0.0, 0.0), (10.0, 0.0), np.array([[13.0, 0.0, 0.5]])))
    assert d.mode == "pursuit"
    # On the LOS but beyond the sensing range (surface at 7.5 > 6): ignored until nearer.
    d = p.step(_perceive((0.0, 0.0, 0.0), (20.0, 0.0), np.array([[8.5, 0.0, 0.0]]), stamp=0.1))
    assert d.mode == "pursuit"
    assert d.blocked == ((math.pi / 2, -math.pi / 2),)
    d = p.step(_perceive((2.5, 0.0, 0.0), (20.0, 0.0), np.array([[8.5, 0.0, 0.0]]), stamp=0.2))
    assert d.mode == "avoidance"


def test_dpgl_deviation_can_clear_an_obstacle_without_avoidance() -> None:
    # Figure 4's point: with α₀ = π/10 the deviated heading misses an obstacle on the LOS.
    obstacles = np.array([[5.0, 0.0, 0.3]])
    a = math.pi / 10
    run = simulate(
        make_pursuer("dpgl", alpha=a),
        (0.0, 0.0, a),
        fixed_goal(10.0, 0.0),
        30.0,
        obstacles=obstacles,
        keep_decisions=True,
    )
    assert run.capture_time is not None
    assert all(d.mode != "avoidance" for d in run.decisions)
    assert _clearance(run.path, obstacles) > 0.0


def test_hysteresis_no_side_chattering() -> None:
    # An obstacle dead on the LOS, and a goal crossing behind it: one side all the way round.
    obstacles = np.array([[8.0, 0.0, 1.5]])
    goal = straight_goal(16.0, -3.0, 0.5, math.pi / 2)
    p = make_pursuer("vpgl")
    run = simulate(
        p, (0.0, 0.0, math.atan2(-3.0, 16.0)), goal, 60.0, obstacles, keep_decisions=True
    )
    assert run.capture_time is not None
    sides = [d.detour for d in run.decisions if d.mode == "avoidance"]
    assert len(sides) > 50
    assert len(set(sides)) == 1
    assert _clearance(run.path, obstacles) > 0.0


def test_committed_side_holds_until_theta_star_is_free() -> None:
    p = make_pursuer("vpgl")
    pose = (0.0, 0.0, 0.0)
    above = np.array([[5.0, 0.3, 1.0]])  # centre above the LOS: ρ1 nearer λ, so right
    below = np.array([[5.0, -0.3, 1.0]])  # mirror image: eq. 45 alone would say left
    assert p.step(_perceive(pose, (10.0, 0.0), above, stamp=0.0)).detour == "right"
    held = p.step(_perceive(pose, (10.0, 0.0), below, stamp=0.01))
    assert (held.mode, held.detour) == ("avoidance", "right")
    assert p.detour == "right"
    released = p.step(_perceive(pose, (10.0, 0.0), NO_CIRCLES, stamp=0.02))
    assert (released.mode, released.detour) == ("pursuit", None)
    assert p.step(_perceive(pose, (10.0, 0.0), below, stamp=0.03)).detour == "left"
    p.reset()
    assert p.detour is None


def test_inside_an_obstacle_steers_straight_out() -> None:
    p = make_pursuer("vpgl")
    obstacles = np.array([[0.0, 0.0, 1.0]])  # enlarged radius 1.5
    d = p.step(_perceive((0.5, 0.5, math.pi), (10.0, 10.0), obstacles))
    assert d.mode == "avoidance"
    assert d.theta_star == pytest.approx(math.pi / 4)  # away from the centre
    assert d.waypoint == pytest.approx((1.5 / math.sqrt(2), 1.5 / math.sqrt(2)))
    run = simulate(
        make_pursuer("vpgl"), (0.5, 0.5, math.pi), fixed_goal(10.0, 10.0), 30.0, obstacles
    )
    assert run.capture_time is not None
    r = np.hypot(run.path[:, 0], run.path[:, 1])
    assert r[-1] > 10.0
    first_out = int(np.argmax(r > 1.5))
    assert first_out * DT < 2.0  # out within 2 s


def _random_field(seed: int) -> tuple[tuple[float, float], FloatArray, float, float]:
    """Circles scattered along the way, none on the goal or the start, with passages of at
    least 0.3 m between enlarged circles (a reactive method cannot promise to thread narrower
    ones at full speed); returns (start, circles, goal speed, goal heading)."""
    rng = np.random.default_rng(seed)
    bearing = rng.uniform(-math.pi, math.pi)
    r0 = rng.uniform(10.0, 18.0)
    start = (r0 * math.cos(bearing), r0 * math.sin(bearing))
    circles: list[tuple[float, float, float]] = []
    want = int(rng.integers(2, 9))
    for _ in range(200):
        if len(circles) >= want:
            break
        s = rng.uniform(0.15, 0.85)
        c = (start[0] * (1 - s) + rng.normal(0, 2.5), start[1] * (1 - s) + rng.normal(0, 2.5))
        rad = rng.uniform(0.2, 2.0)
        grown = rad + D_R + MARGIN
        if math.hypot(*c) < grown + 1.5 or math.dist(c, start) < grown + 0.5:
            continue
        if any(math.dist(c, o[:2]) < grown + o[2] + D_R + MARGIN + 0.3 for o in circles):
            continue
        circles.append((c[0], c[1], rad))
    vg = 0.4 if seed % 2 else 0.0
    return start, np.array(circles).reshape(-1, 3), vg, float(rng.uniform(-math.pi, math.pi))


@pytest.mark.parametrize("law", ["vpgl", "dpgl"])
def test_random_fields_capture_without_collision(law: str) -> None:
    alpha = 0.25 if law == "dpgl" else 0.0
    avoided = 0
    for seed in range(120):
        start, circles, vg, heading = _random_field(seed)
        lam = math.atan2(-start[1], -start[0])
        run = simulate(
            make_pursuer(law, alpha=alpha),
            (*start, lam + alpha),
            straight_goal(0.0, 0.0, vg, heading),
            80.0,
            circles,
        )
        assert run.capture_time is not None, f"seed {seed}: no capture"
        clearance = _clearance(run.path, circles)
        assert clearance > 0.0, f"seed {seed}: collision ({clearance:.3f} m)"
        avoided += clearance < MARGIN + 0.5
    assert avoided > 20  # the fields do get in the way


def test_robots_are_obstacles() -> None:
    # A parked robot (radius 0.3) on the LOS: avoided like an obstacle of radius 0.3.
    parked = np.array([[5.0, 0.05, 0.3]])
    p = make_pursuer("vpgl")
    x, y, th = 0.0, 0.0, 0.0
    modes = set()
    closest = math.inf
    for k in range(2000):
        d = p.step(Perception(k * DT, (x, y, th), (10.0, 0.0), None, NO_CIRCLES, parked))
        modes.add(d.mode)
        if d.mode == "captured":
            break
        x, y, th = unicycle_step(x, y, th, d.v, d.w, DT)
        closest = min(closest, math.hypot(x - 5.0, y - 0.05))
    assert modes == {"pursuit", "avoidance", "captured"}
    assert closest > 0.6  # never touches: radii 0.3 + 0.3


def test_two_robots_crossing_do_not_collide() -> None:
    a = Pursuer(RobotSpec("a", "vpgl"), GuidanceParams(capture_radius=0.5))
    b = Pursuer(RobotSpec("b", "vpgl"), GuidanceParams(capture_radius=0.5))
    pa, pb = (0.0, 0.0, 0.0), (12.0, 0.1, math.pi)
    done = {"a": False, "b": False}
    closest = math.inf
    for k in range(3000):
        t = k * DT
        nb_a = np.array([[pb[0], pb[1], 0.3]])
        nb_b = np.array([[pa[0], pa[1], 0.3]])
        da = a.step(Perception(t, pa, (12.0, 0.0), None, NO_CIRCLES, nb_a))
        db = b.step(Perception(t, pb, (0.0, 0.0), None, NO_CIRCLES, nb_b))
        done["a"] |= da.mode == "captured"
        done["b"] |= db.mode == "captured"
        if all(done.values()):
            break
        pa = unicycle_step(*pa, da.v, da.w, DT)
        pb = unicycle_step(*pb, db.v, db.w, DT)
        closest = min(closest, math.dist(pa[:2], pb[:2]))
    assert all(done.values())
    assert closest > 0.6


def test_capture_stops_the_robot() -> None:
    d = make_pursuer("vpgl").step(_perceive((0.0, 0.0, 0.0), (0.5, 0.5)))
    assert (d.v, d.w, d.mode, d.blocked) == (0.0, 0.0, "captured", ())


def test_bad_perceptions_are_rejected() -> None:
    p = make_pursuer("vpgl")
    with pytest.raises(InvalidPerceptionError, match="non-finite"):
        p.step(_perceive((math.nan, 0.0, 0.0), (5.0, 0.0)))
    with pytest.raises(InvalidPerceptionError, match="shape"):
        p.step(_perceive((0.0, 0.0, 0.0), (5.0, 0.0), np.array([[1.0, 2.0]])))
