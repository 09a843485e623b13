"""BatchPursuer against N scalar Pursuers on the same inputs, and its pairing helpers."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from services.guidance import (
    BatchPursuer,
    Decision,
    GuidanceParams,
    InvalidPerceptionError,
    Perception,
    Pursuer,
    RobotSpec,
    avoidance,
)
from services.guidance.batch import make_together
from services.guidance.geometry import wrap_angle
from services.guidance.polar_diagram import PolarDiagram
from tests.support.guidance import DT


def _specs(rng: np.random.Generator, n: int) -> list[RobotSpec]:
    laws = ["vpgl", "dpgl", "pn"]
    return [
        RobotSpec(
            f"r{i}",
            laws[i % 3],
            alpha=float(rng.uniform(-0.6, 0.6)),
            speed=float(rng.uniform(0.8, 1.5)),
            max_turn_rate=float(rng.uniform(1.5, 3.0)),
            radius=float(rng.uniform(0.2, 0.4)),
        )
        for i in range(n)
    ]


def _run_both(
    seed: int, n: int, steps: int, with_velocity: bool, robot_avoidance: str = "static"
) -> int:
    """Closed loop driven by the batch; every row also through its own Pursuer. Returns the
    number of avoidance decisions seen.
    With robot_avoidance 'velocity' the robots' velocities are observed (one parked robot
    moves too), so neighbours are velocity obstacles and the robots brake."""
    rng = np.random.default_rng(seed)
    params = GuidanceParams(sensing_range=8.0, robot_avoidance=robot_avoidance)
    specs = _specs(rng, n)
    batch = BatchPursuer(specs, params)
    scalar = [Pursuer(s, params) for s in specs]
    obstacles = np.column_stack(
        [rng.uniform(-12, 12, 25), rng.uniform(-12, 12, 25), rng.uniform(0.2, 1.5, 25)]
    )
    poses = np.column_stack(
        [rng.uniform(-15, 15, n), rng.uniform(-15, 15, n), rng.uniform(-math.pi, math.pi, n)]
    )
    radii = np.array([s.radius for s in specs])
    # Two parked robots that are not rows, then the rows' own robots.
    parked = np.array([[3.0, 3.0, 0.3], [-4.0, 1.0, 0.3]])
    self_index = np.arange(n) + len(parked)
    avoidance = 0
    braked = 0
    v_prev = np.zeros(n)
    for k in range(steps):
        t = k * DT
        goal = np.array([2.0 * math.cos(0.1 * t), 0.5 * t - 3.0])
        gvel = np.array([-0.2 * math.sin(0.1 * t), 0.5])
        goals = np.tile(goal, (n, 1))
        gv = np.tile(gvel, (n, 1)) if with_velocity else None
        active = rng.random(n) > 0.05
        others = np.vstack([parked, np.column_stack([poses[:, :2], radii])])
        velocity = np.vstack(
            [
                [[0.0, 0.0], [0.4, -0.3]],
                np.column_stack([v_prev * np.cos(poses[:, 2]), v_prev * np.sin(poses[:, 2])]),
            ]
        )
        out = batch.step(
            t, poses, goals, obstacles, others, self_index, gv, active, other_velocity=velocity
        )
        for i in range(n):
            if not active[i]:
                assert (out.v[i], out.w[i], out.mode[i]) == (0.0, 0.0, "inactive")
                continue
            neighbors = np.delete(others, self_index[i], axis=0)
            p = Perception(
                t,
                (float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2])),
                (float(goal[0]), float(goal[1])),
                (float(gvel[0]), float(gvel[1])) if with_velocity else None,
                obstacles,
                neighbors,
                np.delete(velocity, self_index[i], axis=0),
            )
            want = scalar[i].step(p)
            got = out.decision(i)
            assert got.mode == want.mode, (k, i)
            assert got.v == pytest.approx(want.v, abs=1e-9)
            braked += want.v < scalar[i].spec.speed and want.mode != "captured"
            assert got.w == pytest.approx(want.w, abs=1e-9)
            assert got.los_rate == pytest.approx(want.los_rate, abs=1e-9)
            assert got.detour == want.detour
            assert got.theta_star == pytest.approx(want.theta_star, abs=1e-9)
            _same_sectors_and_point(got, want)
            avoidance += want.mode == "avoidance"
        # Move the robots with the batch's commands (exact unicycle steps).
        v, w, th = out.v, out.w, poses[:, 2]
        v_prev = v.copy()
        straight = np.abs(w) < 1e-12
        ws = np.where(straight, 1.0, w)
        poses[:, 0] += np.where(
            straight, v * np.cos(th) * DT, v / ws * (np.sin(th + w * DT) - np.sin(th))
        )
        poses[:, 1] += np.where(
            straight, v * np.sin(th) * DT, -v / ws * (np.cos(th + w * DT) - np.cos(th))
        )
        poses[:, 2] = wrap_angle(th + w * DT)
    if robot_avoidance == "static":
        assert braked == 0
    else:
        assert braked > 0  # the braking path was compared too
    return avoidance


@pytest.mark.parametrize("with_velocity", [False, True])
def test_batch_equals_scalar_dense(with_velocity: bool) -> None:
    assert _run_both(seed=3, n=24, steps=300, with_velocity=with_velocity) > 300


def test_batch_equals_scalar_other_seed() -> None:
    assert _run_both(seed=5, n=24, steps=300, with_velocity=False) > 300


@pytest.mark.parametrize("seed", [7, 11])
def test_batch_equals_scalar_with_velocity_obstacles_and_braking(seed: int) -> None:
    assert (
        _run_both(seed=seed, n=24, steps=300, with_velocity=True, robot_avoidance="velocity") > 300
    )


def _same_sectors_and_point(got: Decision, want: Decision) -> None:
    """The parts of a full Decision that the compiled `statuses` makes: blocked sectors and
    point A, as `assess` made them (to rounding)."""
    assert len(got.blocked) == len(want.blocked)
    assert np.array(got.blocked).reshape(-1) == pytest.approx(
        np.array(want.blocked).reshape(-1), abs=1e-9
    )
    assert (got.waypoint is None) == (want.waypoint is None)
    if want.waypoint is not None:
        assert got.waypoint == pytest.approx(want.waypoint, abs=1e-9)


def test_decisions_of_many_rows_and_deferred_ones_equal_each_rows_decision() -> None:
    rng = np.random.default_rng(4)
    n = 30
    specs = _specs(rng, n)
    batch = BatchPursuer(specs, GuidanceParams(sensing_range=8.0))
    poses = np.column_stack([rng.uniform(-8, 8, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    obstacles = np.column_stack([rng.uniform(-8, 8, (12, 2)), rng.uniform(0.3, 1.5, 12)])
    others = np.column_stack([poses[:, :2], np.full(n, 0.3)])
    goals = np.tile([20.0, 3.0], (n, 1))
    active = np.arange(n) % 7 != 3
    out = batch.step(0.0, poses, goals, obstacles, others, np.arange(n), active=active)
    rows = [5, 0, 29, 3, 5, 17]
    each = [out.decision(i) for i in rows]
    assert out.decisions(rows) == each
    later = [out.deferred(i) for i in rows]
    assert [f() for f in later] == each
    # made ahead, for the asked rows only, in one call
    again = batch.step(0.1, poses, goals, obstacles, others, np.arange(n), active=active)
    calls = [again.deferred(i) for i in rows[:3]]
    make_together([*calls, lambda: None])
    assert sorted(again._done) == sorted(rows[:3])
    assert [f() for f in calls] == again.decisions(rows[:3])
    assert each[3].mode == "inactive" and each[3].blocked == ()
    # the brief one: the same but for the blocked sectors and point A
    for i, whole in zip(rows, each, strict=True):
        assert out.brief(i) == whole._replace(waypoint=None, blocked=())
    assert {d.mode for d in out.decisions(range(n))} >= {"pursuit", "avoidance", "inactive"}
    with pytest.raises(IndexError):
        out.decisions([n])


def test_a_robot_inside_an_obstacle_reports_the_exit_point_as_point_a() -> None:
    spec = RobotSpec("a", "vpgl")
    params = GuidanceParams(robot_avoidance="static")
    circles = np.array([[0.5, 0.2, 1.0], [3.0, -1.0, 0.5]])
    p = Perception(0.0, (0.0, 0.0, 0.4), (20.0, 5.0), None, circles, np.zeros((0, 3)))
    want = Pursuer(spec, params).step(p)
    out = BatchPursuer([spec], params).step(
        0.0, [[0.0, 0.0, 0.4]], [[20.0, 5.0]], circles, np.zeros((0, 3)), [-1]
    )
    got = out.decision(0)
    assert want.mode == got.mode == "avoidance" and want.waypoint is not None
    _same_sectors_and_point(got, want)


def test_batch_modes_and_capture() -> None:
    specs = [RobotSpec("a", "vpgl"), RobotSpec("b", "dpgl", alpha=0.2)]
    b = BatchPursuer(specs, GuidanceParams())
    poses = np.array([[0.0, 0.0, 0.0], [9.5, 0.0, 0.0]])
    goals = np.array([[10.0, 0.0], [10.0, 0.0]])
    out = b.step(0.0, poses, goals, np.zeros((0, 3)), np.zeros((0, 3)), [-1, -1])
    assert list(out.mode) == ["pursuit", "captured"]
    assert out.v.tolist() == [1.25, 0.0] and out.w[1] == 0.0
    assert out.decision(1).blocked == ()
    assert out.decision(0).blocked == ((math.pi / 2, -math.pi / 2),)
    assert len(out) == 2
    with pytest.raises(InvalidPerceptionError):
        b.step(0.1, poses[:1], goals, np.zeros((0, 3)), np.zeros((0, 3)), [-1, -1])
    with pytest.raises(InvalidPerceptionError, match="non-finite"):
        b.step(0.1, np.full((2, 3), np.nan), goals, np.zeros((0, 3)), np.zeros((0, 3)), [-1, -1])


def test_inactive_rows_may_carry_nan() -> None:
    specs = [RobotSpec("a", "vpgl"), RobotSpec("b", "vpgl")]
    b = BatchPursuer(specs, GuidanceParams())
    poses = np.array([[0.0, 0.0, 0.0], [np.nan, np.nan, np.nan]])
    goals = np.array([[10.0, 0.0], [np.nan, 0.0]])
    obstacles = np.array([[5.0, 0.1, 1.0]])
    others = np.array([[0.0, 0.0, 0.3], [20.0, 20.0, 0.3]])
    out = b.step(0.0, poses, goals, obstacles, others, [0, 1], active=[True, False])
    assert list(out.mode) == ["avoidance", "inactive"]
    assert (out.v[1], out.w[1]) == (0.0, 0.0)
    with pytest.raises(InvalidPerceptionError, match="non-finite circle"):
        b.step(0.1, poses, goals, np.array([[np.inf, 0.0, 1.0]]), others, [0, 1], active=[1, 0])


def test_batch_equals_scalar_in_the_rare_cases_of_assess(monkeypatch: pytest.MonkeyPatch) -> None:
    """A committed robot among random circles: the compiled plan equals `assess` also when
    the blocked sectors cover every direction (it backs away) and when the committed edge
    lies in the escape half (the free direction of H closest to λ); both cases occur."""
    seen = {"boxed": 0, "free": 0}
    boxed, free = avoidance.boxed_plan, PolarDiagram.free_direction_closest

    def counted_boxed(*a: Any) -> Any:
        seen["boxed"] += 1
        return boxed(*a)

    def counted_free(*a: Any) -> Any:
        seen["free"] += 1
        return free(*a)

    monkeypatch.setattr(avoidance, "boxed_plan", counted_boxed)
    monkeypatch.setattr(PolarDiagram, "free_direction_closest", counted_free)
    rng = np.random.default_rng(0)
    params = GuidanceParams(robot_avoidance="static")
    spec = RobotSpec("a", "vpgl")
    for _ in range(800):
        k = int(rng.integers(1, 9))
        bearing, distance = rng.uniform(-math.pi, math.pi, k), rng.uniform(1.0, 4.0, k)
        circles = np.column_stack(
            [distance * np.cos(bearing), distance * np.sin(bearing), rng.uniform(0.3, 1.5, k)]
        )
        heading, g = rng.uniform(-math.pi, math.pi, 2).tolist()
        goal = (20.0 * math.cos(g), 20.0 * math.sin(g))
        left = bool(rng.integers(2))
        scalar = Pursuer(spec, params)
        scalar._side = "left" if left else "right"
        batch = BatchPursuer([spec], params)
        batch._side[:] = 1 if left else -1
        p = Perception(0.0, (0.0, 0.0, heading), goal, None, circles, np.zeros((0, 3)))
        want = scalar.step(p)
        out = batch.step(0.0, [[0.0, 0.0, heading]], [goal], circles, np.zeros((0, 3)), [-1])
        got = out.decision(0)
        assert (got.mode, got.detour) == (want.mode, want.detour)
        assert got.w == pytest.approx(want.w, abs=1e-9)
        assert got.theta_star == pytest.approx(want.theta_star, abs=1e-9)
        _same_sectors_and_point(got, want)
    assert seen["boxed"] > 0 and seen["free"] > 0


def test_a_batch_of_no_rows_steps() -> None:
    b = BatchPursuer([], GuidanceParams())
    for k, obstacles in enumerate((np.zeros((0, 3)), np.array([[1.0, 1.0, 1.0]]))):
        out = b.step(0.1 * k, np.zeros((0, 3)), np.zeros((0, 2)), obstacles, np.zeros((0, 3)), [])
        assert len(out) == 0


def test_a_committed_detour_ends_when_no_circle_is_near_as_in_the_scalar_pursuer() -> None:
    """An obstacle to the right of the path, then none (the detour ends), then one to the
    left: the batch row picks its side afresh, as `Pursuer` does."""
    spec = RobotSpec("a", "vpgl")
    params = GuidanceParams(robot_avoidance="static")
    scalar = Pursuer(spec, params)
    batch = BatchPursuer([spec], params)
    none = np.zeros((0, 3))
    for k, circles in enumerate((np.array([[3.0, -0.2, 0.5]]), none, np.array([[3.0, 0.2, 0.5]]))):
        t = 0.1 * k
        p = Perception(t, (0.0, 0.0, 0.0), (20.0, 0.0), None, circles, none)
        want = scalar.step(p)
        got = batch.step(t, [[0.0, 0.0, 0.0]], [[20.0, 0.0]], circles, none, [-1]).decision(0)
        assert (got.mode, got.detour) == (want.mode, want.detour), k
        assert got.w == pytest.approx(want.w, abs=1e-9), k
        if k == 1:
            assert batch._side.tolist() == [0]
