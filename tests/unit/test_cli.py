"""The command line's edges, in process: --version, suggestions for a mistyped command,
option or scenario field, an interrupt while starting, a closed pipe, one wording for a
missing file, no Python reprs at the end of a run."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import pytest

from services import cli
from services.runtime.report import run_report
from tests.support.processes import REPO

SCENARIO = REPO / "tests" / "data" / "e2e-small.yaml"


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"pursuit {cli.package_version()}"


def test_a_mistyped_command_gets_a_suggestion(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["smi", str(SCENARIO)])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == (
        "pursuit: no command smi; did you mean sim? (see pursuit --help)\n"
    )
    with pytest.raises(SystemExit):
        cli.main(["zzzz"])
    assert "the commands: sim, world, agent" in capsys.readouterr().err


def test_a_mistyped_option_is_named_under_its_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["sim", str(SCENARIO), "--sumary", "x.json"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == (
        "pursuit sim: unrecognized arguments: --sumary x.json; did you mean --summary? "
        "(see pursuit sim --help)\n"
    )
    with pytest.raises(SystemExit):
        cli.main(["sim", str(SCENARIO), "--zzzz"])
    assert capsys.readouterr().err == (
        "pursuit sim: unrecognized arguments: --zzzz (see pursuit sim --help)\n"
    )
    # a required option mistyped: argparse misses the required one first
    with pytest.raises(SystemExit) as exit_:
        cli.main(["agent", "--robt", "r0"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == (
        "pursuit agent: the following arguments are required: --robot; --robt: did you mean "
        "--robot? (see pursuit agent --help)\n"
    )
    # an option's start is the option (argparse's abbreviations): no hint for it
    for argv in (
        ["agent", "--rob", "r0", "--status-period", "abc"],
        ["agent", "--rob", "r0", "--status-perio"],
        ["agent", "--rob", "r0", "--zzzz"],
    ):
        with pytest.raises(SystemExit):
            cli.main(argv)
        assert "did you mean" not in capsys.readouterr().err, argv


def test_an_interrupt_while_starting_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(argv: Any) -> Any:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["sim", str(SCENARIO)]) == 130
    assert capsys.readouterr().err == "pursuit: interrupted\n"


def test_a_mistyped_scenario_field_gets_a_suggestion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = SCENARIO.read_text().replace("capture_radius:", "capture_radus:")
    bad = tmp_path / "typo.yaml"
    bad.write_text(text)
    assert cli.main(["sim", str(bad), "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"pursuit sim: {bad}: capture_radus: unknown field; did you mean capture_radius?\n"
    )
    nested = SCENARIO.read_text().replace("speed: 0.5", "sped: 0.5")
    bad.write_text(nested)
    assert cli.main(["sim", str(bad), "--quiet"]) == 2
    assert (
        "goal.motion.straight.sped: unknown field; did you mean speed?" in capsys.readouterr().err
    )


class ClosedPipe(io.StringIO):
    def write(self, text: str) -> int:
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_pipe_ends_a_command_quietly(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("sys.stdout", ClosedPipe())
    assert cli.main(["sim", str(SCENARIO)]) == cli.EXIT_PIPE
    assert capsys.readouterr().err == ""  # no traceback, no message


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "{missing}"],
        ["world", "{missing}"],
        ["plot", "{missing}", "-o", "x.png"],
        ["log", "info", "{missing}"],
        ["replay", "{missing}"],
        ["up", "{missing}", "--port", "0"],
        ["sweep", "run", "{missing}", "--out", "{missing}-out"],
        # before any router is looked for (none listens at port 9 of loopback)
        ["agent", "--robot", "r0", "--scenario", "{missing}", "--connect", "tcp/127.0.0.1:9"],
        ["agents", "--robots", "r0", "--scenario", "{missing}", "--connect", "tcp/127.0.0.1:9"],
    ],
)
def test_a_missing_file_has_one_wording(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nothing-here"
    assert cli.main([a.format(missing=missing) for a in argv]) == 2
    assert capsys.readouterr().err == f"pursuit {argv[0]}: {missing}: no such file\n"


def summary() -> dict[str, Any]:
    robot = {
        "id": "r0", "law": "vpgl", "alpha": 0.0, "capture_time": None, "path_length": 73.2,
        "start_range": 40.0, "min_clearance": None, "collisions": 0, "final_range": 3.5,
    }  # fmt: skip
    return {
        "scenario": "s", "captured": False, "capture_time": None, "captured_by": [],
        "sim_time": 12.0, "ticks": 1200, "wall_time": 1.5, "robots": [robot],
        "end": "max_time: 12 s reached (t = 12.00 s)",
        "network": {
            "commands_accepted": 10, "commands_rejected": {"stale": 78},
            "agents_lost": {}, "agents_refused": [],
            "loop_latency_ms": {"p50": None, "p99": None},
        },
    }  # fmt: skip


def test_the_end_of_a_run_has_no_python_reprs() -> None:
    text = "\n".join(run_report(summary()))
    for repr_mark in ("{", "}", "[", "]", "None", "'"):
        assert repr_mark not in text, text
    assert "rejected stale 78" in text and "p50 -" in text
    assert "agents lost none;" in text
    lost = summary()
    many = {f"r{k}": 1 for k in range(9)}
    lost["network"].update(agents_lost={"agent": 9, "agents": 1}, agents_lost_by_robot=many)
    assert "agents lost agent 9, agents 1 (robots r0, r1, r2, r3, r4, r5 and 3 more);" in (
        "\n".join(run_report(lost))
    )
    assert "not captured; 1200 ticks, 12.00 s simulated in 1.50 s wall" in text


def test_sim_and_world_end_a_run_in_the_same_words(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sim", str(SCENARIO)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("e2e-small: first_capture: ") and out[0].endswith(" s)")
    assert out[1].startswith("  captured by ") and " ticks, " in out[1]
    # the table tells the robots apart: each one's range at the start
    header, *rows = out[2:6]
    assert "r_start" in header and "path" not in header
    assert [row.split()[4] for row in rows] == ["18.03", "18.03", "20.00"]


def test_an_agents_deviation_is_checked_before_it_looks_for_a_world(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # No router listens on this port: the check must come first, or this would wait.
    argv = ["agent", "--robot", "v0", "--law", "dpgl", "--alpha", "5", "--connect"]
    assert cli.main([*argv, "tcp/127.0.0.1:9"]) == 2
    assert "alpha=5.0 rad is outside (-pi/2, pi/2)" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["record", "--out", "{bad}/x.mcap"],
        ["world", str(SCENARIO), "--summary", "{bad}/s.json"],
        ["up", str(SCENARIO), "--record", "{bad}/x.mcap"],
        ["up", str(SCENARIO), "--summary", "{bad}/s.json"],
        ["agents", "--all", "--summary", "{bad}/s.json"],
        ["sweep", "run", str(REPO / "sweeps" / "smoke.yaml"), "--out", "{bad}/x"],
    ],
)
def test_an_output_that_cannot_be_written_is_said_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    bad = tmp_path / "a-file"
    bad.write_text("")
    args = [a.format(bad=bad) for a in argv]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pursuit {argv[0]}: {bad}/") and "cannot write: Not a directory" in err
    assert err.count("\n") == 1, err


def test_a_bad_endpoint_is_one_readable_line(capsys: pytest.CaptureFixture[str]) -> None:
    """zenoh's own message, without the Rust source locations and wrapping it carries."""
    assert cli.main(["world", str(SCENARIO), "--listen", "bogus"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ".rs:" not in err and "Json5Err" not in err, err
    assert "Endpoints must be of the form <protocol>/<address>" in err and "bogus" in err
