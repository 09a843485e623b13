"""Rows: a run that fails is a row with its error; rows survive the Parquet round trip; the
report's tables and figures come from them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import services.sweep.run_case as run_case_module
from services.sweep.cases import Case, expand
from services.sweep.report import BEGIN, END, ReportOptions, write_report
from services.sweep.results import (
    ResultWriter,
    finished_run_ids,
    latest_rows,
    prepare,
    read_rows,
)
from services.sweep.run_case import case_row, run_case
from services.sweep.sweep_file import SweepError, load_sweep
from tests.support.sweep import SMOKE


@pytest.fixture(scope="module")
def cases() -> list[Case]:
    return expand(load_sweep(SMOKE))


def test_a_failing_run_is_a_row_with_its_error(
    cases: list[Case], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("the engine broke")

    monkeypatch.setattr(run_case_module, "simulate", broken)
    row = run_case(cases[0])
    assert row is not None
    assert row["error"] == "RuntimeError: the engine broke"
    assert row["run_id"] == cases[0].run_id and row["law"] == "vpgl"
    assert row.get("captured") is None
    with ResultWriter(tmp_path) as writer:
        writer.add(row)
    (back,) = read_rows(tmp_path)
    assert back["error"] == row["error"] and back["captured"] is None


def test_rows_survive_parquet_and_make_a_report(cases: list[Case], tmp_path: Path) -> None:
    out = tmp_path / "out"
    prepare(out, "smoke", SMOKE.read_text(), resume=False)
    rows = [run_case(c) for c in cases[:8]]  # one random draw: 4 variants x 2 speed ratios
    with ResultWriter(out) as writer:
        for row in rows:
            assert row is not None and row["error"] is None
            writer.add(row)
    back = read_rows(out)
    assert [r["run_id"] for r in back] == [c.run_id for c in cases[:8]]
    for row, stored in zip(rows, back, strict=True):
        assert row is not None
        assert {k: stored[k] for k in row} == row
        summary = json.loads(stored["summary"])
        assert stored["capture_time"] == summary["capture_time"]
        assert stored["time_in_avoidance"] >= 0.0

    with pytest.raises(SweepError, match="already holds results"):
        prepare(out, "smoke", SMOKE.read_text(), resume=False)
    with pytest.raises(SweepError, match="holds the results of sweep 'smoke'"):
        prepare(out, "other", SMOKE.read_text(), resume=True)

    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{BEGIN}\nold\n{END}\n\nafter\n")
    report = tmp_path / "doc" / "report.md"
    text = write_report(ReportOptions(out, report, tmp_path / "img", readme))
    for heading in ("Per law and α₀", "sign of α₀", "By v_R / v_G", "By goal motion"):
        assert heading in text
    for name in ("| vpgl |", "| pn |", "| dpgl +π/15 |", "| dpgl −π/15 |"):
        assert name in text
    assert "](../img/sweep-capture-time.png)" in text
    assert (tmp_path / "img" / "sweep-capture-time.png").stat().st_size > 10_000
    assert (tmp_path / "img" / "sweep-capture-rate.png").stat().st_size > 10_000
    new = readme.read_text()
    assert "old" not in new and new.endswith(f"{END}\n\nafter\n")
    assert "](img/sweep-capture-time.png)" in new


def test_retry_failed_runs_again_only_the_failed_and_the_new_row_wins(
    cases: list[Case], tmp_path: Path
) -> None:
    ok, failed, retried = (case_row(c) for c in cases[:3])
    for row in (ok, retried):
        row["captured"] = True
    failed["error"] = retried_error = "RuntimeError: first try"
    first_try = {**retried, "captured": None, "error": retried_error}
    with ResultWriter(tmp_path) as writer:
        for row in (ok, failed, first_try):
            writer.add(row)
    with ResultWriter(tmp_path) as writer:  # a later `--retry-failed` run
        writer.add(retried)
    ids = [c.run_id for c in cases[:3]]
    assert len(read_rows(tmp_path)) == 4, "every row written is kept"
    latest = {r["run_id"]: r for r in latest_rows(tmp_path)}
    assert list(latest) == ids
    assert latest[ids[2]]["error"] is None and latest[ids[1]]["error"] == retried_error
    assert finished_run_ids(tmp_path) == set(ids)
    assert finished_run_ids(tmp_path, with_errors=False) == {ids[0], ids[2]}
