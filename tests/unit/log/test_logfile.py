"""MCAP I/O: round trips in memory, unfinalized and truncated files, recovery."""

from __future__ import annotations

import io
import json
import random
from pathlib import Path

import pytest
from mcap.reader import make_reader
from pydantic import BaseModel

from pursuit_msgs import codec, keys
from pursuit_msgs.models import (
    AgentStatus,
    BodyState,
    CircleObstacle,
    Event,
    Map,
    Observation,
    Pose2D,
    VelocityCommand,
    WorldState,
)
from services.log.errors import LogError, NotALog
from services.log.profile import schema_for_topic, stamp_ns
from services.log.reader import LogReader
from services.log.recovery import recover
from services.log.writer import LogWriter


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def body(ident: str, x: float = 0.0, y: float = 0.0) -> BodyState:
    return BodyState(id=ident, pose=Pose2D(x=x, y=y, theta=0.0))


def sample_messages() -> list[tuple[str, BaseModel]]:
    goal = body("goal", 1.0, 2.0)
    robot = body("r0", -3.0, 4.0)
    return [
        (keys.map_key(), Map(obstacles=[CircleObstacle(id="o0", x=1, y=1, radius=2)])),
        (keys.state_key(), WorldState(tick=1, stamp=0.01, goal=goal, robots=[robot])),
        (keys.obs_key("default", "r0"), Observation(tick=1, stamp=0.01, robot=robot, goal=goal)),
        (
            keys.cmd_key("default", "r0"),
            VelocityCommand(robot_id="r0", tick=1, stamp=0.01, v=1.25, w=0.1),
        ),
        (
            keys.status_key("default", "r0"),
            AgentStatus(
                robot_id="r0",
                tick=1,
                stamp=0.01,
                mode="pursuit",
                law="vpgl",
                range=5.0,
                los=0.3,
                los_rate=0.0,
            ),
        ),
        (keys.events_key(), Event(tick=2, stamp=0.02, kind="captured", robot_id="r0")),
    ]


def test_round_trip_models_schemas_metadata() -> None:
    buf = io.BytesIO()
    messages = sample_messages()
    with LogWriter(buf, metadata={"scenario": "paper-s2", "seed": "7"}) as writer:
        for i, (topic, message) in enumerate(messages):
            writer.write_model(topic, message, log_time_ns=1_000 + i)
        writer.write("elsewhere/raw", b'{"x": 1}', 2_000, 2_000)
        writer.add_metadata("extra", {"k": "v"})
    reader = LogReader(io.BytesIO(buf.getvalue()))
    decoded = list(reader.decoded())
    assert reader.stop_reason is None
    assert [d[1] for d in decoded[:-1]] == [m for _, m in messages]
    assert decoded[-1] == ("elsewhere/raw", {"x": 1}, 2_000, 2_000)
    # publish time = stamp in ns; a Map has no stamp: its log time
    assert decoded[0][3] == 1_000
    assert decoded[1][3] == stamp_ns(0.01) == 10_000_000
    info = reader.info()
    assert info.finalized and info.message_count == len(messages) + 1
    assert info.start_ns == 1_000 and info.end_ns == 2_000
    assert info.metadata_named("pursuit") == {"scenario": "paper-s2", "seed": "7"}
    assert info.metadata_named("extra") == {"k": "v"}
    assert info.channels["elsewhere/raw"].schema_encoding == ""
    state = info.channels[keys.state_key()]
    assert state.schema_name == "pursuit_msgs.WorldState"
    assert state.message_encoding == "json" and state.schema_encoding == "jsonschema"
    assert reader.schemas()[keys.state_key()] == codec.json_schema(WorldState)
    # the summary and a full scan agree
    scanned = reader.info(scan=True)
    assert scanned.finalized and scanned.stop_reason is None
    assert {t: c.count for t, c in scanned.channels.items()} == {
        t: c.count for t, c in info.channels.items()
    }
    assert scanned.metadata == info.metadata


