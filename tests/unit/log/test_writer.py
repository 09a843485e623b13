"""LogWriter: chunks closed by age and by size, files any MCAP reader reads, bad calls refused."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from pursuit_msgs import keys
from pursuit_msgs.models import VelocityCommand
from services.log.errors import LogError, NotALog
from services.log.reader import LogReader
from services.log.writer import LogWriter, SplitLogWriter
from tests.support.logs import FakeClock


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


def test_write_many_writes_what_write_writes_one_by_one() -> None:
    # Several chunks, closed for size and for age, and a topic first seen inside a batch.
    def log(batched: bool) -> bytes:
        clock = FakeClock()
        buf = io.BytesIO()
        with LogWriter(buf, chunk_size=3000, max_chunk_age_s=0.05, clock=clock) as writer:
            for tick in range(200):
                clock.now = tick * 0.01
                batch = [(f"t{k % (3 + tick // 50)}", b"y" * (tick + k)) for k in range(5)]
                if batched:
                    writer.write_many(batch, tick, tick + 1)
                else:
                    for topic, payload in batch:
                        writer.write(topic, payload, tick, tick + 1)
            assert writer.chunk_count > 10 and writer.message_count == 1000
            assert writer.channel_counts["t0"] > writer.channel_counts["t4"] > 0
        return buf.getvalue()

    assert log(batched=True) == log(batched=False)
    with LogWriter(io.BytesIO()) as writer, pytest.raises(LogError, match="2\\*\\*64"):
        writer.write_many([("a", b"{}")], -1, 0)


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


def test_a_split_writer_counts_each_parts_bytes_once(tmp_path: Path) -> None:
    writer = SplitLogWriter(tmp_path / "rec.mcap", split_bytes=2_000)
    for i in range(40):
        writer.write("a", b'{"n":%d,"pad":"%s"}' % (i, b"x" * 200), i + 1, i + 1)
    writer.finish()
    on_disk = sum(p.stat().st_size for p in writer.paths)
    assert len(writer.paths) > 1
    assert writer.bytes_written == on_disk
