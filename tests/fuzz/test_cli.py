"""Broken scenario files and bad command lines: each gives exit status 2 and exactly one clear
line on stderr, never a traceback, for `pursuit sim` and `pursuit world`.

The files are mutations of the shipped valid scenarios (hypothesis): a value of the wrong type,
a required field removed, NaN or an infinity, an unknown key, broken YAML, binary junk. A
mutation that happens to stay valid is discarded (the loader is the oracle); one that makes the
loader raise anything but its own error fails the test. Most cases run `services.cli.main` in
this process (cheap); a sample of each kind runs as a real `pursuit` process.
"""

from __future__ import annotations

import contextlib
import io
import math
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pursuit_msgs.errors import ConfigError
from services.cli import main
from services.runtime.children import pursuit_argv
from services.runtime.zenoh_config import free_tcp_port
from sim_world.scenario import load_scenario
from tests.support.processes import REPO

SOURCES = sorted(
    p
    for p in [*(REPO / "scenarios").glob("*.yaml"), *(REPO / "tests" / "data").glob("*.yaml")]
    if "1000" not in p.name  # big swarms add nothing here
)
Path_ = tuple[str | int, ...]


def leaves(node: Any, path: Path_ = ()) -> list[Path_]:
    """Paths of every value in a parsed YAML document (containers included, root excluded)."""
    out: list[Path_] = [path] if path else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += leaves(value, (*path, i))
    return out


def replaced(data: Any, path: Path_, value: Any, *, delete: bool = False) -> Any:
    copy = yaml.safe_load(yaml.safe_dump(data))
    node = copy
    for step in path[:-1]:
        node = node[step]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return copy


def numeric(data: Any, path: Path_) -> bool:
    node = data
    for step in path:
        node = node[step]
    return isinstance(node, int | float) and not isinstance(node, bool)


@st.composite
def broken_scenario(draw: st.DrawFn) -> tuple[str, bytes]:
    """(kind of damage, file content)."""
    source = draw(st.sampled_from(SOURCES))
    text = source.read_text()
    data = yaml.safe_load(text)
    kind = draw(
        st.sampled_from(
            ["wrong_type", "missing", "non_finite", "unknown_key", "bad_yaml", "binary", "empty"]
        )
    )
    paths = leaves(data)
    if kind == "wrong_type":
        path = draw(st.sampled_from(paths))
        value = draw(st.sampled_from([{"bogus": [1]}, "fast", [[1, 2], "x"], None, True]))
        return kind, yaml.safe_dump(replaced(data, path, value)).encode()
    if kind == "missing":
        path = draw(st.sampled_from([p for p in paths if isinstance(p[-1], str)]))
        return kind, yaml.safe_dump(replaced(data, path, None, delete=True)).encode()
    if kind == "non_finite":
        path = draw(st.sampled_from([p for p in paths if numeric(data, p)]))
        number = draw(st.sampled_from([math.nan, math.inf, -math.inf, 1e999]))
        return kind, yaml.safe_dump(replaced(data, path, number)).encode()
    if kind == "unknown_key":
        dicts = [p for p in [(), *paths] if isinstance(_at(data, p), dict)]
        path = draw(st.sampled_from(dicts))
        key = draw(st.sampled_from(["bogus", "speeed", "robot", "Name", "capture-radius"]))
        mutated = replaced(data, (*path, key), 1) if path else {**data, key: 1}
        return kind, yaml.safe_dump(mutated).encode()
    if kind == "bad_yaml":
        at = draw(st.integers(0, len(text)))
        cut = draw(st.sampled_from([": [", "\t- x", "{", "]: :", "- - :\n  x", "&a *b", "'"]))
        return kind, (text[:at] + cut + text[at:]).encode()
    if kind == "binary":
        junk = draw(st.binary(min_size=1, max_size=200))
        prefix = b"\xff\xfe" if draw(st.booleans()) else text.encode() + b"\x00"
        return kind, prefix + junk
    return kind, draw(st.sampled_from([b"", b"---\n", b"[]\n", b"42\n", b"null\n"]))


def _at(data: Any, path: Path_) -> Any:
    node = data
    for step in path:
        node = node[step]
    return node


def scenario_error(path: Path) -> bool:
    """True if the loader rejects the file with its own error; False if it is valid. Any
    other exception propagates: it is a bug the test must report."""
    try:
        load_scenario(path)
    except ConfigError:
        return True
    return False