def test_readable_by_the_mcap_library_and_schemas_shared() -> None:
    buf = io.BytesIO()
    with LogWriter(buf) as writer:
        for robot in ("r0", "r1", "r2"):
            command = VelocityCommand(robot_id=robot, tick=0, stamp=0.0, v=1.0, w=0.0)
            writer.write_model(keys.cmd_key("default", robot), command, 5)
    buf.seek(0)
    mcap_reader = make_reader(buf)
    summary = mcap_reader.get_summary()
    assert summary is not None
    assert len(summary.channels) == 3 and len(summary.schemas) == 1
    seen = [
        (c.topic, s.name if s else "", json.loads(m.data)["robot_id"])
        for s, c, m in mcap_reader.iter_messages()
    ]
    assert [t for t, _, _ in seen] == [keys.cmd_key("default", r) for r in ("r0", "r1", "r2")]
    assert {n for _, n, _ in seen} == {"pursuit_msgs.VelocityCommand"}


def test_schema_for_topic() -> None:
    assert schema_for_topic(keys.scene_key()) is None
    assert schema_for_topic("some/other") is None
    schema = schema_for_topic(keys.status_key("w1", "r9"))
    assert schema is not None and json.loads(schema.data)["title"] == "AgentStatus"


def test_unfinalized_file_reads_sequentially() -> None:
    buf = io.BytesIO()
    writer = LogWriter(buf, metadata={"a": "b"})
    for i in range(100):
        writer.write(keys.state_key(), b'{"i": %d}' % i, i, i)
    writer.flush()
    writer.write(keys.state_key(), b'{"i": 100}', 100, 100)  # still in the open chunk
    reader = LogReader(io.BytesIO(buf.getvalue()))
    got = [m.json()["i"] for m in reader.messages()]
    assert got == list(range(100))
    assert reader.stop_reason is not None and "not finalized" in reader.stop_reason
    info = reader.info()
    assert not info.finalized and info.message_count == 100
    assert info.metadata_named("pursuit") == {"a": "b"}
    writer.finish()


def test_topic_and_time_filters() -> None:
    buf = io.BytesIO()
    with LogWriter(buf) as writer:
        for i in range(10):
            writer.write("a", b"{}", i, i)
            writer.write("b", b"{}", i, i)
    reader = LogReader(io.BytesIO(buf.getvalue()))
    assert [m.topic for m in reader.messages({"b"})] == ["b"] * 10
    assert len(list(reader.messages(lambda t: t == "a", start_ns=3, end_ns=6))) == 3


def test_chunks_close_by_age_on_write_and_on_flush_due() -> None:
    clock = FakeClock()
    buf = io.BytesIO()
    writer = LogWriter(buf, max_chunk_age_s=1.0, clock=clock)
    writer.write("a", b"{}", 1, 1)
    clock.now = 0.5
    writer.write("a", b"{}", 2, 2)
    assert writer.chunk_count == 0 and not writer.flush_due()
    clock.now = 1.0
    assert writer.flush_due() and writer.chunk_count == 1
    assert len(list(LogReader(io.BytesIO(buf.getvalue())).messages())) == 2
    writer.write("a", b"{}", 3, 3)
    clock.now = 2.2
    writer.write("a", b"{}", 4, 4)  # this write finds the chunk too old: closes it
    assert writer.chunk_count == 2
    assert len(list(LogReader(io.BytesIO(buf.getvalue())).messages())) == 4
    assert not writer.flush_due()  # nothing open
    writer.finish()


def test_chunks_close_by_size() -> None:
    buf = io.BytesIO()
    with LogWriter(buf, chunk_size=1000) as writer:
        for i in range(100):
            writer.write("a", b"x" * 100, i, i)
    assert writer.chunk_count >= 10
    assert LogReader(io.BytesIO(buf.getvalue())).info().chunk_count == writer.chunk_count


def test_errors() -> None:
    with pytest.raises(NotALog):
        list(LogReader(io.BytesIO(b"not an mcap file at all")).messages())
    writer = LogWriter(io.BytesIO())
    with pytest.raises(LogError):
        writer.write("a", b"{}", -1, 0)
    writer.finish()
    with pytest.raises(LogError):
        writer.write("a", b"{}", 1, 1)
    with pytest.raises(LogError):
        LogWriter(io.BytesIO(), chunk_size=0)


