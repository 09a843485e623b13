"""`pursuit plot F.mcap -o F.png`: the paper's figures from a log (or from a run in memory).

- Trajectories (figures 10-15): each robot's path, the goal's path dashed, obstacles (circles
  and polygons from the Map), start points and capture points.
- `--ranges` (figure 5): range robot-goal and robot-nearest-obstacle (to its surface) vs time.
- `--polar-at T` (figures 9, 14): the polar diagrams H1, H2 and H = H1 ∪ H2 of one robot at sim
  time T, from its AgentStatus: H2 is the escape half around λ + π; the status carries the
  blocked sectors of H (H1 merged with H2), so H1 is drawn as those sectors within the pursuit
  half (λ - π/2, λ + π/2); beams behind the robot are part of H2 there anyway.

The drawing functions take plain data (`Trace`, `PolarSnapshot`) and return a matplotlib
Figure (Agg backend, nothing shown), so the headless simulator can draw a run it has in memory.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import matplotlib

matplotlib.use("Agg")  # before pyplot is imported: files only, never a window

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from pursuit_msgs import codec, keys
from pursuit_msgs.errors import ConfigError, DecodeError, no_such_file
from pursuit_msgs.models import (
    AgentStatus,
    CircleObstacle,
    PolygonObstacle,
    WorldMap,
)
from services.runtime.output_file import check_writable, writing

Obstacle = CircleObstacle | PolygonObstacle
BIN_RAD = math.radians(0.5)
"""Resolution of the polar diagrams as drawn."""


@dataclass
class Path2D:
    """One body's positions: times (T,) sim s, xy (T, 2) m."""

    times: np.ndarray
    xy: np.ndarray


@dataclass
class Trace:
    """What the trajectory and range figures need from a run."""

    goal: Path2D
    robots: dict[str, Path2D]
    obstacles: list[Obstacle] = field(default_factory=list)
    bounds: tuple[tuple[float, float], tuple[float, float]] | None = None
    capture_radius: float = 1.0
    captures: list[tuple[str, float]] = field(default_factory=list)
    """(robot id, sim time s) of each capture"""
    laws: dict[str, tuple[str, float]] = field(default_factory=dict)
    """robot id -> (guidance law, deviation α₀ rad), when known"""


@dataclass(frozen=True)
class PolarSnapshot:
    """A robot's polar diagram at one time (angles in rad)."""

    robot_id: str
    stamp: float
    los: float
    theta_star: float
    mode: str
    blocked: tuple[tuple[float, float], ...]

    @staticmethod
    def of(status: AgentStatus) -> PolarSnapshot:
        return PolarSnapshot(
            status.robot_id,
            status.stamp,
            status.los,
            status.theta_star,
            status.mode,
            tuple(status.blocked),
        )


# ------------------------------------------------------------------------- data from a log


@dataclass
class LogRun:
    trace: Trace
    statuses: dict[str, list[AgentStatus]]


def _xy_lists() -> tuple[list[float], list[float], list[float]]:
    return [], [], []


class RunBoundaries:
    """Tells the runs of one world in a log apart: a Map of another run id, or a world state
    whose tick goes back (a log without run ids), starts the next run."""

    def __init__(self) -> None:
        self.number = 1
        """the run the messages read now belong to (from 1)"""
        self.labels: list[str] = []
        """one label per run seen: its run id, or `run N`"""
        self._run_id: str | None = None
        self._tick = -1
        self._states = 0

    def _next(self, label: str) -> None:
        self.number += 1
        self.labels.append(label)
        self._tick, self._states = -1, 0

    def on_map(self, run_id: str | None) -> None:
        if run_id is None:
            return
        if self._run_id is None:
            self._run_id = run_id
            if self.labels:
                self.labels[0] = run_id
            else:
                self.labels.append(run_id)
        elif run_id != self._run_id:
            self._run_id = run_id
            self._next(run_id)

    def on_state(self, tick: int) -> None:
        if not self.labels:
            self.labels.append("run 1")
        if tick < self._tick:
            self._next(f"run {self.number + 1}")
        self._tick = tick
        self._states += 1


