"""The physics world: exact kinematics, saturation, collisions, capture, end, summary."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pursuit_msgs.errors import PursuitError
from sim_world.scenario import load_scenario, parse_scenario
from sim_world.world import CommandError, World, WorldError, initial_heading

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def robot(ident: str, x: float, y: float, heading: float | None = 0.0, **kw: Any) -> dict[str, Any]:
    start = [x, y] if heading is None else [x, y, heading]
    return {"id": ident, "start": start, "speed": 2.0, "law": "vpgl", **kw}


def world(robots: list[dict[str, Any]], seed: int | None = None, **over: Any) -> World:
    data: dict[str, Any] = {
        "name": "w",
        "dt": 0.01,
        "capture_radius": 0.5,
        "end": {"on": "first_capture", "max_time": 100},
        "goal": {"start": [1000, 1000]},
        "robots": robots,
    }
    data.update(over)
    return World(parse_scenario(data), seed=seed)


def drive(w: World, v: float, om: float, steps: int) -> list[Any]:
    events = []
    vv = np.full(w.n, v)
    ww = np.full(w.n, om)
    for _ in range(steps):
        if w.done:
            break
        events += w.step(vv, ww)
    return events


@pytest.mark.parametrize("n", [1, 3], ids=["scalar path", "vector path"])
def test_exact_arc(n: int) -> None:
    w = world([robot(f"r{i}", 0.0, 10.0 * i, 0.0) for i in range(n)])
    v, om, steps = 1.5, 0.7, 1000
    drive(w, v, om, steps)
    t = steps * w.dt
    expected_x = v / om * math.sin(om * t)
    expected_y = v / om * (1.0 - math.cos(om * t))
    pose = w.robot_poses()
    assert pose[:, 0] == pytest.approx(expected_x, abs=1e-9)
    assert pose[:, 1] - 10.0 * np.arange(n) == pytest.approx(expected_y, abs=1e-9)
    assert pose[0, 2] == pytest.approx(math.remainder(om * t, 2 * math.pi), abs=1e-9)
    assert w.time == pytest.approx(t) and w.tick == steps
    assert w.path_length == pytest.approx(v * t)


def test_straight_line_and_wrap() -> None:
    w = world([robot("r0", 0.0, 0.0, math.pi - 0.001), robot("r1", 0.0, 5.0, 3.0)])
    drive(w, 1.0, 0.0, 100)
    p = w.robot_poses()
    assert p[0, 0] == pytest.approx(math.cos(math.pi - 0.001), rel=1e-12)
    drive(w, 0.0, 1.0, 10)  # θ crosses π: wrapped into (−π, π]
    assert (np.abs(w.robot_poses()[:, 2]) <= math.pi).all()
    assert w.robot_poses()[0, 2] < 0.0


def test_scalar_and_vector_paths_agree() -> None:
    rng = np.random.default_rng(0)
    v = rng.uniform(-1, 3, 500)
    om = rng.uniform(-5, 5, 500)
    one = world([robot("a", 1.0, 2.0, 0.3)])
    two = world([robot("a", 1.0, 2.0, 0.3), robot("b", 1.0, 2.0, 0.3)], independent_robots=True)
    for k in range(500):
        one.step(np.array([v[k]]), np.array([om[k]]))
        two.step(np.array([v[k], v[k]]), np.array([om[k], om[k]]))
    assert np.allclose(one.robot_poses()[0], two.robot_poses()[0], atol=1e-9)
    assert np.allclose(two.robot_poses()[0], two.robot_poses()[1], atol=0)


def test_saturation() -> None:
    w = world([robot("r0", 0, 0, max_turn_rate=1.0), robot("r1", 0, 5, max_turn_rate=2.0)])
    w.step(np.array([5.0, -1.0]), np.array([10.0, -10.0]))
    assert w.robot_velocities().tolist() == [[2.0, 1.0], [0.0, -2.0]]
    one = world([robot("r0", 0, 0, max_turn_rate=1.0)])
    one.step(np.array([-3.0]), np.array([-9.0]))
    assert one.robot_velocities().tolist() == [[0.0, -1.0]]


@pytest.mark.parametrize("n", [1, 2])
def test_rejects_bad_commands(n: int) -> None:
    w = world([robot(f"r{i}", 0, 3 * i) for i in range(n)])
    good = np.ones(n)
    for bad in (np.full(n, np.nan), np.full(n, np.inf)):
        with pytest.raises(CommandError, match="non-finite"):
            w.step(bad, good)
        with pytest.raises(CommandError):
            w.step(good, bad)
    with pytest.raises(CommandError, match="expected"):
        w.step(np.ones(n + 1), np.ones(n + 1))
    assert issubclass(CommandError, PursuitError)
    assert w.tick == 0 and np.isfinite(w.robot_poses()).all()


@pytest.mark.parametrize("n", [1, 2], ids=["alone", "with a far robot"])
def test_collision_with_circle_and_polygon(n: int) -> None:
    robots = [robot("r0", 0.0, 0.0, 0.0)]
    if n == 2:
        robots.append(robot("far", -50.0, -50.0, 0.0))
    obstacles = [
        {"kind": "circle", "center": [5.0, 0.0], "radius": 1.0, "id": "disc"},
        {"kind": "polygon", "points": [[10, -1], [12, -1], [12, 1], [10, 1]], "id": "box"},
    ]
    w = world(robots, obstacles=obstacles)
    events = drive(w, 1.0, 0.0, 1500)  # through the disc, then through the box
    hits = [e for e in events if e.kind == "collision" and e.robot_id == "r0"]
    assert [e.detail for e in hits] == [
        "collision with obstacle disc",
        "collision with obstacle box",
    ]
    assert w.collisions[0] == 2
    s = w.summary(0.0)
    assert s["robots"][0]["collisions"] == 2
    assert s["robots"][0]["min_clearance"] == 0.0  # the centre crossed both surfaces
    if n == 2:
        assert s["robots"][1]["collisions"] == 0
        assert s["robots"][1]["min_clearance"] > 0.0


def test_min_clearance_matches_brute_force() -> None:
    obstacles = [
        {"kind": "circle", "center": [5.0, 2.0], "radius": 1.0},
        {"kind": "polygon", "points": [[9, -4], [13, -3], [11, -1]]},
        {"kind": "circle", "center": [20.0, 9.0], "radius": 2.0},
    ]
    robots = [robot("a", 0.0, 0.0, 0.0), robot("b", 0.0, -6.0, 0.2)]
    for group in (robots[:1], robots):
        w = world(group, obstacles=obstacles)
        geometry = w.scenario.obstacle_geometry()
        best = np.maximum(geometry.surface_distance(w.robot_poses()[:, :2]).min(axis=1), 0.0)
        for k in range(2500):
            w.step(np.full(w.n, 1.0), np.full(w.n, 0.3 * math.sin(k / 150)))
            d = geometry.surface_distance(w.robot_poses()[:, :2]).min(axis=1)
            best = np.minimum(best, np.maximum(d, 0.0))
        got = [r["min_clearance"] for r in w.summary(0.0)["robots"]]
        assert got == pytest.approx(best.tolist(), abs=1e-9)


def test_robot_robot_collision_counted_for_both() -> None:
    w = world([robot("a", 0.0, 0.0, 0.0), robot("b", 4.0, 0.0, math.pi)])
    events = drive(w, 1.0, 0.0, 300)
    hits = sorted((e.robot_id, e.detail) for e in events if e.kind == "collision")
    assert hits == [("a", "collision with robot b"), ("b", "collision with robot a")]
    assert w.collisions == [1, 1]


def test_initial_overlap_not_a_collision_and_independent_robots() -> None:
    w = world([robot("a", 0.0, 0.0, 0.0), robot("b", 0.1, 0.0, 0.0)])
    assert not [e for e in drive(w, 1.0, 0.0, 50) if e.kind == "collision"]
    ghost = world(
        [robot("a", 0.0, 0.0, 0.0), robot("b", 4.0, 0.0, math.pi)], independent_robots=True
    )
    assert not [e for e in drive(ghost, 1.0, 0.0, 300) if e.kind == "collision"]
    assert len(ghost.sense(0)[1]) == 0


def test_sense() -> None:
    obstacles = [
        {"kind": "circle", "center": [10.0, 0.0], "radius": 1.0},
        {"kind": "circle", "center": [40.0, 0.0], "radius": 1.0},
        {"kind": "polygon", "points": [[0, 14], [2, 14], [2, 16], [0, 16]]},
    ]
    robots = [robot("a", 0, 0), robot("b", 0, 10), robot("c", 30, 30)]
    w = world(robots, obstacles=obstacles, sensing={"range": 14.5})
    obstacle_idx, neighbor_idx = w.sense(0)
    assert obstacle_idx.tolist() == [0, 2]  # the polygon's surface is 14 m away
    assert neighbor_idx.tolist() == [1]
    # A superset of guidance's active region: enclosing circles enlarged by d_R + margin.
    reach = 14.5 + 0.3 + w.sense_slack
    edge = world(
        [robot("a", 0, 0), robot("b", reach + 0.3 - 0.01, 0), robot("c", 0, -(reach + 0.31))],
        obstacles=[{"kind": "circle", "center": [0.0, reach + 0.99], "radius": 1.0}],
        sensing={"range": 14.5},
    )
    assert edge.sense(0)[0].tolist() == [0]
    assert edge.sense(0)[1].tolist() == [1]
    assert w.obstacle_circles().shape == (3, 3)
    assert w.obstacles[2].kind == "polygon" and w.obstacles[2].points is not None
    assert w.obstacles[0].points is None and w.obstacles[0].id == "o0"


def test_capture_first_and_all() -> None:
    robots = [robot("near", 0.0, 0.0, 0.0), robot("far", -4.0, 0.0, 0.0)]
    common: dict[str, Any] = {"goal": {"start": [3.0, 0.0]}, "capture_radius": 1.0}
    first = world(robots, **common)
    events = drive(first, 2.0, 0.0, 200)
    assert [e.kind for e in events] == ["captured", "end"]
    assert first.done and first.captured_by == ["near"]
    assert first.capture_times["near"] == pytest.approx(1.0, abs=0.011)
    with pytest.raises(WorldError):
        first.step(np.zeros(2), np.zeros(2))

    both = world(robots, end={"on": "all_captured", "max_time": 100}, **common)
    events = []
    while not both.done:
        events += both.step(np.array([2.0, 2.0]), np.zeros(2))
        if both.captured_by == ["near"]:
            frozen = both.robot_poses()[0].copy()
    assert both.captured_by == ["near", "far"]
    assert both.capture_times["far"] == pytest.approx(3.0, abs=0.011)
    assert np.array_equal(both.robot_poses()[0], frozen)  # captured robots stay stopped
    assert both.robot_velocities()[0].tolist() == [0.0, 0.0]
    assert events[-1].kind == "end" and "all_captured" in events[-1].detail


def test_max_time_end() -> None:
    w = world([robot("r0", 0, 0)], end={"on": "first_capture", "max_time": 0.5})
    events = drive(w, 1.0, 0.0, 50)
    assert w.done and w.tick == 50 and events[-1].kind == "end"
    assert "max_time" in events[-1].detail
    s = w.summary(0.1)
    assert s["captured"] is False and s["capture_time"] is None


def test_summary_shape() -> None:
    w = world(
        [robot("r0", 0.0, 0.0, 0.0), robot("r1", 0.0, 3.0, 0.0, law="dpgl", alpha=0.2)],
        goal={"start": [3.0, 0.0]},
        capture_radius=1.0,
    )
    drive(w, 2.0, 0.0, 200)
    s = w.summary(wall_time=0.25)
    assert list(s) == [
        "scenario",
        "captured",
        "capture_time",
        "captured_by",
        "sim_time",
        "ticks",
        "wall_time",
        "robots",
    ]
    assert s["scenario"] == "w" and s["captured"] is True and s["captured_by"] == ["r0"]
    assert s["ticks"] == w.tick and s["sim_time"] == pytest.approx(w.time)
    assert s["wall_time"] == 0.25
    keys = ["id", "law", "alpha", "capture_time", "path_length", "start_range", "min_clearance"]
    keys += ["collisions", "final_range"]
    assert [list(r) for r in s["robots"]] == [keys, keys]
    r0, r1 = s["robots"]
    assert r0["final_range"] <= 1.0 and r1["capture_time"] is None
    assert r1["alpha"] == 0.2 and r0["min_clearance"] is None
    json.dumps(s)  # plain JSON types


def test_initial_heading_is_theta_star() -> None:
    w = world(
        [
            robot("v", 0.0, 0.0, None),
            robot("d", 0.0, 0.0, None, law="dpgl", alpha=-0.3),
            robot("p", 0.0, 0.0, None, law="pn"),
            robot("given", 0.0, 0.0, 1.0),
        ],
        goal={"start": [0.0, 10.0]},
        independent_robots=True,
    )
    headings = w.robot_poses()[:, 2]
    assert headings == pytest.approx([math.pi / 2, math.pi / 2 - 0.3, math.pi / 2, 1.0])
    assert initial_heading("dpgl", 0.1, (0, 0), (1, 0)) == pytest.approx(0.1)


def test_observed_goals_and_determinism() -> None:
    data = {
        "goal": {
            "start": [0.0, 0.0],
            "motion": {"kind": "random_turns", "speed": 1.0, "mean_interval": 0.3},
        },
        "sensing": {"range": 15, "noise_std": 0.2},
    }
    robots = [robot("a", 5.0, 0.0), robot("b", -5.0, 0.0)]

    def trace(seed: int) -> tuple[np.ndarray, np.ndarray]:
        w = world(robots, seed=seed, **data)
        seen = []
        for _ in range(300):
            seen.append(w.observed_goals())
            w.step(np.array([0.5, 0.5]), np.array([0.1, -0.1]))
        return np.array(seen), w.goal_pose()

    a, ga = trace(3)
    b, gb = trace(3)
    _, gc = trace(4)
    assert np.array_equal(a, b) and np.array_equal(ga, gb)
    assert not np.allclose(ga, gc)
    assert a.std() > 0.0
    exact = world(robots, goal={"start": [2.0, 3.0]})
    assert exact.observed_goals().tolist() == [[2.0, 3.0], [2.0, 3.0]]
    assert exact.goal_velocity().tolist() == [0.0, 0.0]


def test_swarm_world_determinism() -> None:
    sc = load_scenario(SCENARIOS / "swarm-20.yaml")
    w1, w2 = World(sc), World(sc)
    rng = np.random.default_rng(0)
    for _ in range(200):
        v = rng.uniform(0, 1.25, w1.n)
        om = rng.uniform(-1, 1, w1.n)
        e1, e2 = w1.step(v, om), w2.step(v, om)
        assert e1 == e2
    assert np.array_equal(w1.robot_poses(), w2.robot_poses())
    assert w1.summary(0.0) == w2.summary(0.0)


def test_world_attributes() -> None:
    sc = load_scenario(SCENARIOS / "paper-s2.yaml")
    w = World(sc)
    assert w.robot_ids == ["vpgl", "dpgl_minus", "dpgl_plus"]
    assert w.index_of["dpgl_plus"] == 2
    assert w.specs[1].law == "dpgl" and w.specs[1].alpha == pytest.approx(-math.pi / 15)
    assert w.dt == 0.01 and w.capture_radius == 1.0 and w.sensing_range == 15.0
    assert w.bounds is None and w.robot_radii().tolist() == [0.3, 0.3, 0.3]
    assert w.goal_velocity() == pytest.approx([0.0, 1.0])
    assert w.obstacle_circles().shape == (0, 3)


def ideal_vpgl(w: World) -> None:
    """Run a world with the paper's VPGL exactly (θ = λ each step, through w = Δθ / dt)."""
    while not w.done:
        p = w.robot_poses()
        g = w.goal_pose()
        gv = w.goal_velocity()
        # heading that keeps aligned with the LOS at the end of the step
        nxt = g[:2] + gv * w.dt
        los = np.arctan2(nxt[1] - p[:, 1], nxt[0] - p[:, 0])
        w.step(
            np.full(w.n, 1e9), np.remainder(los - p[:, 2] + np.pi, 2 * np.pi) / w.dt - np.pi / w.dt
        )


