"""Goal motion models: closed forms, bounds, seeding, evasion."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import TypeAdapter

from sim_world.maneuvers import ExternalManeuver, Maneuver, make_maneuver
from sim_world.scenario import Bounds, Motion

MOTION: TypeAdapter[Any] = TypeAdapter(Motion)
NO_PURSUERS = np.zeros((0, 2))
DT = 0.01


def maneuver(cfg: dict[str, Any], bounds: Bounds | None = None, seed: int = 0) -> Maneuver:
    return make_maneuver(MOTION.validate_python(cfg), np.random.default_rng(seed), bounds)


def run(
    m: Maneuver,
    steps: int,
    start: tuple[float, float] = (0.0, 0.0),
    pursuers: np.ndarray = NO_PURSUERS,
) -> np.ndarray:
    pose = (start[0], start[1], m.heading)
    out = [pose]
    for k in range(steps):
        pose = m.step(k * DT, DT, pose, pursuers)
        out.append(pose)
    return np.array(out)


def test_straight_closed_form() -> None:
    m = maneuver({"kind": "straight", "speed": 2.0, "heading": 0.5})
    path = run(m, 1000)
    assert path[-1, 0] == pytest.approx(20.0 * math.cos(0.5))
    assert path[-1, 1] == pytest.approx(20.0 * math.sin(0.5))
    assert m.velocity == pytest.approx((2.0 * math.cos(0.5), 2.0 * math.sin(0.5)))


def test_speed_zero_is_fixed() -> None:
    for kind in ("straight", "evasive"):
        cfg: dict[str, Any] = {"kind": kind, "speed": 0.0, "heading": 1.0}
        if kind == "evasive":
            cfg["flee_range"] = 5.0
        m = maneuver(cfg)
        path = run(m, 100, (3.0, 4.0), np.array([[3.5, 4.0]]))
        assert np.all(path[:, :2] == (3.0, 4.0))
        assert m.velocity == (0.0, 0.0)


def test_circle_is_exact() -> None:
    v, w = 1.0, 0.5
    m = maneuver({"kind": "circle", "speed": v, "heading": 0.0, "turn_rate": w})
    steps = round(2 * math.pi / w / DT)
    path = run(m, steps)
    t = np.arange(steps + 1) * DT
    assert np.allclose(path[:, 0], v / w * np.sin(w * t), atol=1e-9)
    assert np.allclose(path[:, 1], v / w * (1 - np.cos(w * t)), atol=1e-9)


def test_zigzag_amplitude_and_progress() -> None:
    m = maneuver({"kind": "zigzag", "speed": 1.0, "heading": 0.0, "amplitude": 1.0, "period": 8})
    path = run(m, 1600)  # two periods
    assert np.abs(path[:, 1]).max() == pytest.approx(1.0, abs=0.02)
    assert path[600, 1] == pytest.approx(-1.0, abs=0.02)  # then falls to -amplitude
    assert abs(path[800, 1]) < 0.02 and abs(path[1600, 1]) < 0.02  # back on the mean line
    assert path[200, 1] == pytest.approx(1.0, abs=0.02)  # the first zig rises
    assert path[-1, 0] == pytest.approx(16.0 * math.cos(math.asin(0.5)), abs=0.02)


def test_random_turns_seeded() -> None:
    cfg = {"kind": "random_turns", "speed": 1.0, "heading": 0.0, "mean_interval": 0.5}
    a = run(maneuver(cfg, seed=1), 2000)
    b = run(maneuver(cfg, seed=1), 2000)
    c = run(maneuver(cfg, seed=2), 2000)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # constant speed between turns
    step = np.hypot(np.diff(a[:, 0]), np.diff(a[:, 1]))
    assert np.allclose(step, DT)


def test_evasive_flees_nearest_then_cruises() -> None:
    m = maneuver({"kind": "evasive", "speed": 1.0, "heading": 0.0, "flee_range": 5.0})
    pursuers = np.array([[0.0, -2.0], [30.0, 30.0]])
    pose = m.step(0.0, DT, (0.0, 0.0, 0.0), pursuers)
    assert m.heading == pytest.approx(math.pi / 2)  # straight away from (0, -2)
    assert pose[1] > 0.0
    far = np.array([[50.0, 50.0]])
    m2 = maneuver({"kind": "evasive", "speed": 1.0, "heading": 0.3, "flee_range": 5.0})
    m2.step(0.0, DT, (0.0, 0.0, 0.3), far)
    assert m2.heading == pytest.approx(0.3)


def test_evasive_slides_along_wall_and_escapes_corner() -> None:
    bounds: Bounds = ((-10.0, -10.0), (10.0, 10.0))
    m = maneuver({"kind": "evasive", "speed": 1.0, "heading": 0.0, "flee_range": 5.0}, bounds)
    # Pursuer to the west of a goal at the east wall: it runs along the wall, not into it.
    m.step(0.0, DT, (9.9, 0.0, 0.0), np.array([[7.0, -1.0]]))
    assert m.vx == pytest.approx(0.0) and m.vy > 0.0
    # Cornered at the north-east: it breaks out along a wall.
    m.step(0.0, DT, (9.9, 9.9, 0.0), np.array([[8.0, 8.0]]))
    assert m.speed == 1.0 and (m.vx < 0.0 or m.vy < 0.0)


def test_waypoints_stop_and_loop() -> None:
    pts = [[2.0, 0.0], [2.0, 2.0]]
    m = maneuver({"kind": "waypoints", "speed": 1.0, "points": pts, "loop": False})
    path = run(m, 600)
    assert path[-1, :2] == pytest.approx((2.0, 2.0))
    assert m.speed == 0.0 and m.velocity == (0.0, 0.0)
    looping = maneuver({"kind": "waypoints", "speed": 1.0, "points": pts, "loop": True})
    path = run(looping, 500)  # 5 m: 2 to p0, 2 to p1, 1 back towards p0
    assert looping.speed == 1.0
    assert path[-1, :2] == pytest.approx((2.0, 1.0))
    assert looping.heading == pytest.approx(-math.pi / 2)


def test_external_velocity_and_clamp() -> None:
    bounds: Bounds = ((-1.0, -1.0), (1.0, 1.0))
    m = maneuver({"kind": "external"}, bounds)
    assert isinstance(m, ExternalManeuver)
    assert m.velocity == (0.0, 0.0)
    m.set_velocity(3.0, 0.0)
    path = run(m, 100)
    assert path[-1, 0] == pytest.approx(1.0) and m.speed == pytest.approx(3.0)
    with pytest.raises(ValueError, match="finite"):
        m.set_velocity(float("nan"), 0.0)


KINDS: list[dict[str, Any]] = [
    {"kind": "straight", "speed": 3.0, "heading": 0.4},
    {"kind": "circle", "speed": 3.0, "heading": 0.4, "turn_rate": 0.05},
    {"kind": "zigzag", "speed": 3.0, "heading": 0.4, "amplitude": 2.0, "period": 4.0},
    {"kind": "random_turns", "speed": 3.0, "heading": 0.4, "mean_interval": 1.0},
    {"kind": "evasive", "speed": 3.0, "heading": 0.4, "flee_range": 50.0},
    {"kind": "waypoints", "speed": 3.0, "points": [[0, 0], [100, 100]], "loop": True},
]


@pytest.mark.parametrize("cfg", KINDS, ids=[k["kind"] for k in KINDS])
def test_every_kind_stays_in_bounds(cfg: dict[str, Any]) -> None:
    bounds: Bounds = ((-20.0, -15.0), (25.0, 10.0))
    m = maneuver(cfg, bounds, seed=4)
    pursuers = np.array([[-5.0, -5.0]])
    path = run(m, 5000, (1.0, 1.0), pursuers)
    assert (path[:, 0] >= -20.0).all() and (path[:, 0] <= 25.0).all()
    assert (path[:, 1] >= -15.0).all() and (path[:, 1] <= 10.0).all()
    assert np.ptp(path[:, 0]) > 1.0  # it moved


@settings(max_examples=40, deadline=None)
@given(
    kind=st.sampled_from(KINDS[:5]),
    width=st.floats(2.0, 50.0),
    height=st.floats(2.0, 50.0),
    fx=st.floats(0.0, 1.0),
    fy=st.floats(0.0, 1.0),
    px=st.floats(-60.0, 60.0),
    py=st.floats(-60.0, 60.0),
    seed=st.integers(0, 1000),
)
def test_property_bounded(
    kind: dict[str, Any],
    width: float,
    height: float,
    fx: float,
    fy: float,
    px: float,
    py: float,
    seed: int,
) -> None:
    bounds: Bounds = ((0.0, 0.0), (width, height))
    m = maneuver(kind, bounds, seed=seed)
    path = run(m, 300, (fx * width, fy * height), np.array([[px, py]]))
    assert (path[:, 0] >= 0.0).all() and (path[:, 0] <= width).all()
    assert (path[:, 1] >= 0.0).all() and (path[:, 1] <= height).all()