def load_run(
    path: Path, world: str | None = None, statuses: bool = True, run: int | None = None
) -> LogRun:
    """Trajectories, map, captures and agent statuses of one world in a log (the first world
    with states when `world` is None), of its run number `run` (from 1). A log that holds
    several runs is refused unless `run` says which."""
    from services.log.reader import LogReader

    runs = RunBoundaries()
    wanted = run or 1
    goal: tuple[list[float], list[float], list[float]] = _xy_lists()
    robots: dict[str, tuple[list[float], list[float], list[float]]] = {}
    captures: list[tuple[str, float]] = []
    agent: dict[str, list[AgentStatus]] = {}
    world_map: WorldMap | None = None

    def mine(topic: str) -> bool:
        parts = topic.split("/")
        return len(parts) > 2 and parts[0] == keys.PREFIX and parts[1] == (world or parts[1])

    with LogReader(path) as reader:
        for message in reader.messages(mine):
            kind = keys.topic_kind(message.topic)
            name = message.topic.split("/")[1]
            if kind == "state":
                if world is None:
                    world = name
                state = json.loads(message.data)  # fast path: only poses are needed
                runs.on_state(int(state["tick"]))
                if runs.number != wanted:
                    continue
                t = float(state["stamp"])
                for body, lists in [(state["goal"], goal)] + [
                    (r, robots.setdefault(r["id"], _xy_lists())) for r in state["robots"]
                ]:
                    lists[0].append(t)
                    lists[1].append(float(body["pose"]["x"]))
                    lists[2].append(float(body["pose"]["y"]))
            elif kind == "map":
                try:
                    decoded = codec.decode(WorldMap, message.data)
                except DecodeError:
                    continue
                runs.on_map(decoded.run_id)
                if runs.number == wanted:
                    world_map = decoded
            elif runs.number != wanted:
                continue
            elif kind == "events":
                event = json.loads(message.data)
                if event.get("kind") == "captured" and event.get("robot_id"):
                    captures.append((str(event["robot_id"]), float(event["stamp"])))
            elif kind == "status" and statuses:
                try:
                    status = codec.decode(AgentStatus, message.data)
                except DecodeError:
                    continue
                agent.setdefault(status.robot_id, []).append(status)
    if run is None and len(runs.labels) > 1:
        choices = ", ".join(f"--run {i} ({label})" for i, label in enumerate(runs.labels, 1))
        raise ConfigError(
            f"{path} holds {len(runs.labels)} runs of world {world}, drawn over each other they "
            f"mean nothing: choose one with {choices}"
        )
    if run is not None and run > len(runs.labels):
        raise ConfigError(f"{path}: --run {run}, but the log holds {len(runs.labels)} run(s)")
    if not goal[0]:
        raise ConfigError(f"{path}: no world states to draw")

    def path_of(lists: tuple[list[float], list[float], list[float]]) -> Path2D:
        return Path2D(np.asarray(lists[0]), np.column_stack([lists[1], lists[2]]))

    trace = Trace(
        goal=path_of(goal),
        robots={rid: path_of(lists) for rid, lists in robots.items()},
        obstacles=list(world_map.obstacles) if world_map else [],
        bounds=world_map.bounds if world_map else None,
        capture_radius=world_map.capture_radius if world_map else 1.0,
        captures=captures,
        laws={r.id: (r.law, r.alpha) for r in world_map.robots} if world_map else {},
    )
    if not trace.laws:  # an older log: the agents' statuses say it
        trace.laws = {rid: (s[0].law, s[0].alpha) for rid, s in agent.items() if s}
    return LogRun(trace, agent)


def snapshot_at(statuses: Sequence[AgentStatus], t: float) -> PolarSnapshot:
    """The status closest in time to `t` (sim s)."""
    if not statuses:
        raise ConfigError("no AgentStatus messages for that robot")
    best = min(statuses, key=lambda s: abs(s.stamp - t))
    return PolarSnapshot.of(best)


# ------------------------------------------------------------------------------- geometry


