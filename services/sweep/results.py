"""A sweep's results directory: one row per run in Parquet files under `runs/`.

Rows are written in parts (`runs/part-<start ns>-<pid>-<n>.parquet`), each complete before it
is renamed into place, at least every `FLUSH_SECONDS` while rows arrive and on every exit path:
a sweep stopped by Ctrl-C or SIGTERM keeps every finished run, and a killed one all but the last
few seconds. `--resume` reads the run ids of every part; where a run has several rows (retried
with `--retry-failed`) the last written counts. `sweep.json` names the sweep the directory
belongs to; a copy of the sweep file sits beside it.

Columns (units): see `SCHEMA`. Times in s, lengths in m, speeds in m/s, angles in rad.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from services.runtime.closing import ClosedOnExit
from services.runtime.output_file import writing
from services.sweep.sweep_file import SweepError

Row = dict[str, Any]

SCHEMA = pa.schema(
    [
        ("run_id", pa.string()),
        ("index", pa.int64()),  # the case's place in the sweep's order
        ("draw", pa.int64()),  # the random draw it belongs to (null: no draws)
        ("sweep", pa.string()),
        ("params", pa.string()),  # JSON: the values the case set
        ("law", pa.string()),
        ("alpha", pa.float64()),  # rad, α₀
        ("robot_speed", pa.float64()),
        ("goal_speed", pa.float64()),
        ("speed_ratio", pa.float64()),  # v_R / v_G (null: fixed goal)
        ("goal_motion", pa.string()),
        ("alpha_lead", pa.string()),  # 'lead' | 'lag' | null (cases.alpha_lead)
        ("n_robots", pa.int64()),
        ("n_obstacles", pa.int64()),
        ("start_range", pa.float64()),  # m, first robot to goal
        ("seed", pa.int64()),
        ("captured", pa.bool_()),
        ("capture_time", pa.float64()),  # s (null: not captured)
        ("captured_by", pa.string()),
        ("sim_time", pa.float64()),
        ("ticks", pa.int64()),
        ("end_reason", pa.string()),  # the world's end condition that stopped the run
        ("path_length", pa.float64()),  # m, mean over robots
        ("path_length_capturer", pa.float64()),
        ("min_clearance", pa.float64()),  # m, least over robots (null: no obstacles)
        ("collisions", pa.int64()),  # total over robots
        ("time_in_avoidance", pa.float64()),  # s, mean over robots
        ("sim_wall_time", pa.float64()),  # s, simulate() alone
        ("wall_time", pa.float64()),  # s, the whole run on its worker
        ("worker", pa.string()),  # host:pid that ran it
        ("error", pa.string()),  # null unless the run failed: "Type: message"
        ("scenario", pa.string()),  # YAML: `pursuit sim` of it re-runs the row
        ("summary", pa.string()),  # JSON: `pursuit sim`'s summary
    ]
)

FLUSH_SECONDS = 1.0
FLUSH_ROWS = 500
MANIFEST = "sweep.json"
RUNS = "runs"


def read_rows(out: Path) -> list[Row]:
    """Every row of every part under `out`, in part order (empty when there are none)."""
    parts = sorted((out / RUNS).glob("part-*.parquet")) if (out / RUNS).is_dir() else []
    rows: list[Row] = []
    for part in parts:
        rows.extend(pq.read_table(part).to_pylist())
    return rows


def latest_rows(out: Path) -> list[Row]:
    """One row per run: the last written (a run retried with `--retry-failed` has its failed
    row in an earlier part), in the order the runs first appear."""
    latest: dict[str, Row] = {}
    for row in read_rows(out):
        latest[str(row["run_id"])] = row
    return list(latest.values())


def finished_run_ids(out: Path, with_errors: bool = True) -> set[str]:
    """The run ids `out` holds a row for; without `with_errors`, only runs that succeeded."""
    return {str(r["run_id"]) for r in latest_rows(out) if with_errors or r["error"] is None}


def prepare(out: Path, name: str, sweep_text: str, resume: bool) -> None:
    """Make `out` the results directory of sweep `name`. Without `resume` it must hold no
    results yet; with it, results of the same sweep only. Raises `SweepError`."""
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            owner = json.loads(manifest.read_text())["name"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SweepError(str(manifest), "", f"not a sweep manifest ({exc})") from None
        if owner != name:
            raise SweepError(str(out), "", f"holds the results of sweep {owner!r}, not {name!r}")
        if not resume and read_rows(out):
            raise SweepError(str(out), "", "already holds results: --resume, or another --out")
    with writing(out):
        out.mkdir(parents=True, exist_ok=True)
        (out / RUNS).mkdir(exist_ok=True)
        manifest.write_text(json.dumps({"name": name}) + "\n")
        (out / f"{name}.yaml").write_text(sweep_text)


class ResultWriter(ClosedOnExit):
    """Appends rows; `add` flushes a part when `FLUSH_SECONDS` have passed since the last one or
    `FLUSH_ROWS` wait; `close` (and leaving the `with` block, on any path) writes the rest."""

    def __init__(self, out: Path) -> None:
        self.dir = out / RUNS
        self.dir.mkdir(parents=True, exist_ok=True)
        # Nanoseconds since the epoch first: parts sort in the order they were written.
        self._stem = f"part-{time.time_ns():020d}-{os.getpid()}"
        self._parts = 0
        self._rows: list[Row] = []
        self._last = time.monotonic()
        self.written = 0

    def add(self, row: Row) -> None:
        self._rows.append(row)
        if len(self._rows) >= FLUSH_ROWS or time.monotonic() - self._last >= FLUSH_SECONDS:
            self.flush()

    def tick(self) -> None:
        """Flush if rows have waited `FLUSH_SECONDS` (call it while waiting for rows)."""
        if self._rows and time.monotonic() - self._last >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        self._last = time.monotonic()
        if not self._rows:
            return
        write_part(self.dir / f"{self._stem}-{self._parts:05d}.parquet", self._rows)
        self._parts += 1
        self.written += len(self._rows)
        self._rows = []

    def close(self) -> None:
        self.flush()


def write_part(path: Path, rows: Sequence[Row]) -> None:
    """Write `rows` to `path` atomically (a temporary file renamed into place)."""
    table = pa.Table.from_pylist([{f: row.get(f) for f in SCHEMA.names} for row in rows], SCHEMA)
    tmp = path.with_suffix(".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