def run_main(argv: list[str]) -> tuple[int, str]:
    """`pursuit ARGV` in this process: (exit status, stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse
            status = int(exc.code or 0)
    return status, err.getvalue()


def assert_one_line(status: int, stderr: str, prefix: str) -> None:
    lines = stderr.strip().splitlines()
    assert status == 2, (status, stderr)
    assert len(lines) == 1 and lines[0].startswith(prefix), stderr
    assert "Traceback" not in stderr


def world_argv(path: Path) -> list[str]:
    # Were a file valid after all, this world would stay on a free loopback port, briefly.
    port = free_tcp_port()
    return ["world", str(path), "--listen", f"tcp/127.0.0.1:{port}", "--wait-agents", "0",
            "--duration", "0.01", "--quiet"]  # fmt: skip


def test_the_sources_are_valid() -> None:
    assert len(SOURCES) >= 8
    for source in SOURCES:
        load_scenario(source)


@settings(
    max_examples=300,
    database=None,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)
@given(broken_scenario())
def test_a_broken_scenario_gives_one_line_and_status_2(
    tmp_path: Path, case: tuple[str, bytes]
) -> None:
    kind, content = case
    path = tmp_path / f"broken-{kind}.yaml"
    path.write_bytes(content)
    assume(scenario_error(path))
    for argv, prefix in (
        (["sim", str(path)], "pursuit sim: "),
        (world_argv(path), "pursuit world: "),
    ):
        status, stderr = run_main(argv)
        assert_one_line(status, stderr, prefix)
        assert str(path) in stderr, stderr


SAMPLES: list[tuple[str, str]] = [
    ("wrong type", "name: x\ngoal: {start: [0, 0], motion: {kind: straight, speed: fast}}\n"),
    ("missing", "name: x\nrobots: [{id: r0, start: [1, 1], speed: 1}]\n"),
    ("non-finite", "name: x\ngoal: {start: [0, .inf]}\nrobots: [{id: r0, start: [1, 1]}]\n"),
    ("1e999", "name: x\ndt: 1e999\ngoal: {start: [0, 0]}\nrobots: [{id: r0, start: [1, 1]}]\n"),
    ("unknown key", "name: x\ngoal: {start: [0, 0]}\nrobots: []\nspeeed: 3\n"),
    ("bad YAML", "name: x\ngoal: {start: [0, 0]\n  robots: [\n"),
    ("binary", "\x00\x01\x02 junk \x7f"),
]


@pytest.mark.e2e
@pytest.mark.parametrize("command", ["sim", "world"])
def test_real_processes_exit_2_with_one_line(tmp_path: Path, command: str) -> None:
    for i, (kind, text) in enumerate(SAMPLES):
        path = tmp_path / f"s{i}.yaml"
        path.write_text(text)
        argv = [command, str(path)] if command == "sim" else world_argv(path)
        proc = subprocess.run(
            pursuit_argv(*argv), capture_output=True, text=True, cwd=REPO, timeout=60
        )
        assert proc.stdout == "", (kind, proc.stdout)
        assert_one_line(proc.returncode, proc.stderr, f"pursuit {command}: ")


BAD_ARGS: list[list[str]] = [
    ["nosuch"],
    ["sim"],
    ["sim", "scenarios/paper-s1.yaml", "--bogus"],
    ["sim", "scenarios/paper-s1.yaml", "--guidance", "magic"],
    ["world", "scenarios/paper-s1.yaml", "--mode", "fast"],
    ["world", "scenarios/paper-s1.yaml", "--rate", "abc"],
    ["world", "scenarios/paper-s1.yaml", "--rate", "-1"],
    ["world", "scenarios/paper-s1.yaml", "--rate", "nan"],
    ["world", "scenarios/paper-s1.yaml", "--time-scale", "inf"],
    ["world", "scenarios/paper-s1.yaml", "--command-timeout", "0"],
    ["world", "scenarios/paper-s1.yaml", "--wait-agents", "-3"],
    ["world", "scenarios/paper-s1.yaml", "--world", "a/b"],
    ["world", "scenarios/paper-s1.yaml", "--expect", "re*corder"],
    ["world", "scenarios/paper-s1.yaml", "--zenoh-config", "/nonexistent.json5"],
    ["world", "scenarios/paper-s1.yaml", "--zenoh-mode", "broker"],
    ["agent"],
    ["agent", "--robot", "r0/../x"],
    ["agent", "--robot", "r0", "--law", "warp"],
    ["agent", "--robot", "r0", "--alpha", "x"],
    ["agents"],
    ["agents", "--robots", "r0,r0"],
    ["agents", "--robots", ","],
    ["agents", "--all", "--robots", "r0"],
    ["up", "scenarios/paper-s1.yaml", "--agents-per-process", "0"],
    ["up", "scenarios/paper-s1.yaml", "--port", "70000"],
    ["up", "scenarios/paper-s1.yaml", "--port", "x"],
    ["record"],
    ["record", "--out", "x.mcap", "--chunk-age", "0"],
    ["record", "--out", "x.mcap", "--keys", "a//b"],
    ["record", "--out", "x.mcap", "--split-size", "-1"],
    ["router", "--zenoh-mode", "nope"],
    ["replay", "/nonexistent.mcap"],
    ["log", "info", "/nonexistent.mcap"],
    ["plot", "/nonexistent.mcap", "-o", "x.png"],
]


@pytest.mark.parametrize("argv", BAD_ARGS, ids=" ".join)
def test_bad_arguments_exit_2_with_one_line(argv: list[str]) -> None:
    status, stderr = run_main(argv)
    assert_one_line(status, stderr, "pursuit")
