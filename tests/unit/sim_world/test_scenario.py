"""Scenario files: validation errors name the field, shipped files load, swarm expansion."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pursuit_msgs.errors import ConfigError
from sim_world.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


def base(**over: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "t",
        "dt": 0.01,
        "capture_radius": 1.0,
        "end": {"on": "first_capture", "max_time": 10},
        "goal": {"start": [0, 0], "motion": {"kind": "straight", "speed": 1.0, "heading": 0.0}},
        "robots": [{"id": "r0", "start": [-5, 0], "speed": 1.25, "law": "vpgl"}],
    }
    data.update(over)
    return data


ROBOT = {"id": "a", "start": [0, 5], "speed": 1, "law": "vpgl"}


def error_of(data: Any, source: str = "x.yaml") -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, source)
    message = str(info.value)
    assert "\n" not in message
    assert isinstance(info.value, ConfigError)
    return message


def test_minimal_scenario_defaults() -> None:
    sc = parse_scenario(base())
    assert sc.sensing.range == 15.0 and sc.sensing.noise_std == 0.0
    (robot,) = sc.robots
    assert robot.radius == 0.3 and robot.max_turn_rate == 3.0 and robot.alpha == 0.0
    assert robot.heading is None
    assert sc.all_robots() == sc.robots


def test_dpgl_alpha_out_of_range_names_the_field() -> None:
    robots = [
        {"id": "r0", "start": [-5, 0], "speed": 1.25, "law": "vpgl"},
        {"id": "r1", "start": [-5, 1], "speed": 1.25, "law": "dpgl", "alpha": 2.0},
    ]
    msg = error_of(base(robots=robots), "scenarios/x.yaml")
    assert msg == "scenarios/x.yaml: robots.1.alpha: |alpha| must be < pi/2 (got 2.0)"


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"dt": -1}, "dt"),
        ({"capture_radius": float("nan")}, "capture_radius"),
        ({"end": {"on": "never"}}, "end.on"),
        ({"goal": {"start": [0, 0], "motion": {"kind": "circle", "speed": 1}}}, "turn_rate"),
        ({"goal": {"start": [0, 0], "motion": {"kind": "teleport"}}}, "goal.motion"),
        ({"robots": [{"id": "a/b", "start": [0, 1], "speed": 1, "law": "vpgl"}]}, "robots.0.id"),
        ({"robots": [{"id": "a", "start": [0], "speed": 1, "law": "vpgl"}]}, "robots.0.start"),
        ({"robots": [{"id": "a", "start": [0, 5], "speed": 1, "law": "xx"}]}, "robots.0.law"),
        (
            {"robots": [{"id": "a", "start": [0, 5], "speed": 1, "law": "vpgl", "bogus": 1}]},
            "bogus",
        ),
        (
            {"robots": [{"id": "a", "start": [0, 5], "speed": 1, "law": "vpgl", "alpha": 0.1}]},
            "alpha",
        ),
        ({"obstacles": [{"kind": "circle", "center": [3, 3], "radius": -1}]}, "obstacles.0"),
        (
            {"obstacles": [{"kind": "polygon", "points": [[0, 0], [2, 0], [1, 0.2], [1, 2]]}]},
            "obstacles.0.polygon.points",
        ),
        ({"bounds": [[10, 0], [0, 10]]}, "bounds"),
        ({"sensing": {"range": 0}}, "sensing.range"),
    ],
)
def test_errors_name_the_field(change: dict[str, Any], field: str) -> None:
    msg = error_of(base(**change))
    assert msg.startswith("x.yaml: ")
    assert field in msg


def test_duplicate_ids_rejected() -> None:
    robots = [
        {"id": "r0", "start": [-5, 0], "speed": 1.25, "law": "vpgl"},
        {"id": "r0", "start": [-5, 3], "speed": 1.25, "law": "vpgl"},
    ]
    assert "robots.1.id: duplicate robot id 'r0'" in error_of(base(robots=robots))


def test_robot_inside_obstacle_rejected() -> None:
    msg = error_of(base(obstacles=[{"kind": "circle", "center": [-5, 0], "radius": 1}]))
    assert "robots.0.start: inside obstacle o0" in msg


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"missing\.yaml: no such file"):
        load_scenario(tmp_path / "missing.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    with pytest.raises(ScenarioError, match="empty scenario file"):
        load_scenario(empty)
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="top level must be a mapping"):
        load_scenario(listing)
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: x\ngoal: {start: [0, 0]\nrobots: []\n")
    with pytest.raises(ScenarioError, match=r"broken.yaml: line \d+, column \d+: YAML syntax"):
        load_scenario(broken)


def test_end_on_key_is_not_a_boolean(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nend: {on: all_captured, max_time: 5}\ngoal: {start: [0, 0]}\n"
        "robots: [{id: r, start: [3, 0], speed: 1, law: pn}]\n"
    )
    sc = load_scenario(path)
    assert sc.end.on == "all_captured"
    assert sc.goal.motion.speed == 0.0  # default: a fixed goal


def test_seed_override(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nseed: 3\ngoal: {start: [0, 0]}\n"
        "robots: [{id: r, start: [3, 0], speed: 1, law: pn}]\n"
    )
    assert load_scenario(path).seed == 3
    assert load_scenario(path, seed=9).seed == 9


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_scenario_loads(path: Path) -> None:
    sc = load_scenario(path)
    assert sc.name == path.stem
    assert sc.robots
    assert path.read_text().startswith("#"), "each file starts with a comment header"


def test_paper_files_exist() -> None:
    names = {p.stem for p in SCENARIOS.glob("*.yaml")}
    expected = {"fig3-g1", "fig3-g2", "fig4", "paper-s1", "paper-s2", "paper-s2-ne"}
    expected |= {"paper-s3", "paper-s4", "swarm-20", "swarm-1000"}
    assert expected <= names


# -- swarm ----------------------------------------------------------------------------------


def swarm_data(placement: dict[str, Any], count: int = 40, seed: int = 5) -> dict[str, Any]:
    return base(
        seed=seed,
        robots=[],
        bounds=[[-30, -30], [30, 30]],
        obstacles=[
            {"kind": "circle", "center": [10, 0], "radius": 3},
            {"kind": "polygon", "points": [[-12, -2], [-8, -2], [-8, 2], [-12, 2]]},
        ],
        swarm={
            "count": count,
            "placement": placement,
            "speed": 1.3,
            "law": "dpgl",
            "alpha_spread": [-0.4, 0.4],
        },
    )


def assert_well_placed(sc: Scenario) -> None:
    xy = np.array([r.xy for r in sc.robots])
    radii = np.array([r.radius for r in sc.robots])
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    np.fill_diagonal(d, np.inf)
    assert (d >= radii[:, None] + radii[None, :]).all(), "robots overlap"
    clearance = sc.obstacle_geometry().surface_distance(xy)
    assert (clearance >= radii[:, None]).all(), "robot inside an obstacle"
    if sc.bounds is not None:
        (x0, y0), (x1, y1) = sc.bounds
        assert ((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)).all()


@pytest.mark.parametrize(
    "placement",
    [
        {"kind": "ring", "center": [0, 0], "radius": 10},
        {"kind": "box", "min": [-20, -20], "max": [20, 20]},
        {"kind": "random"},
    ],
    ids=["ring", "box", "random"],
)
def test_swarm_expansion_deterministic_and_non_overlapping(placement: dict[str, Any]) -> None:
    a = parse_scenario(swarm_data(placement))
    b = parse_scenario(swarm_data(placement))
    assert a.robots == b.robots
    assert len(a.robots) == 40
    assert [r.id for r in a.robots][:2] == ["s00", "s01"]
    alphas = [r.alpha for r in a.robots]
    assert alphas[0] == pytest.approx(-0.4) and alphas[-1] == pytest.approx(0.4)
    assert_well_placed(a)
    if placement["kind"] != "ring":
        c = parse_scenario(swarm_data(placement, seed=6))
        assert [r.start for r in c.robots] != [r.start for r in a.robots]


def test_ring_jitters_spots_inside_obstacles() -> None:
    # The ring of radius 10 crosses both obstacles: those spots must be moved.
    sc = parse_scenario(swarm_data({"kind": "ring", "center": [0, 0], "radius": 10}, count=60))
    assert_well_placed(sc)


def test_swarm_list_and_explicit_robots() -> None:
    data = swarm_data({"kind": "box", "min": [-20, -20], "max": [20, 20]}, count=5)
    data["robots"] = [{"id": "r0", "start": [0, -20], "speed": 1.25, "law": "vpgl"}]
    block = dict(data["swarm"])
    data["swarm"] = [block, {**block, "law": "pn", "alpha_spread": [0, 0]}]
    sc = parse_scenario(data)
    ids = [r.id for r in sc.robots]
    assert ids[0] == "r0" and ids[1] == "s0_0" and ids[-1] == "s1_4"
    assert len(ids) == 11
    assert_well_placed(sc)


def test_swarm_random_needs_bounds() -> None:
    data = swarm_data({"kind": "random"})
    del data["bounds"]
    assert "swarm.placement: random placement needs bounds" in error_of(data)


def test_swarm_impossible_placement() -> None:
    data = swarm_data({"kind": "box", "min": [-1, 20], "max": [1, 21]}, count=50)
    assert "swarm.placement: cannot place" in error_of(data)


def test_swarm_alpha_spread_checked() -> None:
    data = swarm_data({"kind": "random"})
    data["swarm"]["alpha_spread"] = [-2.0, 0.1]
    assert "swarm.alpha_spread" in error_of(data)


def test_polygon_enclosing_circle() -> None:
    sc = parse_scenario(
        base(obstacles=[{"kind": "polygon", "points": [[0, 0], [0, 2], [2, 2], [2, 0]]}])
    )
    shape = sc.obstacle_geometry().shapes[0]
    assert (shape.x, shape.y) == pytest.approx((1.0, 1.0))
    assert shape.radius == pytest.approx(math.sqrt(2.0))
    assert shape.points is not None and len(shape.points) == 4
