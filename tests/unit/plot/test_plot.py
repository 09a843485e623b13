"""Figures from a log: trajectories, ranges, polar diagrams (checked by their artists)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import Circle, Polygon, Rectangle

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from pursuit_msgs.models import (
    AgentStatus,
    BodyState,
    CircleObstacle,
    Event,
    Map,
    PolygonObstacle,
    Pose2D,
    WorldState,
)
from services.log.writer import LogWriter
from services.plot import command as plot

MAP = Map(
    obstacles=[
        CircleObstacle(id="c0", x=5.0, y=0.0, radius=1.0),
        PolygonObstacle(id="p0", points=[(2, 3), (4, 3), (4, 5), (2, 5)], x=3, y=4, radius=1.5),
    ],
    capture_radius=1.0,
)


def write_run(path: Path, ticks: int = 200) -> None:
    """Goal fixed at (10, 0); r0 drives along y = 0 from x = 0, r1 along y = -2; r0 captures."""
    dt = 0.05
    with LogWriter(path) as writer:
        writer.write_model(keys.map_key(), MAP, 1)
        for k in range(ticks):
            t = k * dt
            goal = BodyState(id="goal", pose=Pose2D(x=10.0, y=0.0))
            r0 = BodyState(id="r0", pose=Pose2D(x=min(t, 9.2), y=0.0))
            r1 = BodyState(id="r1", pose=Pose2D(x=min(t, 9.2), y=-2.0))
            state = WorldState(tick=k, stamp=t, goal=goal, robots=[r0, r1])
            log_ns = 10 + k * 50_000_000
            writer.write_model(keys.state_key(), state, log_ns)
            status = AgentStatus(
                robot_id="r0",
                tick=k,
                stamp=t,
                mode="avoidance" if 3.0 <= t <= 5.0 else "pursuit",
                law="vpgl",
                range=10.0 - t,
                los=0.0,
                los_rate=0.0,
                theta_star=0.2,
                blocked=[(-0.3, 0.3), (math.pi / 2, 3 * math.pi / 2)],
            )
            writer.write_model(keys.status_key("default", "r0"), status, log_ns)
        event = Event(tick=ticks - 1, stamp=9.2, kind="captured", robot_id="r0")
        writer.write_model(keys.events_key(), event, 10 + ticks * 50_000_000)


def test_load_run(tmp_path: Path) -> None:
    write_run(tmp_path / "run.mcap")
    log = plot.load_run(tmp_path / "run.mcap")
    trace = log.trace
    assert set(trace.robots) == {"r0", "r1"} and len(trace.goal.times) == 200
    assert trace.robots["r1"].xy[0].tolist() == [0.0, -2.0]
    assert trace.captures == [("r0", 9.2)] and len(trace.obstacles) == 2
    assert len(log.statuses["r0"]) == 200
    assert plot.snapshot_at(log.statuses["r0"], 4.01).mode == "avoidance"


def test_trajectories_figure_has_every_path_obstacle_and_capture(tmp_path: Path) -> None:
    write_run(tmp_path / "run.mcap")
    fig = plot.draw_trajectories(plot.load_run(tmp_path / "run.mcap").trace, title="t")
    (ax,) = fig.axes
    # goal path + goal start + per robot (path + start) + capture star
    assert len(ax.lines) == 2 + 2 * 2 + 1
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    polygons = [p for p in ax.patches if isinstance(p, Polygon)]
    assert len(polygons) == 1 and len(circles) == 2  # obstacle c0 and the capture circle
    assert {c.center for c in circles} == {(5.0, 0.0), (9.2, 0.0)}
    labels = {line.get_label() for line in ax.lines}
    assert {"goal", "r0", "r1", "capture"} <= labels
    robot_path = next(line for line in ax.lines if line.get_label() == "r0")
    assert len(robot_path.get_xdata()) == 200


def test_ranges_figure(tmp_path: Path) -> None:
    write_run(tmp_path / "run.mcap")
    fig = plot.draw_ranges(plot.load_run(tmp_path / "run.mcap").trace)
    goal_ax, obstacle_ax = fig.axes
    r0 = next(line for line in goal_ax.lines if line.get_label() == "r0")
    assert np.allclose(r0.get_ydata()[:10], 10.0 - 0.05 * np.arange(10))
    nearest = next(line for line in obstacle_ax.lines if line.get_label() == "r0")
    y = np.asarray(nearest.get_ydata())
    assert y[0] == pytest.approx(math.hypot(2, 3))  # from (0, 0) to the square's corner (2, 3)
    assert y.min() == pytest.approx(0.0)  # r0 drives through the circle c0


def test_surface_distance() -> None:
    square = PolygonObstacle(
        id="s", points=[(0, 0), (1, 0), (1, 1), (0, 1)], x=0.5, y=0.5, radius=1
    )
    points = np.array([[0.5, 0.5], [2.0, 0.5], [2.0, 2.0]])
    assert plot.surface_distance(points, square).tolist() == pytest.approx([0, 1, math.sqrt(2)])
    circle = CircleObstacle(id="c", x=0, y=0, radius=1)
    assert plot.surface_distance(np.array([[3.0, 4.0]]), circle).tolist() == [4.0]


def test_polar_histograms_and_figure(tmp_path: Path) -> None:
    write_run(tmp_path / "run.mcap")
    statuses = plot.load_run(tmp_path / "run.mcap").statuses["r0"]
    snapshots = [plot.snapshot_at(statuses, t) for t in (1.0, 4.0)]
    h = plot.polar_histograms(snapshots[0])
    n = len(h["H"])
    assert h["H2"].sum() == n // 2  # the escape half
    assert h["H1"].sum() == pytest.approx(0.6 / plot.BIN_RAD, abs=2)  # the beam (-0.3, 0.3)
    assert (h["H"] == (h["H1"] | h["H2"])).all()
    fig = plot.draw_polar(snapshots, title="r0")
    assert len(fig.axes) == 6 and all(ax.name == "polar" for ax in fig.axes)
    bars = [sum(isinstance(p, Rectangle) for p in ax.patches) for ax in fig.axes[:3]]
    assert bars == [h["H1"].sum(), h["H2"].sum(), h["H"].sum()]
    assert "avoidance" in fig.axes[3].get_title()
    assert all(len(ax.texts) == 1 for ax in fig.axes)  # the θ* arrow


def test_plot_command(tmp_path: Path) -> None:
    from services.cli import main

    write_run(tmp_path / "run.mcap")
    out = tmp_path / "fig" / "run.png"
    args = ["plot", str(tmp_path / "run.mcap"), "-o", str(out), "--ranges"]
    assert main([*args, "--polar-at", "1", "--polar-at", "4"]) == 0
    for path in (out, out.with_name("run-ranges.png"), out.with_name("run-polar.png")):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(tmp_path / "missing.mcap"), "-o", str(out)]) == 2


def test_plot_refuses_an_output_that_cannot_be_written_before_reading_the_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from services.cli import main

    write_run(tmp_path / "run.mcap")
    (tmp_path / "afile").touch()
    out = tmp_path / "afile" / "run.png"
    assert main(["plot", str(tmp_path / "run.mcap"), "-o", str(out)]) == 2
    assert capsys.readouterr().err == f"pursuit plot: {out}: cannot write: Not a directory\n"
    # a sibling figure's path too, before the first figure is written
    out = tmp_path / "run.png"
    (tmp_path / "run-ranges.png").mkdir()
    assert main(["plot", str(tmp_path / "run.mcap"), "-o", str(out), "--ranges"]) == 2
    ranges = tmp_path / "run-ranges.png"
    assert capsys.readouterr().err == f"pursuit plot: {ranges}: cannot write: Is a directory\n"
    assert not out.exists()


@pytest.mark.parametrize("t", [99999.0, -1.0, math.nan])
def test_a_polar_time_outside_the_log_is_refused_naming_its_span(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], t: float
) -> None:
    from services.cli import main

    write_run(tmp_path / "run.mcap")  # states from 0 to 9.95 s
    out = tmp_path / "run.png"
    argv = ["plot", str(tmp_path / "run.mcap"), "-o", str(out), "--polar-at", "1"]
    assert main([*argv, "--polar-at", str(t)]) == 2
    assert capsys.readouterr().err == (
        f"pursuit plot: {tmp_path / 'run.mcap'}: --polar-at {t:g}: "
        "the log spans sim time 0.00 to 9.95 s\n"
    )
    assert not out.exists()
    assert main([*argv, "--polar-at", "9.95"]) == 0  # the end as the message writes it


def test_draw_trace_from_a_headless_run(tmp_path: Path) -> None:
    from services.sim.command import simulate
    from sim_world.scenario import parse_scenario

    scenario = parse_scenario(
        {
            "name": "s",
            "capture_radius": 0.5,
            "goal": {"start": [10, 0], "motion": {"kind": "straight", "speed": 0.0, "heading": 0}},
            "robots": [{"id": "r0", "start": [0, 0], "speed": 1.25, "law": "vpgl"}],
            "obstacles": [
                {"kind": "circle", "center": [4, 3], "radius": 0.5},
                {"kind": "polygon", "points": [[0, 2], [1, 2], [1, 3]], "id": "p"},
            ],
        }
    )
    result = simulate(scenario, trace_every=1)
    trace = plot.trace_from_sim(result.trace, result.world)
    assert trace.robots["r0"].xy[0].tolist() == [0.0, 0.0]
    assert [o.id for o in trace.obstacles] == ["o0", "p"]
    assert [rid for rid, _ in trace.captures] == ["r0"]
    fig = plot.draw_trajectories(trace)
    ax = fig.axes[0]
    assert len(ax.patches) >= 3  # two obstacles and the capture circle
    plot.draw_trace(result.trace, result.world, "s", tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000


def write_two_runs(path: Path, *, run_ids: bool) -> None:
    """Two runs of one world appended in one log: r0 along y = 0, then along y = 5."""
    with LogWriter(path) as writer:
        for n, y in enumerate((0.0, 5.0)):
            run_map = MAP.model_copy(update={"run_id": f"run-{n + 1}" if run_ids else None})
            base = n * 10_000_000_000
            writer.write_model(keys.map_key(), run_map, base + 1)
            for k in range(50):
                goal = BodyState(id="goal", pose=Pose2D(x=10.0, y=y))
                robot = BodyState(id="r0", pose=Pose2D(x=k * 0.1, y=y))
                state = WorldState(tick=k, stamp=k * 0.05, goal=goal, robots=[robot])
                writer.write_model(keys.state_key(), state, base + 10 + k * 50_000_000)


@pytest.mark.parametrize("run_ids", [True, False])
def test_a_log_of_two_runs_is_refused_unless_one_is_chosen(tmp_path: Path, run_ids: bool) -> None:
    path = tmp_path / "two.mcap"
    write_two_runs(path, run_ids=run_ids)
    with pytest.raises(ConfigError, match="holds 2 runs of world default") as refused:
        plot.load_run(path)
    first, second = ("run-1", "run-2") if run_ids else ("run 1", "run 2")
    assert f"--run 1 ({first}), --run 2 ({second})" in str(refused.value)
    for run, y in ((1, 0.0), (2, 5.0)):
        trace = plot.load_run(path, run=run).trace
        assert len(trace.goal.times) == 50
        assert set(trace.robots["r0"].xy[:, 1]) == {y}
    with pytest.raises(ConfigError, match="--run 3, but the log holds 2"):
        plot.load_run(path, run=3)


def crowd() -> plot.Trace:
    """12 robots: 6 DPGL with distinct α₀, 6 VPGL, on parallel lines towards a fixed goal."""
    times = np.linspace(0.0, 10.0, 50)
    robots, laws = {}, {}
    for k in range(12):
        rid = f"{'d' if k < 6 else 'v'}{k % 6}"
        xy = np.column_stack([times, np.full_like(times, k - 6.0)])
        robots[rid] = plot.Path2D(times, xy)
        laws[rid] = ("dpgl", -0.5 + 0.2 * k) if k < 6 else ("vpgl", 0.0)
    goal = plot.Path2D(times, np.column_stack([np.full_like(times, 12.0), np.zeros_like(times)]))
    obstacles = [CircleObstacle(id="c", x=5.0, y=20.0, radius=1.0)]
    return plot.Trace(goal=goal, robots=robots, obstacles=obstacles, laws=laws)


def test_a_crowd_is_coloured_by_law_with_a_shade_per_deviation() -> None:
    trace = crowd()
    colours = plot.robot_colours(trace)
    dpgl = {colours[f"d{k}"] for k in range(6)}
    vpgl = {colours[f"v{k}"] for k in range(6)}
    assert len(dpgl) == 6  # a shade per α₀
    assert len(vpgl) == 1  # one α₀, one shade
    assert not dpgl & vpgl
    fig = plot.draw_trajectories(trace)
    (ax,) = fig.axes
    assert {t.get_text() for t in ax.texts} == set(trace.robots)  # each robot named at its end
    assert ax.get_title().startswith("12 robots (6 DPGL, 6 VPGL)")
    legend = ax.get_legend()
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[0] == "goal" and len(labels) == 3  # goal + one entry per law, not 12
    assert any(label.startswith("DPGL ×6, α₀ -0.50 to +0.50 rad") for label in labels)
    fig.canvas.draw()
    box, axes_box = legend.get_window_extent(), ax.get_window_extent()
    assert box.x0 >= axes_box.x1  # beside the plot, over no path


def test_the_ranges_legend_stays_off_the_lower_panel() -> None:
    fig = plot.draw_ranges(crowd())
    goal_ax, obstacle_ax = fig.axes
    fig.canvas.draw()
    legend = goal_ax.get_legend()
    assert len(legend.get_texts()) == 3  # capture radius + one entry per law
    box, lower = legend.get_window_extent(), obstacle_ax.get_window_extent()
    assert box.y0 >= lower.y1 or box.x0 >= lower.x1
    assert goal_ax.get_title() == "Ranges of 12 robots"


def test_the_polar_figure_explains_its_marks(tmp_path: Path) -> None:
    write_run(tmp_path / "run.mcap")
    statuses = plot.load_run(tmp_path / "run.mcap").statuses["r0"]
    fig = plot.draw_polar([plot.snapshot_at(statuses, 4.0)])
    (legend,) = fig.legends
    text = " ".join(t.get_text() for t in legend.get_texts())
    assert "θ*" in text and "λ" in text and "blocked directions" in text