def surface_distance(points: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """Distance (m) from each point (T, 2) to the obstacle's surface; 0 inside."""
    if isinstance(obstacle, CircleObstacle):
        centre = np.array([obstacle.x, obstacle.y])
        return np.maximum(np.linalg.norm(points - centre, axis=1) - obstacle.radius, 0.0)
    vertices = np.asarray(obstacle.points, dtype=float)
    a, b = vertices, np.roll(vertices, -1, axis=0)
    ab = b - a  # (K, 2)
    ap = points[:, None, :] - a[None, :, :]  # (T, K, 2)
    t = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    distance = np.linalg.norm(points[:, None, :] - nearest, axis=-1).min(axis=1)
    cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)  # convex polygon
    return np.where(inside, 0.0, distance)


def _bins(sectors: Iterable[tuple[float, float]]) -> np.ndarray:
    """Boolean bins around the circle (from angle 0, counter-clockwise) covered by sectors."""
    n = round(2 * math.pi / BIN_RAD)
    centres = (np.arange(n) + 0.5) * (2 * math.pi / n)
    covered = np.zeros(n, dtype=bool)
    for start, end in sectors:
        width = (end - start) % (2 * math.pi) or (2 * math.pi if end != start else 0.0)
        covered |= (centres - start) % (2 * math.pi) < width
    return covered


def polar_histograms(snapshot: PolarSnapshot) -> dict[str, np.ndarray]:
    """H1, H2 and H as boolean bins (see the module docstring)."""
    los = snapshot.los
    escape = _bins([(los + math.pi / 2, los + 3 * math.pi / 2)])
    blocked = _bins(snapshot.blocked)
    return {"H1": blocked & ~escape, "H2": escape, "H": blocked | escape}


# -------------------------------------------------------------------------------- drawing

ROBOT_STYLES = ("tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink")
"""colours of robots whose law is not known"""
LAW_COLOURS = {"vpgl": "Blues", "dpgl": "Oranges", "pn": "Greens"}
"""one colour map per guidance law; each deviation α₀ gets its own shade"""


def _legend_beside(ax: Any, handles: list[Any]) -> None:
    """The legend to the right of `ax`, outside it: it never covers the data or a panel
    below."""
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0.0,
        fontsize="small",
    )


def robot_colours(trace: Trace) -> dict[str, Any]:
    """A colour per robot: by law, a shade per distinct α₀ within the law (darker for a
    larger α₀); robots of unknown law cycle through `ROBOT_STYLES`."""
    colours: dict[str, Any] = {}
    by_law: dict[str, list[str]] = {}
    for rid in sorted(trace.robots):
        law = trace.laws.get(rid, ("", 0.0))[0]
        by_law.setdefault(law if law in LAW_COLOURS else "", []).append(rid)
    for i, rid in enumerate(by_law.pop("", [])):
        colours[rid] = ROBOT_STYLES[i % len(ROBOT_STYLES)]
    for law, ids in by_law.items():
        cmap = plt.get_cmap(LAW_COLOURS[law])
        alphas = sorted({trace.laws[rid][1] for rid in ids})
        for rid in ids:
            k = alphas.index(trace.laws[rid][1])
            colours[rid] = cmap(0.55 + 0.4 * (k / (len(alphas) - 1) if len(alphas) > 1 else 0.5))
    return colours


