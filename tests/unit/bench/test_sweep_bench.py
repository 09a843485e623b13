"""`pursuit bench sweep` compares runs of equal cost: a case that ends early must stop it."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.bench.sweep import bare_runs
from services.sweep.cases import Case, expand
from services.sweep.sweep_file import load_sweep

SWEEP = """\
name: lengths
generate: {start_distance: 10, goal_speed: 1.0, max_time: 10}
set: {speed_ratio: 0.5, goal_motion: straight}
grid:
  seed: [SEEDS]
"""


def cases(tmp_path: Path, seeds: str) -> list[Case]:
    path = tmp_path / "sweep.yaml"
    path.write_text(SWEEP.replace("SEEDS", seeds))
    return expand(load_sweep(path))


def test_cases_of_equal_length_give_one_time_each(tmp_path: Path) -> None:
    assert len(bare_runs(cases(tmp_path, "1, 2"))) == 2


def test_a_case_that_ends_early_is_refused(tmp_path: Path) -> None:
    # seed 8 heads the goal straight at its robot: caught after 608 ticks of the 1000
    with pytest.raises(RuntimeError, match="unequal length"):
        bare_runs(cases(tmp_path, "1, 8"))
