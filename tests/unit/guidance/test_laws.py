"""Guidance laws against the paper's analytic results (docs/METHOD.md §2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_msgs.errors import PursuitError
from services.guidance import (
    LAWS,
    GuidanceParams,
    InvalidDeviationError,
    Perception,
    Pursuer,
    RobotSpec,
    UnknownLawError,
    make_law,
)
from services.guidance.geometry import wrap_angle
from services.guidance.laws import DeviatedPursuit, ProportionalNavigation, VelocityPursuit
from tests.support.guidance import (
    DT,
    NO_CIRCLES,
    GoalMotion,
    fixed_goal,
    make_pursuer,
    simulate,
    straight_goal,
    unicycle_step,
)

EPS = 1.0  # capture radius of the paper's simulations
V_R = 1.25


def test_registry_names_and_unknown_law() -> None:
    assert set(LAWS) == {"vpgl", "dpgl", "pn"}
    assert isinstance(make_law("vpgl"), VelocityPursuit)
    assert isinstance(make_law("dpgl", alpha=0.3), DeviatedPursuit)
    assert isinstance(make_law("pn", pn_gain=4.0), ProportionalNavigation)
    with pytest.raises(UnknownLawError, match=r"'pure'.*dpgl, pn, vpgl") as info:
        make_law("pure")
    assert isinstance(info.value, PursuitError)


@pytest.mark.parametrize("alpha", [math.pi / 2, -math.pi / 2, 2.0, -3.0, math.inf, math.nan])
def test_dpgl_rejects_deviation_outside_half_plane(alpha: float) -> None:
    with pytest.raises(InvalidDeviationError, match="deviated escape"):
        make_law("dpgl", alpha=alpha)
    with pytest.raises(PursuitError):
        Pursuer(RobotSpec("r0", "dpgl", alpha=alpha), GuidanceParams())


def test_law_outputs() -> None:
    # DPGL: θ* = λ + α₀, w = λ̇ + k wrap(θ* − θ); PN: w = N λ̇.
    ts, w = make_law("dpgl", alpha=0.2).compute(3.0, 0.1, 3.1, 5.0)
    assert ts == pytest.approx(wrap_angle(3.2))
    assert w == pytest.approx(0.1 + 5.0 * wrap_angle(3.2 - 3.1))
    ts, w = make_law("vpgl", alpha=0.7).compute(1.0, -0.2, 1.0, 5.0)
    assert (ts, w) == pytest.approx((1.0, -0.2))
    ts, w = make_law("pn", pn_gain=3.0).compute(1.0, 0.5, 0.2, 5.0)
    assert (ts, w) == pytest.approx((0.2, 1.5))


def test_turn_rate_is_saturated() -> None:
    p = Pursuer(RobotSpec("r0", "vpgl", max_turn_rate=0.5), GuidanceParams())
    d = p.step(Perception(0.0, (0.0, 0.0, math.pi), (10.0, 0.1), None, NO_CIRCLES, NO_CIRCLES))
    assert d.w == pytest.approx(-0.5)


@pytest.mark.parametrize("alpha", [math.pi / 10, -math.pi / 10, math.pi / 4, 0.0])
def test_prop4_fixed_goal_dpgl_capture_time(alpha: float) -> None:
    # Fixed goal: ṙ = −v_R cos α₀, so t_f = (r₀ − ε) / (v_R cos α₀) (Prop. 4).
    p = make_pursuer("dpgl", alpha=alpha)
    run = simulate(p, (5.0, 0.0, wrap_angle(math.pi + alpha)), fixed_goal(-5.0, 0.0), 40.0)
    t_f = (10.0 - EPS) / (V_R * math.cos(alpha))
    assert run.capture_time is not None
    assert run.capture_time == pytest.approx(t_f, abs=2 * DT)


def test_prop4_mirror_symmetry_about_initial_los() -> None:
    # The LOS from (0, 0) to the goal at 40° is the mirror line.
    g = (8.0 * math.cos(0.7), 8.0 * math.sin(0.7))
    a = math.pi / 10
    plus = simulate(make_pursuer("dpgl", alpha=a), (0.0, 0.0, 0.7 + a), fixed_goal(*g), 20.0)
    minus = simulate(make_pursuer("dpgl", alpha=-a), (0.0, 0.0, 0.7 - a), fixed_goal(*g), 20.0)
    assert plus.capture_time == minus.capture_time
    # Reflect the +α₀ path across the line through the origin at angle 0.7.
    c, s = math.cos(1.4), math.sin(1.4)
    reflect = np.array([[c, s], [s, -c]])
    mirrored = plus.path[:, :2] @ reflect.T
    assert np.max(np.abs(mirrored - minus.path[:, :2])) < 1e-9
    # And the paths are really different (the robot does deviate).
    assert np.max(np.abs(plus.path[:, :2] - minus.path[:, :2])) > 0.5


def _closed_form_vpgl(r0: float, ag0: float, agf: float, vg: float) -> float:
    # docs/METHOD.md §2: t_f = (r₀ (v_R + v_G cos α_G0) − ε (v_R + v_G cos α_Gf)) / (v_R² − v_G²)
    return (r0 * (V_R + vg * math.cos(ag0)) - EPS * (V_R + vg * math.cos(agf))) / (V_R**2 - vg**2)


@pytest.mark.parametrize(
    ("start", "vg", "observe"),
    [
        ((-50.0, -50.0), 1.0, False),
        ((50.0, 50.0), 1.0, True),
        ((5.0, 5.0), 1.0, False),
        ((20.0, -10.0), 0.6, False),
    ],
)
def test_vpgl_straight_goal_capture_time_closed_form(
    start: tuple[float, float], vg: float, observe: bool
) -> None:
    heading_g = math.pi / 2
    lam0 = math.atan2(-start[1], -start[0])
    run = simulate(
        make_pursuer("vpgl"),
        (*start, lam0),
        straight_goal(0.0, 0.0, vg, heading_g),
        600.0,
        observe_velocity=observe,
        keep_decisions=True,
    )
    assert run.capture_time is not None
    agf = heading_g - run.decisions[-1].los
    t_f = _closed_form_vpgl(math.hypot(*start), heading_g - lam0, agf, vg)
    assert run.capture_time == pytest.approx(t_f, rel=0.005)


def test_paper_scenario2_vpgl_capture_time() -> None:
    # The paper reports t_f = 242 from (−50, −50), goal moving +y at 1, ε = 1.
    run = simulate(
        make_pursuer("vpgl"),
        (-50.0, -50.0, math.pi / 4),
        straight_goal(0.0, 0.0, 1.0, math.pi / 2),
        400.0,
    )
    assert run.capture_time == pytest.approx(242.0, rel=0.005)


def test_prop1_robot_heading_tends_to_goal_heading() -> None:
    run = simulate(
        Pursuer(RobotSpec("r0", "vpgl"), GuidanceParams(capture_radius=0.2)),
        (50.0, 50.0, -3 * math.pi / 4),
        straight_goal(0.0, 0.0, 1.0, math.pi / 2),
        400.0,
    )
    assert run.capture_time is not None
    err = np.abs(wrap_angle(run.path[:, 2] - math.pi / 2))
    n = len(err)
    samples = err[[0, n // 4, n // 2, 3 * n // 4, n - 1]]
    assert np.all(np.diff(samples) < 0)  # it closes in monotonically
    assert samples[-1] < 1e-3


@st.composite
def maneuvers(draw: st.DrawFn) -> tuple[GoalMotion, float, tuple[float, float, float]]:
    """A goal with bounded speed (< v_R) and bounded, piecewise-constant turn rate."""
    vg = draw(st.floats(0.0, 0.9))
    heading0 = draw(st.floats(-math.pi, math.pi))
    rates = draw(st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=8))
    period = draw(st.floats(0.5, 5.0))
    r0 = draw(st.floats(3.0, 20.0))
    bearing = draw(st.floats(-math.pi, math.pi))
    theta0 = draw(st.floats(-math.pi, math.pi))
    # Integrate the goal once, on the test's grid, and look it up by time.
    t_max = 3.0 * r0 / (V_R - vg) + 5.0
    steps = int(t_max / DT) + 2
    xs = np.empty(steps)
    ys = np.empty(steps)
    vxs = np.empty(steps)
    vys = np.empty(steps)
    gx, gy, gth = 0.0, 0.0, heading0
    for k in range(steps):
        xs[k], ys[k] = gx, gy
        vxs[k], vys[k] = vg * math.cos(gth), vg * math.sin(gth)
        turn = rates[int(k * DT / period) % len(rates)]
        gx, gy, gth = unicycle_step(gx, gy, gth, vg, turn, DT)

    def goal(t: float) -> tuple[float, float, float, float]:
        k = round(t / DT)
        return xs[k], ys[k], vxs[k], vys[k]

    start = (r0 * math.cos(bearing), r0 * math.sin(bearing), theta0)
    return goal, t_max, start


@settings(max_examples=25, deadline=None)
@given(maneuvers())
def test_props2_3_vpgl_captures_any_slower_goal(
    case: tuple[GoalMotion, float, tuple[float, float, float]],
) -> None:
    goal, t_max, start = case
    run = simulate(make_pursuer("vpgl"), start, goal, t_max)
    assert run.capture_time is not None


def test_pn_captures_straight_goal() -> None:
    lam0 = math.atan2(-10.0, -20.0)
    run = simulate(
        make_pursuer("pn"), (20.0, 10.0, lam0), straight_goal(0.0, 0.0, 0.8, math.pi / 2), 200.0
    )
    assert run.capture_time is not None
