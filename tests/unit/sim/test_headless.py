"""`pursuit sim`: the command line, the summary contract, determinism, the log it writes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from jsonschema.validators import validator_for
from mcap.reader import make_reader

from pursuit_msgs import codec
from services.cli import main
from services.log.reader import LogReader
from services.sim.command import simulate
from services.sim.log_sink import SimLogSink
from sim_world.scenario import Scenario, load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
DATA = Path(__file__).resolve().parents[3] / "tests" / "data"

HEAD = "name: x\ngoal: {start: [0, 0]}\n"
SUMMARY_KEYS = {
    "scenario",
    "captured",
    "capture_time",
    "captured_by",
    "sim_time",
    "ticks",
    "wall_time",
    "robots",
}
ROBOT_KEYS = {
    "id",
    "law",
    "alpha",
    "capture_time",
    "path_length",
    "start_range",
    "min_clearance",
    "collisions",
    "final_range",
}


def test_summary_json_has_the_spec_fields(tmp_path: Path) -> None:
    out = tmp_path / "s.json"
    plot = tmp_path / "s.png"
    assert (
        main(
            [
                "sim",
                str(SCENARIOS / "paper-s1.yaml"),
                "--summary",
                str(out),
                "--plot",
                str(plot),
                "--quiet",
            ]
        )
        == 0
    )
    summary = json.loads(out.read_text())
    assert set(summary) >= SUMMARY_KEYS
    assert summary["captured"] is True
    assert summary["ticks"] == round(summary["sim_time"] / 0.01)
    for robot in summary["robots"]:
        assert set(robot) == ROBOT_KEYS
        assert robot["capture_time"] is not None
        assert robot["min_clearance"] is None  # no obstacles in scenario 1
        assert robot["final_range"] <= 1.0
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_paper_scenario_2_vpgl_matches_the_paper() -> None:
    scenario = load_scenario(SCENARIOS / "paper-s2.yaml")
    times = {r["id"]: r["capture_time"] for r in simulate(scenario).summary["robots"]}
    assert times["vpgl"] == pytest.approx(242.0, abs=0.1)
    # The ordering the paper reports: +pi/15 leads the goal from (-50, -50).
    assert times["dpgl_plus"] < times["vpgl"] < times["dpgl_minus"]


def test_runs_are_deterministic_for_a_seed() -> None:
    scenario = load_scenario(SCENARIOS / "swarm-20.yaml")
    a = simulate(scenario, seed=3).summary
    b = simulate(scenario, seed=3).summary
    for key in ("capture_time", "captured_by", "ticks"):
        assert a[key] == b[key]
    assert [r["path_length"] for r in a["robots"]] == [r["path_length"] for r in b["robots"]]


def test_swarm_robots_never_collide() -> None:
    summary = simulate(load_scenario(SCENARIOS / "swarm-20.yaml")).summary
    assert summary["captured"]
    assert sum(r["collisions"] for r in summary["robots"]) == 0


def test_out_writes_the_recorder_channels(tmp_path: Path) -> None:
    log = tmp_path / "s1.mcap"
    assert main(["sim", str(SCENARIOS / "paper-s1.yaml"), "--out", str(log), "--quiet"]) == 0
    with LogReader(log) as reader:
        info = reader.info()
    counts = {topic: c.count for topic, c in info.channels.items()}
    ticks = counts["pursuit/default/state"]
    assert ticks > 100
    assert counts["pursuit/default/map"] == 1
    for rid in ("vpgl", "dpgl_minus", "dpgl_plus"):
        for kind in ("obs", "cmd", "status"):
            assert counts[f"pursuit/default/robot/{rid}/{kind}"] == ticks
    assert counts["pursuit/default/events"] >= 3  # a capture per robot, then the end


def test_out_writes_the_same_file_for_the_same_run(tmp_path: Path) -> None:
    # Long enough for several chunks: their boundaries follow sim time, not the wall clock.
    args = ["sim", str(SCENARIOS / "paper-s1.yaml"), "--quiet", "--out"]
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    assert main([*args, str(a)]) == 0
    assert main([*args, str(b)]) == 0
    with LogReader(a) as reader:
        assert reader.info().chunk_count > 1
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (
            HEAD + "robots: [{id: r0, start: [1, 1], speed: 1, law: dpgl, alpha: 2}]\n",
            "robots.0.alpha",
        ),
        (
            HEAD + "robots: [{id: r0, start: [1, 1], speed: 1, law: warp}]\n",
            "robots.0.law",
        ),
        ("name: x\ngoal: {start: [0, 0]}\n", "robots"),
        (
            "name: x\ngoal: {start: [0, .nan]}\nrobots: [{id: r0, start: [1, 1], speed: 1}]\n",
            "goal.start",
        ),
        ("name: [unclosed\n", "line"),
    ],
)
def test_a_broken_scenario_exits_2_with_one_line(tmp_path: Path, text: str, field: str) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "services.cli", "sim", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(path) in lines[0] and field in lines[0]


def test_a_missing_scenario_exits_2(tmp_path: Path) -> None:
    assert main(["sim", str(tmp_path / "nope.yaml"), "--quiet"]) == 2


@pytest.mark.parametrize("flag", ["--out", "--summary", "--plot"])
def test_an_output_that_cannot_be_written_exits_2_before_the_run(
    tmp_path: Path,
    flag: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    def no_run(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the run started")

    monkeypatch.setattr("services.sim.command.simulate", no_run)
    (tmp_path / "afile").touch()
    out = tmp_path / "afile" / "x"
    argv = ["sim", str(SCENARIOS / "paper-s1.yaml"), "--quiet", flag, str(out)]
    assert main(argv) == 2
    assert capsys.readouterr().err == f"pursuit sim: {out}: cannot write: Not a directory\n"


def test_a_run_that_fails_leaves_a_finished_log_of_its_ticks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = 0

    def fails_at_tick_50() -> bool:
        nonlocal calls
        calls += 1
        if calls > 50:
            raise RuntimeError("a fault in the run")
        return False

    def failing(*args: Any, **kwargs: Any) -> Any:
        return simulate(*args, **{**kwargs, "should_stop": fails_at_tick_50})

    monkeypatch.setattr("services.sim.command.simulate", failing)
    out = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError, match="a fault in the run"):
        main(["sim", str(SCENARIOS / "paper-s1.yaml"), "--quiet", "--out", str(out)])
    info = LogReader(out).info()
    assert info.finalized, info.stop_reason
    assert info.channels["pursuit/default/state"].count == 50


class ModeLog:
    """A TickSink keeping robot 0's mode and detour side at every tick."""

    def __init__(self) -> None:
        self.modes: list[str] = []
        self.detours: list[str | None] = []

    def on_start(self, world: object) -> None:
        pass

    def on_observe(self, world: object, goals: object, decisions: object) -> None:
        assert isinstance(decisions, list)
        self.modes.append(decisions[0].mode)
        self.detours.append(decisions[0].detour)

    def on_events(self, world: object, events: object) -> None:
        pass

    def on_end(self, world: object, summary: object) -> None:
        pass

    def avoidance_spells(self) -> list[tuple[int, int]]:
        spells, start = [], None
        for k, mode in enumerate([*self.modes, "pursuit"]):
            if mode == "avoidance" and start is None:
                start = k
            elif mode != "avoidance" and start is not None:
                spells.append((start, k))
                start = None
        return spells