def _law_handles(trace: Trace, colours: dict[str, Any]) -> list[Any]:
    """Legend entries of a crowd: one per law with its robot count and α₀ range."""
    from matplotlib.lines import Line2D

    handles = []
    for law in LAW_COLOURS:
        ids = sorted(r for r in trace.robots if trace.laws.get(r, ("",))[0] == law)
        if not ids:
            continue
        alphas = [trace.laws[r][1] for r in ids]
        spread = (
            f", α₀ {min(alphas):+.2f} to {max(alphas):+.2f} rad (darker: larger)"
            if max(alphas) > min(alphas)
            else ""
        )
        middle = colours[ids[len(ids) // 2]]
        handles.append(
            Line2D([], [], color=middle, lw=2, label=f"{law.upper()} ×{len(ids)}{spread}")
        )
    unknown = [r for r in sorted(trace.robots) if trace.laws.get(r, ("",))[0] not in LAW_COLOURS]
    if unknown:
        handles.append(Line2D([], [], color="0.4", lw=2, label=f"other robots ×{len(unknown)}"))
    return handles


def default_title(trace: Trace) -> str:
    laws = [trace.laws.get(r, ("?", 0.0))[0] for r in trace.robots]
    counts = ", ".join(f"{laws.count(law)} {law.upper()}" for law in sorted(set(laws)))
    caught = "no capture"
    if trace.captures:
        caught = f"captured by {trace.captures[0][0]} at {trace.captures[0][1]:.2f} s"
    return f"{len(trace.robots)} robots ({counts}); {caught}"


def draw_trajectories(
    trace: Trace,
    *,
    title: str | None = None,
    reference: dict[str, Path2D] | None = None,
    max_robots_labelled: int = 8,
) -> Figure:
    """Paths of the robots and the goal over the obstacles; `reference` paths (e.g. the
    obstacle-free VPGL run of figure 13) are drawn dashed grey. Robots are coloured by law
    (a shade per α₀) and named at the end of their path; the legend sits beside the plot."""
    fig, ax = plt.subplots(figsize=(9, 7))
    for obstacle in trace.obstacles:
        ax.add_patch(_obstacle_patch(obstacle))
    if trace.bounds is not None:
        (x0, y0), (x1, y1) = trace.bounds
        ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.3", lw=0.8)
    for rid, path in (reference or {}).items():
        ax.plot(path.xy[:, 0], path.xy[:, 1], "--", color="0.55", lw=1.0, label=f"{rid} (ref.)")
    ax.plot(trace.goal.xy[:, 0], trace.goal.xy[:, 1], "--", color="tab:red", lw=1.5, label="goal")
    ax.plot(*trace.goal.xy[0], "o", color="tab:red", ms=5)
    many = len(trace.robots) > max_robots_labelled
    colours = robot_colours(trace)
    for rid, path in sorted(trace.robots.items()):
        color = colours[rid]
        label = None if many else rid
        ax.plot(
            path.xy[:, 0], path.xy[:, 1], "-", color=color, lw=0.9 if many else 1.5, label=label
        )
        ax.plot(*path.xy[0], "s", color=color, ms=3 if many else 5)
        ax.annotate(
            rid,
            tuple(path.xy[-1]),
            xytext=(3, 3),
            textcoords="offset points",
            fontsize=6 if many else 8,
            color=color,
        )
    for rid, t in trace.captures:
        point = _position_at(trace.robots.get(rid), t)
        if point is not None:
            ax.plot(
                *point,
                "*",
                color="k",
                ms=12,
                label="capture" if rid == trace.captures[0][0] else None,
            )
            ax.add_patch(Circle(tuple(point), trace.capture_radius, fill=False, ls=":", color="k"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    ax.set_title(title or default_title(trace), fontsize="medium")
    handles, _labels = ax.get_legend_handles_labels()
    if many:
        handles += _law_handles(trace, colours)
    _legend_beside(ax, handles)
    return fig


def _obstacle_patch(obstacle: Obstacle) -> Circle | Polygon:
    style = {"facecolor": "0.75", "edgecolor": "0.35", "lw": 1.0}
    if isinstance(obstacle, CircleObstacle):
        return Circle((obstacle.x, obstacle.y), obstacle.radius, **style)
    return Polygon(np.asarray(obstacle.points), closed=True, **style)


def _position_at(path: Path2D | None, t: float) -> np.ndarray | None:
    if path is None or len(path.times) == 0:
        return None
    return path.xy[int(np.argmin(np.abs(path.times - t)))]


def draw_ranges(trace: Trace, *, title: str | None = None) -> Figure:
    """Figure 5: range to the goal and to the nearest obstacle surface, per robot."""
    with_obstacles = bool(trace.obstacles)
    fig, axes = plt.subplots(
        2 if with_obstacles else 1, 1, figsize=(8, 6), sharex=True, squeeze=False
    )
    goal_ax = axes[0][0]
    colours = robot_colours(trace)
    many = len(trace.robots) > 8
    for rid, path in sorted(trace.robots.items()):
        color = colours[rid]
        goal_xy = np.column_stack(
            [np.interp(path.times, trace.goal.times, trace.goal.xy[:, k]) for k in (0, 1)]
        )
        goal_ax.plot(path.times, np.linalg.norm(path.xy - goal_xy, axis=1), color=color, label=rid)
        if with_obstacles:
            nearest = np.min([surface_distance(path.xy, o) for o in trace.obstacles], axis=0)
            axes[1][0].plot(path.times, nearest, color=color, label=rid)
    goal_ax.axhline(trace.capture_radius, color="k", ls=":", lw=0.8, label="capture radius")
    goal_ax.set_ylabel("range to goal r (m)")
    handles, _labels = goal_ax.get_legend_handles_labels()
    if many:  # one entry per law, not one per robot: a legend that fits beside the panel
        handles = [h for h in handles if h.get_label() == "capture radius"]
        handles += _law_handles(trace, colours)
    _legend_beside(goal_ax, handles)
    goal_ax.grid(True, alpha=0.3)
    if with_obstacles:
        axes[1][0].set_ylabel("to nearest obstacle (m)")
        axes[1][0].grid(True, alpha=0.3)
    axes[-1][0].set_xlabel("t (s)")
    goal_ax.set_title(title or f"Ranges of {len(trace.robots)} robots", fontsize="medium")
    return fig


def draw_polar(snapshots: Sequence[PolarSnapshot], *, title: str | None = None) -> Figure:
    """Figures 9 and 14: one row per snapshot, columns H1, H2, H; blocked directions filled,
    the LOS λ dashed, θ* an arrow."""
    if not snapshots:
        raise ConfigError("no polar snapshot to draw")
    rows = len(snapshots)
    fig, axes = plt.subplots(
        rows, 3, subplot_kw={"projection": "polar"}, figsize=(9, 3.2 * rows), squeeze=False
    )
    n = round(2 * math.pi / BIN_RAD)
    centres = (np.arange(n) + 0.5) * (2 * math.pi / n)
    for row, snapshot in zip(axes, snapshots, strict=True):
        for ax, (name, covered) in zip(row, polar_histograms(snapshot).items(), strict=True):
            ax.bar(
                centres[covered], 1.0, width=2 * math.pi / n, color="0.45", edgecolor="0.45", lw=0.3
            )
            ax.plot([snapshot.los, snapshot.los], [0, 1.05], "--", color="tab:red", lw=1.0)
            ax.annotate(
                "",
                xy=(snapshot.theta_star, 1.0),
                xytext=(0, 0),
                arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5},
            )
            ax.set_ylim(0, 1.1)
            ax.set_yticks([])
            ax.set_title(f"{name}  t = {snapshot.stamp:.2f} s  ({snapshot.mode})", fontsize="small")
    if title:
        fig.suptitle(title)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig.legend(
        handles=[
            Patch(color="0.45", label="blocked directions (sectors of H1, H2, H)"),
            Line2D([], [], ls="--", color="tab:red", label="λ: line of sight to the goal"),
            Line2D([], [], color="tab:blue", lw=1.5, marker=">", label="θ*: desired heading"),
        ],
        loc="lower center",
        ncol=3,
        fontsize="small",
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


# --------------------------------------------------------------- runs of the headless sim


class _SimTrace(Protocol):
    times: list[float]
    robots: list[np.ndarray]
    goal: list[np.ndarray]


def trace_from_sim(sim_trace: _SimTrace, world: Any) -> Trace:
    """A `Trace` from the headless simulator's trace (poses (T, N, 3) and goal (T, 3)) and
    the world the run left (robot ids, obstacles, bounds, capture radius and times)."""
    times = np.asarray(sim_trace.times, dtype=float)
    robots_xy = np.asarray(sim_trace.robots, dtype=float)
    goal_xy = np.asarray(sim_trace.goal, dtype=float)[:, :2]
    obstacles: list[Obstacle] = []
    for record in world.obstacles:
        if record.points is not None:
            obstacles.append(
                PolygonObstacle(
                    id=record.id,
                    points=list(record.points),
                    x=record.x,
                    y=record.y,
                    radius=record.radius,
                )
            )
        else:
            obstacles.append(
                CircleObstacle(id=record.id, x=record.x, y=record.y, radius=record.radius)
            )
    return Trace(
        goal=Path2D(times, goal_xy),
        robots={rid: Path2D(times, robots_xy[:, k, :2]) for k, rid in enumerate(world.robot_ids)},
        obstacles=obstacles,
        bounds=world.bounds,
        capture_radius=float(world.capture_radius),
        captures=[(rid, float(world.capture_times[rid])) for rid in world.captured_by],
        laws={spec.id: (spec.law, float(spec.alpha)) for spec in world.specs},
    )


def draw_trace(sim_trace: _SimTrace, world: Any, title: str, out: Path) -> None:
    """Trajectories of a headless run, saved as an image at `out`."""
    fig = draw_trajectories(trace_from_sim(sim_trace, world), title=title)
    save(fig, out)


def save(fig: Figure, out: Path) -> None:
    """Write `fig` to `out` (its folder created); raises `ConfigError` if `out` cannot be
    written."""
    try:
        with writing(out):
            out.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(out, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)


POLAR_TIME_SLACK = 0.005
"""Sim s a `--polar-at` time may lie outside the log's span: half the 0.01 s the span is
written with, so every time the refusal's message names is accepted."""


def check_polar_times(times: Sequence[float], trace: Trace, source: object) -> None:
    """Refuse (`ConfigError`) a polar-diagram time (sim s) outside the span of the log's world
    states: the nearest status would be drawn, one of a time that was not asked for."""
    start, end = float(trace.goal.times[0]), float(trace.goal.times[-1])
    for t in times:
        if not start - POLAR_TIME_SLACK <= t <= end + POLAR_TIME_SLACK:
            raise ConfigError(
                f"{source}: --polar-at {t:g}: the log spans sim time {start:.2f} to {end:.2f} s"
            )


def _sibling(out: Path, tag: str) -> Path:
    return out.with_name(f"{out.stem}-{tag}{out.suffix or '.png'}")


# ------------------------------------------------------------------------------ command


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="MCAP log")
    parser.add_argument("-o", "--out", type=Path, required=True, metavar="F.png")
    parser.add_argument("--world", default=None, help="world to draw (default: the first)")
    parser.add_argument("--ranges", action="store_true", help="also F-ranges.png (figure 5)")
    parser.add_argument(
        "--polar-at",
        type=float,
        action="append",
        metavar="T",
        help="also F-polar.png: polar diagrams at sim time T (repeatable)",
    )
    parser.add_argument("--robot", default=None, help="robot of the polar diagrams")
    parser.add_argument(
        "--run",
        type=int,
        default=None,
        metavar="N",
        help="draw run N (from 1) of a log that holds several runs of the world",
    )
    parser.add_argument("--title", default=None)


def run(args: argparse.Namespace) -> int:
    from services.log.errors import LogError

    if not args.file.is_file():
        raise no_such_file(args.file)
    check_writable(  # before reading the log, which can take long
        args.out,
        _sibling(args.out, "ranges") if args.ranges else None,
        _sibling(args.out, "polar") if args.polar_at else None,
    )
    try:
        if args.run is not None and args.run < 1:
            raise ConfigError(f"--run counts from 1, not {args.run}")
        log = load_run(args.file, args.world, statuses=bool(args.polar_at), run=args.run)
    except LogError as exc:
        raise ConfigError(str(exc)) from None
    if args.polar_at:
        check_polar_times(args.polar_at, log.trace, args.file)
    written = [args.out]
    save(draw_trajectories(log.trace, title=args.title), args.out)
    if args.ranges:
        written.append(_sibling(args.out, "ranges"))
        save(draw_ranges(log.trace, title=args.title), written[-1])
    if args.polar_at:
        robot = args.robot or next(iter(sorted(log.statuses)), None)
        if robot is None:
            raise ConfigError(f"{args.file}: no AgentStatus messages for the polar diagrams")
        snapshots = [snapshot_at(log.statuses.get(robot, []), t) for t in args.polar_at]
        written.append(_sibling(args.out, "polar"))
        save(draw_polar(snapshots, title=f"Polar diagrams of {robot}"), written[-1])
    print(f"pursuit plot: wrote {', '.join(map(str, written))}", file=sys.stderr)
    return 0