def test_paths(tmp_path: Path) -> None:
    path = tmp_path / "log.mcap"
    with LogWriter(path, fsync=True) as writer:
        writer.write("a", b"{}", 1, 1)
    with LogReader(path) as reader:
        assert reader.info().message_count == 1
    with pytest.raises(LogError, match="cannot open"):
        LogReader(tmp_path / "missing.mcap")


def _timed_log(n: int, dt_s: float, max_age_s: float) -> tuple[bytes, list[tuple[float, int]]]:
    """n messages at one per dt_s of fake wall time; returns the finished file and, per message,
    (time written, file length right after)."""
    clock = FakeClock()
    buf = io.BytesIO()
    trail: list[tuple[float, int]] = []
    with LogWriter(buf, max_chunk_age_s=max_age_s, clock=clock) as writer:
        for i in range(n):
            clock.now = i * dt_s
            payload = json.dumps({"i": i, "pad": "p" * (i % 50)}).encode()
            writer.write(keys.state_key(), payload, i, i)
            trail.append((clock.now, len(buf.getbuffer())))
    return buf.getvalue(), trail


def test_killed_writer_loses_at_most_the_chunk_age() -> None:
    max_age, dt, n = 0.25, 0.001, 3000
    data, trail = _timed_log(n, dt, max_age)
    rng = random.Random(1)
    for _ in range(40):
        k = rng.randrange(n)
        kill_time, length = trail[k]
        report = recover(io.BytesIO(data[:length]), out := io.BytesIO())
        kept = [m.log_time_ns for m in LogReader(io.BytesIO(out.getvalue())).messages()]
        assert kept == list(range(len(kept))), "a prefix of the messages, in order"
        assert report.kept_messages == len(kept)
        older = [i for i in range(n) if i * dt < kill_time - max_age - dt]
        assert len(kept) >= len(older), (kill_time, len(kept), len(older))


def test_recover_keeps_every_complete_chunk_at_any_cut() -> None:
    data, _ = _timed_log(2000, 0.001, 0.05)
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 20
    rng = random.Random(2)
    cuts = [rng.randrange(8, len(data)) for _ in range(60)] + [len(data) - 1, 9]
    for cut in cuts:
        out = io.BytesIO()
        report = recover(io.BytesIO(data[:cut]), out)
        expected = sorted(
            i
            for c in summary.chunk_indexes
            if c.chunk_start_offset + c.chunk_length <= cut
            for i in range(c.message_start_time, c.message_end_time + 1)
        )
        kept = [m.log_time_ns for m in LogReader(io.BytesIO(out.getvalue())).messages()]
        assert kept == expected, cut
        assert report.kept_chunks == sum(
            1 for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= cut
        )
        assert report.reason != "complete" and not report.source_finalized
        recovered = LogReader(io.BytesIO(out.getvalue())).info()
        assert recovered.finalized
        assert recovered.metadata_named("pursuit.recover")["kept_messages"] == str(len(kept))


def test_recover_complete_and_corrupt_files() -> None:
    data, _ = _timed_log(500, 0.001, 0.05)
    report = recover(io.BytesIO(data), io.BytesIO())
    assert report.reason == "complete" and report.lost_messages == 0
    assert report.kept_messages == 500 and report.lost_bytes == 0 and report.source_finalized
    # damage one byte in the middle of the third chunk's compressed data
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    third = summary.chunk_indexes[2]
    damaged = bytearray(data)
    damaged[third.chunk_start_offset + third.chunk_length - 20] ^= 0xFF
    out = io.BytesIO()
    report = recover(io.BytesIO(bytes(damaged)), out)
    assert "corrupt chunk" in report.reason
    first_two = third.message_start_time
    assert report.kept_messages == first_two
    assert report.lost_messages == 500 - first_two and report.lost_bytes > 0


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
