"""`pursuit log info | recover | verify`, and verify against a headless run."""

from __future__ import annotations

from pathlib import Path

import pytest

from pursuit_msgs import keys
from pursuit_msgs.models import WorldState
from services.log.writer import LogWriter
from tests.support.logs import body, sample_messages


def test_log_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli import main

    path = tmp_path / "a.mcap"
    with LogWriter(path, metadata={"role": "recorder"}) as writer:
        for topic, message in sample_messages():
            writer.write_model(topic, message, 1_000_000_000)
        writer.add_metadata("pursuit.recorder.end", {"dropped": "0"})
    assert main(["log", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "finalized" in out and "pursuit_msgs.AgentStatus (jsonschema)" in out
    assert "drops      0" in out
    assert main(["log", "verify", str(path)]) == 0
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-40])
    assert main(["log", "verify", str(cut)]) == 1
    assert "not finalized" in capsys.readouterr().out
    assert main(["log", "recover", str(cut), "-o", str(tmp_path / "fixed.mcap")]) == 0
    assert "kept 6 messages" in capsys.readouterr().out
    assert main(["log", "verify", str(tmp_path / "fixed.mcap")]) == 0
    assert main(["log", "info", str(tmp_path / "missing.mcap")]) == 2


SCENARIO = """
name: verify-check
dt: 0.05
capture_radius: 1.0
end: {on: first_capture, max_time: 20}
goal:
  start: [0, 0]
  motion: {kind: straight, speed: 1.0, heading: 1.5707963}
robots:
  - {id: r0, start: [5, 5], speed: 1.25, law: vpgl}
"""


def test_verify_against_a_headless_run(tmp_path: Path) -> None:
    headless = pytest.importorskip("services.sim.command")
    scenario_module = pytest.importorskip("sim_world.scenario")
    from services.log.command import compare_with_headless

    scenario_path = tmp_path / "s.yaml"
    scenario_path.write_text(SCENARIO)
    scenario = scenario_module.load_scenario(scenario_path)
    result = headless.simulate(scenario, trace_every=1)

    def write(path: Path, nudge: float) -> None:
        with LogWriter(path) as writer:
            for k, (t, robots, goal) in enumerate(
                zip(result.trace.times, result.trace.robots, result.trace.goal, strict=True)
            ):
                x = float(robots[0][0]) + (nudge if k == 10 else 0.0)
                state = WorldState(
                    tick=round(t / scenario.dt),
                    stamp=t,
                    goal=body("goal", float(goal[0]), float(goal[1])),
                    robots=[body("r0", x, float(robots[0][1]))],
                )
                writer.write_model(keys.state_key(), state, k)

    write(tmp_path / "same.mcap", 0.0)
    assert (
        compare_with_headless(
            tmp_path / "same.mcap", scenario_path, seed=None, world=None, tol=1e-9
        )
        == []
    )
    write(tmp_path / "off.mcap", 0.5)
    (problem,) = compare_with_headless(
        tmp_path / "off.mcap", scenario_path, seed=None, world=None, tol=1e-6
    )
    assert "r0 at tick 10 is 0.5 m" in problem
