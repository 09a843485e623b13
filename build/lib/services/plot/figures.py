"""`make figures`: the README's pictures and its table of the paper's numbers beside ours.

Every picture is drawn by the project's own code from headless runs of the shipped scenarios
(the same guidance the networked agents run). `python -m services.plot.figures DIR` writes
DIR/*.png and DIR/results.md, and rewrites the block between the `results` markers in
README.md.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from services.guidance import Decision
from services.plot.command import (
    Path2D,
    PolarSnapshot,
    draw_polar,
    draw_ranges,
    draw_trajectories,
    save,
    trace_from_sim,
)
from services.sim.command import SimResult, simulate
from sim_world.scenario import Scenario, load_scenario
from sim_world.world import World, WorldEvent

SCENARIOS = Path("scenarios")
README = Path("README.md")
BEGIN, END = "<!-- results:begin -->", "<!-- results:end -->"


class DecisionLog:
    """A TickSink keeping every decision of one robot (for the polar diagrams)."""

    def __init__(self, robot: int = 0) -> None:
        self.robot = robot
        self.stamps: list[float] = []
        self.decisions: list[Decision] = []

    def on_start(self, world: World) -> None:
        pass

    def on_observe(
        self, world: World, goals: np.ndarray, decisions: Sequence[Decision] | None
    ) -> None:
        if decisions is not None:
            self.stamps.append(world.time)
            self.decisions.append(decisions[self.robot])

    def on_events(self, world: World, events: Sequence[WorldEvent]) -> None:
        pass

    def on_end(self, world: World, summary: dict[str, Any]) -> None:
        pass

    def key_moments(self) -> list[int]:
        """Indices of the moments the paper draws polar diagrams at: A (avoidance begins),
        B and C (during it), D (pursuit again)."""
        avoiding = [k for k, d in enumerate(self.decisions) if d.mode == "avoidance"]
        if not avoiding:
            return []
        a, c = avoiding[0], avoiding[-1]
        b = avoiding[len(avoiding) // 2]
        d = min(len(self.decisions) - 1, c + max(1, (c - a) // 2))
        return [a, b, c, d]

    def snapshot(self, k: int, robot_id: str) -> PolarSnapshot:
        d = self.decisions[k]
        return PolarSnapshot(robot_id, self.stamps[k], d.los, d.theta_star, d.mode, d.blocked)


def run(
    name: str, *, sink: DecisionLog | None = None, **changes: Any
) -> tuple[Scenario, SimResult]:
    scenario = load_scenario(SCENARIOS / f"{name}.yaml")
    if changes:
        data = scenario.model_dump(by_alias=True)
        data.update(changes)
        scenario = Scenario.model_validate(data)
    return scenario, simulate(scenario, sink=sink, trace_every=5)


def robot_capture(result: SimResult, robot_id: str) -> float | None:
    for robot in result.summary["robots"]:
        if robot["id"] == robot_id:
            capture: float | None = robot["capture_time"]
            return capture
    raise KeyError(robot_id)


def draw(result: SimResult, title: str, out: Path, **kw: Any) -> None:
    save(draw_trajectories(trace_from_sim(result.trace, result.world), title=title, **kw), out)


def vpgl_closed_form(r0: float, alpha_g0: float, v_r: float, v_g: float, eps: float) -> float:
    """docs/METHOD.md §2: t_f of VPGL against a straight-moving goal, with the robot ending behind
    the
    goal (alpha_Gf = 0)."""
    return (r0 * (v_r + v_g * math.cos(alpha_g0)) - eps * (v_r + v_g)) / (v_r**2 - v_g**2)


def make(out: Path) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    rows: list[str] = []
    fmt = lambda t: "-" if t is None else f"{t:.2f}"  # noqa: E731

    for name, goal_label in (("fig3-g2", "G2 (0, 0)"), ("fig3-g1", "G1 (-5, 0)")):
        scenario, result = run(name)
        draw(result, f"Figure 3: fixed goal {goal_label}, DPGL ±π/10", out / f"{name}.png")
        robot = scenario.robots[0]
        r0 = math.dist(robot.xy, scenario.goal.start)
        analytic = (r0 - scenario.capture_radius) / (robot.speed * math.cos(robot.alpha))
        for r in scenario.robots:
            rows.append(
                f"| Fig. 3, goal {goal_label}, DPGL {r.alpha:+.4f} | Prop. 4: t_f = "
                f"(r₀ − ε)/(v cos α₀) = {analytic:.2f} | {fmt(robot_capture(result, r.id))} |"
            )

    scenario, result = run("fig4")
    draw(result, "Figure 4: obstacle on the line of sight, DPGL ±π/10", out / "fig4.png")
    trace = trace_from_sim(result.trace, result.world)
    save(draw_ranges(trace, title="Figure 5: ranges to goal and obstacle"), out / "fig5.png")
    modes = {m for step in result.trace.modes for m in step}
    rows.append(
        f"| Fig. 4, obstacle on the LOS, DPGL ±π/10 | avoided with no avoidance mode | "
        f"modes used: {', '.join(sorted(modes))}; min clearance "
        f"{min(r['min_clearance'] for r in result.summary['robots']):.2f} m |"
    )

    scenario, result = run("paper-s1")
    draw(result, "Scenario 1 (figure 10): VPGL and DPGL ±π/15", out / "paper-s1.png")
    t = {r.id: robot_capture(result, r.id) for r in scenario.robots}
    rows.append(
        "| Scenario 1, from (5, 5) | −π/15 much faster than +π/15 | "
        + ", ".join(f"{k} {fmt(v)}" for k, v in t.items())
        + " |"
    )

    paper_s2 = {"vpgl": 242.0, "dpgl_minus": 288.0, "dpgl_plus": 214.0}
    for name, corner in (("paper-s2", "(−50, −50)"), ("paper-s2-ne", "(50, 50)")):
        scenario, result = run(name)
        fig = "11" if name == "paper-s2" else "12"
        draw(result, f"Scenario 2 (figure {fig}): from {corner}", out / f"{name}.png")
        for r in scenario.robots:
            paper = paper_s2.get(r.id) if name == "paper-s2" else None
            extra = ""
            if r.law == "vpgl":
                start, motion = scenario.goal.start, scenario.goal.motion
                r0 = math.dist(r.xy, start)
                lam = math.atan2(start[1] - r.xy[1], start[0] - r.xy[0])
                v_g = float(getattr(motion, "speed", 0.0))
                alpha_g = float(getattr(motion, "heading", 0.0)) - lam
                closed = vpgl_closed_form(r0, alpha_g, r.speed, v_g, scenario.capture_radius)
                extra = f"; closed form {closed:.2f}"
            rows.append(
                f"| Scenario 2 from {corner}, {r.law} {r.alpha:+.4f} | "
                f"{'-' if paper is None else f'{paper:.0f}'}{extra} | "
                f"{fmt(robot_capture(result, r.id))} |"
            )

    log = DecisionLog()
    scenario, result = run("paper-s3", sink=log)
    _, free = run("paper-s3", obstacles=[])
    reference = {
        "vpgl, no obstacles": Path2D(
            np.asarray(free.trace.times), np.asarray(free.trace.robots)[:, 0, :2]
        )
    }
    draw(
        result,
        "Scenario 3 (figure 13): VPGL, avoidance, VPGL",
        out / "paper-s3.png",
        reference=reference,
    )
    moments = log.key_moments()
    if moments:
        rid = scenario.robots[0].id
        save(
            draw_polar([log.snapshot(k, rid) for k in moments], title="Figure 14: H at A, B, C, D"),
            out / "paper-s3-polar.png",
        )
    rows.append(
        f"| Scenario 3, two obstacles | VPGL → avoidance at A → VPGL after C; captured | "
        f"avoidance {log.stamps[moments[0]]:.2f}–{log.stamps[moments[2]]:.2f} s; captured at "
        f"{fmt(result.summary['capture_time'])}, collisions "
        f"{sum(r['collisions'] for r in result.summary['robots'])} |"
        if moments
        else "| Scenario 3 | avoidance | no avoidance happened |"
    )

    log = DecisionLog()
    scenario, result = run("paper-s4", sink=log)
    draw(result, "Scenario 4 (figure 15): two obstacles, left detours", out / "paper-s4.png")
    sides = [d.detour for d in log.decisions if d.detour is not None]
    switches = [s for k, s in enumerate(sides) if k == 0 or sides[k - 1] != s]
    rows.append(
        f"| Scenario 4, two obstacles | a left detour each time; captured | detours "
        f"{', '.join(switches) or 'none'}; captured at {fmt(result.summary['capture_time'])}, "
        f"collisions {sum(r['collisions'] for r in result.summary['robots'])} |"
    )

    scenario, result = run("swarm-chase")
    draw(result, "20 robots chase an evasive goal", out / "swarm-chase.png")
    rows.append(
        f"| Swarm chase, 20 robots vs evasive goal | (beyond the paper) | captured by "
        f"{', '.join(result.summary['captured_by'])} at {fmt(result.summary['capture_time'])}, "
        f"collisions {sum(r['collisions'] for r in result.summary['robots'])} |"
    )
    return rows


def table(rows: list[str]) -> str:
    head = "| case | paper (or closed form) | ours (capture time, s) |\n|---|---|---|\n"
    return head + "\n".join(rows) + "\n"


def update_readme(text: str, readme: Path = README) -> None:
    if not readme.is_file():
        return
    body = readme.read_text()
    if BEGIN not in body or END not in body:
        return
    head, rest = body.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{BEGIN}\n{text}{END}{tail}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.plot.figures", description=__doc__)
    parser.add_argument("out", type=Path, nargs="?", default=Path("docs/img"))
    args = parser.parse_args(argv)
    text = table(make(args.out))
    (args.out / "results.md").write_text(text)
    update_readme(text)
    print(text)
    print(f"figures: wrote {args.out}/*.png and {args.out}/results.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