def test_scenario_3_pursuit_avoidance_pursuit_without_collision() -> None:
    log = ModeLog()
    summary = simulate(load_scenario(SCENARIOS / "paper-s3.yaml"), sink=log).summary
    assert summary["captured"] and summary["robots"][0]["collisions"] == 0
    assert summary["robots"][0]["min_clearance"] > 0.2  # the safety margin holds
    spells = log.avoidance_spells()
    assert spells, "the obstacles must trigger avoidance (point A)"
    assert log.modes[0] == "pursuit" and log.modes[-1] == "pursuit"


def test_scenario_4_left_detour_each_time() -> None:
    log = ModeLog()
    summary = simulate(load_scenario(SCENARIOS / "paper-s4.yaml"), sink=log).summary
    assert summary["captured"] and summary["robots"][0]["collisions"] == 0
    spells = log.avoidance_spells()
    assert len(spells) == 2
    for start, end in spells:
        assert set(log.detours[start:end]) == {"left"}  # one side, no chattering


def test_figure_4_dpgl_clears_the_obstacle_in_pursuit_mode() -> None:
    log = ModeLog()
    summary = simulate(load_scenario(SCENARIOS / "fig4.yaml"), sink=log).summary
    assert summary["captured"] and all(r["collisions"] == 0 for r in summary["robots"])
    assert set(log.modes) <= {"pursuit", "captured"}


def test_a_swarm_log_holds_valid_messages_of_its_channels_schemas(tmp_path: Path) -> None:
    # Every payload the headless log builds straight from numbers (observations joined from
    # per-body pieces, commands, statuses, states, scene updates) against its channel's JSON
    # Schema, as Foxglove reads it, and against its wire model.
    data = load_scenario(DATA / "convert-swarm.yaml").model_dump(by_alias=True)
    data["end"]["max_time"] = 1.5
    scenario = Scenario.model_validate(data)
    path = tmp_path / "swarm.mcap"
    sink = SimLogSink(path, scenario)
    simulate(scenario, sink=sink)
    validators: dict[int, Any] = {}
    kinds: dict[str, int] = {}
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None, channel.topic
            if schema.id not in validators:
                body = json.loads(schema.data)
                validators[schema.id] = validator_for(body)(body)
            payload = json.loads(message.data)
            validators[schema.id].validate(payload)
            model = codec.model_for_key(channel.topic)
            if model is not None:
                codec.decode(model, message.data)
            kind = channel.topic.rsplit("/", 1)[-1]
            kinds[kind] = kinds.get(kind, 0) + 1
    ticks = kinds["state"]
    assert ticks == 30
    assert kinds["obs"] == kinds["cmd"] == kinds["status"] == 12 * ticks
    assert kinds["scene"] == 15 and kinds["map"] == 1
