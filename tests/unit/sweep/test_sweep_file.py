"""Sweep files: a broken one stops `pursuit sweep run` with exit 2 and one line naming the field;
a good one expands into the cases it describes, the same ones every time."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from services.cli import main
from services.sweep.cases import alpha_lead, expand
from services.sweep.sweep_file import SweepError, load_sweep
from sim_world.scenario import Scenario, load_scenario, scenario_from_yaml
from tests.support.sweep import SMOKE

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"

GOOD = """\
name: t
generate: {start_distance: 5, max_time: 20}
list: [{law: vpgl}, {law: dpgl, alpha: 0.2}]
grid: {speed_ratio: [1.5, 2.0], goal_motion: [straight, circle]}
draws: {count: 3, seed: 4, params: {seed: {integers: [0, 100]}}}
"""

BROKEN = [
    (
        "name: t\ngenerate: {}\ngrid: {speeed_ratio: [1.5]}\n",
        "grid.speeed_ratio: unknown parameter",
    ),
    ("name: t\ngenerate: {}\ngrid: {speed_ratio: [1.5, -1]}\n", "grid.speed_ratio.1:"),
    ("generate: {}\n", "name: Field required"),
    ("name: t\n", "scenario: give exactly one of scenario: and generate:"),
    ("name: t\ngenerate: {arena: -3}\n", "generate.arena:"),
    ("name: t\ngenerate: {}\nlist: [{law: vpgl, alpha: 0.3}]\n", "robots.0.alpha:"),
    (
        "name: t\ngenerate: {}\nset: {law: dpgl, alpha: 2.0}\n",
        "robots.0.alpha: |alpha| must be < pi/2",
    ),
    ("name: t\ngenerate: {}\ngrid: {law: [vpgl]}\nlist: [{law: pn}]\n", "list.0.law: also varied"),
    ("name: t\nscenario: nowhere.yaml\n", "scenario: "),
    ("name: t\nscenario: x.yaml\nset: {robots: 3}\n", "set.robots: robots needs generate:"),
    ("name: t\ngenerate: {}\nset: {speed_ratio: 0.5, time_limit_factor: 2}\n", "time_limit_factor"),
    (
        "name: t\ngenerate: {}\ndraws: {count: 2, params: {goal_motion: {choice: [spiral]}}}\n",
        "draws.params.goal_motion",
    ),
    ("name: t\ngenerate: {\n", "line "),
    (
        "name: t\ngenerate: {}\nlist: [{law: vpgl}, {law: vpgl}]\n",
        "case 1: the same case as case 0",
    ),
]


@pytest.mark.parametrize(("text", "expected"), BROKEN)
def test_a_broken_sweep_file_exits_2_with_one_line_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, expected: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    (tmp_path / "x.yaml").write_text((SCENARIOS / "paper-s1.yaml").read_text())
    status = main(["sweep", "run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"pursuit sweep: {path}: ")
    assert expected in err
    assert not (tmp_path / "out").exists(), "nothing runs or is written"


def test_cases_are_every_draw_grid_and_list_combination_and_stable(tmp_path: Path) -> None:
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    cases = expand(load_sweep(path))
    assert len(cases) == 3 * 2 * 2 * 2
    assert len({c.run_id for c in cases}) == len(cases)
    assert [c.run_id for c in expand(load_sweep(path))] == [c.run_id for c in cases]
    assert {c.draw for c in cases} == {0, 1, 2}
    for case in cases:
        scenario = scenario_from_yaml(case.scenario_yaml)
        assert scenario.seed == case.params["seed"]
        assert scenario.robots[0].law == case.params["law"]
        assert scenario.robots[0].speed == pytest.approx(case.params["speed_ratio"])
        assert scenario.goal.motion.kind == case.params["goal_motion"]
        assert math.hypot(*scenario.robots[0].xy) == pytest.approx(5.0)
        assert scenario_from_yaml(case.scenario_yaml) == scenario, "the YAML reads back exactly"
    # A draw's values are shared by every variant of it (paired comparisons).
    assert len({c.params["seed"] for c in cases if c.draw == 0}) == 1


def test_changing_one_value_changes_only_the_cases_that_use_it(tmp_path: Path) -> None:
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    before = {c.run_id for c in expand(load_sweep(path))}
    path.write_text(GOOD.replace("[1.5, 2.0]", "[1.5, 3.0]"))
    after = {c.run_id for c in expand(load_sweep(path))}
    assert len(before & after) == len(before) // 2


def test_the_smoke_sweep_is_small() -> None:
    assert len(expand(load_sweep(SMOKE))) <= 20


def _robot_alone(scenario: Scenario, robot_id: str) -> Scenario:
    doc = scenario.model_dump(mode="json", by_alias=True, exclude_none=True)
    doc["robots"] = [r for r in doc["robots"] if r["id"] == robot_id]
    return Scenario.model_validate(doc)


def test_alpha_leads_the_goal_as_in_the_papers_scenarios_1_and_2() -> None:
    s1 = load_scenario(SCENARIOS / "paper-s1.yaml")
    s2 = load_scenario(SCENARIOS / "paper-s2.yaml")
    # The faster deviation in the paper: -pi/15 from (5, 5), +pi/15 from (-50, -50).
    assert alpha_lead(_robot_alone(s1, "dpgl_minus")) == "lead"
    assert alpha_lead(_robot_alone(s1, "dpgl_plus")) == "lag"
    assert alpha_lead(_robot_alone(s2, "dpgl_plus")) == "lead"
    assert alpha_lead(_robot_alone(s2, "dpgl_minus")) == "lag"
    assert alpha_lead(_robot_alone(s2, "vpgl")) is None


def test_sweep_error_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: t\ngenerate: {}\nset: {noise_std: -1}\n")
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    assert "\n" not in str(err.value)
    assert "set.noise_std" in str(err.value)


def test_an_unusable_cluster_address_exits_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "run", str(SMOKE), "--out", str(tmp_path / "o"), "--cluster", "nonsense"]
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("pursuit sweep: cannot reach the Dask scheduler at nonsense: ")
