"""The recorder killed with SIGKILL in the middle of `pursuit up --record`: the run goes on and
ends as it would have (lockstep: the capture time of `pursuit sim`), `pursuit up` exits 0, and
the unfinished log still gives back everything up to its last closed chunk."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from pursuit_msgs import keys
from services.log.reader import LogReader
from services.log.recovery import recover
from services.runtime.children import Children, pursuit_argv
from tests.support.processes import REPO, processes_matching, wait_until

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"


@pytest.mark.e2e
@pytest.mark.timeout(120)
def test_run_stays_correct_when_the_recorder_dies(tmp_path: Path) -> None:
    sim = tmp_path / "sim.json"
    subprocess.run(
        pursuit_argv("sim", str(SCENARIO), "--summary", str(sim)), check=True, cwd=REPO,
        capture_output=True,
    )  # fmt: skip
    mcap, summary = tmp_path / "run.mcap", tmp_path / "up.json"
    argv = pursuit_argv(
        "up", str(SCENARIO), "--port", "0", "--record", str(mcap), "--summary", str(summary),
        "--quiet",
    )  # fmt: skip
    log = (tmp_path / "up.log").open("wb")
    with Children(grace=5.0) as children:
        up = children.start("up", argv, stdout=log, stderr=log, cwd=REPO, stop_signal=signal.SIGINT)
        marker = f"record --out {mcap}"
        assert wait_until(lambda: bool(processes_matching(marker)), 30)
        assert wait_until(lambda: mcap.exists() and mcap.stat().st_size > 20_000, 30)
        for pid in processes_matching(marker):
            os.kill(pid, signal.SIGKILL)
        killed = time.monotonic()
        assert up.popen.wait(timeout=90) == 0, (tmp_path / "up.log").read_text()
    log.close()
    text = (tmp_path / "up.log").read_text()
    assert "recorder" in text and "ended by a signal" in text, text
    expected = json.loads(sim.read_text())
    result = json.loads(summary.read_text())
    assert result["captured"] and result["capture_time"] == expected["capture_time"]
    assert result["network"]["agents_lost"].get("recorder") == 1
    assert time.monotonic() - killed < 60
    fixed = tmp_path / "fixed.mcap"
    report = recover(mcap, fixed)
    assert report.kept_messages > 0
    states = list(LogReader(fixed).messages({keys.state_key()}))
    assert states and states[0].json()["tick"] <= 1
