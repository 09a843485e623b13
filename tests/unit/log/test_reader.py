"""LogReader: round trips in memory, unfinalized files, topic and time filters."""

from __future__ import annotations

import io
import struct

from mcap.reader import make_reader

from pursuit_msgs import codec, keys
from pursuit_msgs.models import WorldState
from services.log.profile import stamp_ns
from services.log.reader import LogReader
from services.log.writer import LogWriter
from tests.support.logs import sample_messages, timed_log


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


def test_stop_reasons_say_where_and_why() -> None:
    data, _ = timed_log(600, 0.001, 0.05)
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    first, second = summary.chunk_indexes[:2]
    in_first = first.message_end_time - first.message_start_time + 1

    def read(blob: bytes) -> tuple[int, str | None]:
        reader = LogReader(io.BytesIO(blob))
        count = sum(1 for _ in reader.messages())
        return count, reader.stop_reason

    start = second.chunk_start_offset
    count, reason = read(data[:start])
    assert count == in_first
    assert reason == f"file ends at byte {start} without a footer (not finalized)"
    count, reason = read(data[: start + 100])
    assert count == in_first
    assert reason == f"truncated record at byte {start}: the file ends 100 bytes into it"
    huge = bytearray(data)
    huge[start + 1 : start + 9] = struct.pack("<Q", 1 << 40)
    count, reason = read(bytes(huge))
    assert count == in_first
    assert reason is not None and reason.startswith(f"corrupt record at byte {start}: ")
    damaged = bytearray(data)
    damaged[start + second.chunk_length - 20] ^= 0xFF
    count, reason = read(bytes(damaged))
    assert count == in_first
    assert reason is not None and reason.startswith(f"corrupt chunk at byte {start}: ")
    # the summary cut short: every message still reads, the file is not finalized
    count, reason = read(data[:-3])
    assert count == 600
    assert reason is not None and reason.startswith("data end found but")
    info = LogReader(io.BytesIO(data[:-3])).info()
    assert not info.finalized and info.message_count == 600 and info.chunk_count > 2
    assert info.stop_reason == reason