def test_paper_s2_vpgl_closed_form() -> None:
    sc = load_scenario(SCENARIOS / "paper-s2.yaml")
    data = sc.model_dump(by_alias=True)
    data["robots"] = [data["robots"][0]]
    data["robots"][0]["max_turn_rate"] = 100.0
    w = World(parse_scenario(data))
    ideal_vpgl(w)
    # docs/METHOD.md §2: t_f = (r0 (vR + vG cos αG0) − ε (vR + vG cos αGf)) / (vR² − vG²), αGf ≈ 0
    r0, v_r, v_g, eps = math.hypot(50, 50), 1.25, 1.0, 1.0
    cos0 = math.cos(math.pi / 2 - math.pi / 4)
    t_f = (r0 * (v_r + v_g * cos0) - eps * (v_r + v_g)) / (v_r**2 - v_g**2)
    assert w.capture_times["vpgl"] == pytest.approx(t_f, abs=0.3)
    assert t_f == pytest.approx(242.0, abs=0.5)


def test_evasive_goal_ignores_captured_robots() -> None:
    w = world(
        [robot("near", 0.0, 0.0, 0.0), robot("far", 0.0, 8.0, 0.0)],
        goal={
            "start": [0.9, 0.0],
            "motion": {"kind": "evasive", "speed": 0.1, "flee_range": 20.0},
        },
        capture_radius=1.0,
        end={"on": "all_captured", "max_time": 10},
    )
    w.step(np.zeros(2), np.zeros(2))
    assert w.captured_by == ["near"]
    w.step(np.zeros(2), np.zeros(2))
    vx, vy = w.goal_velocity()
    assert vy < 0.0 and abs(vx) < abs(vy)  # flees "far" (north of it), not "near"
