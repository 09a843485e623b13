"""McapWriter: the bytes of mcap's own Writer for the same calls; indexes (chunk, message,
metadata) and CRCs that mcap's readers and @mcap/core (the library Foxglove reads logs with)
find right."""

from __future__ import annotations

import io
import json
import struct
import zlib
from pathlib import Path
from typing import Any

import pytest
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, Footer, MessageIndex
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from pursuit_msgs import keys
from services.log.errors import LogError
from services.log.mcap_writer import FIRST_CHUNK_BYTES, ZSTD_LEVEL, McapWriter
from services.log.writer import LogWriter
from services.sim.command import simulate
from services.sim.log_sink import SimLogSink
from sim_world.scenario import Scenario, load_scenario
from tests.support.js_clients import require_mcap_reader, run_js
from tests.support.logs import FakeClock, sample_messages

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
UNBOUNDED = 2**64 - 1

TOPICS = ("a", "b", "pursuit/default/state", "ü/非", "")
_time = st.integers(0, 2**64 - 1)
_message = st.tuples(st.sampled_from(TOPICS), st.binary(max_size=300))
_operation = st.one_of(
    st.tuples(st.just("messages"), st.lists(_message, min_size=1, max_size=6), _time, _time),
    st.tuples(st.just("close"), st.none(), st.none(), st.none()),
    st.tuples(
        st.just("metadata"),
        st.dictionaries(st.text(max_size=5), st.text(max_size=8), max_size=3),
        st.none(),
        st.none(),
    ),
)


def _both(operations: list[Any]) -> tuple[bytes, bytes]:
    """The same calls to mcap's Writer (as LogWriter used to configure it, with the data
    section's CRC on) and to McapWriter at mcap's zstd level: (mcap's bytes, ours)."""
    theirs, ours = io.BytesIO(), io.BytesIO()
    mcap = Writer(
        theirs,
        chunk_size=UNBOUNDED,
        compression=CompressionType.ZSTD,
        index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA,
        enable_data_crcs=True,
    )
    mcap.start(profile="", library="pursuit")
    writer = McapWriter(ours, zstd_level=ZSTD_LEVEL)
    schema = mcap.register_schema(name="s", encoding="jsonschema", data=b'{"type":"object"}')
    assert writer.add_schema("s", "jsonschema", b'{"type":"object"}') == schema
    channels: dict[str, int] = {}

    def new_channel(topic: str) -> int:
        metadata = {"k": topic} if topic.startswith("a") else {}
        schema_id = schema if topic.startswith("pursuit") else 0
        channel = mcap.register_channel(topic, "json", schema_id, metadata)
        assert writer.add_channel(topic, "json", schema_id, metadata) == channel
        channels[topic] = channel
        return channel

    sequence = 0
    for kind, arg, log_ns, publish_ns in operations:
        if kind == "messages":
            for topic, _ in arg:
                if topic not in channels:
                    new_channel(topic)
            for topic, data in arg:
                mcap.add_message(channels[topic], log_ns, data, publish_ns, sequence)
                sequence += 1
            writer.add_messages(arg, log_ns, publish_ns, channels, new_channel, UNBOUNDED)
        elif kind == "close":
            mcap.flush()
            writer.close_chunk()
        else:
            mcap.add_metadata("m", arg)
            writer.add_metadata("m", arg)
    mcap.finish()
    writer.finish()
    return theirs.getvalue(), ours.getvalue()


@settings(max_examples=60, deadline=None)
@given(st.lists(_operation, max_size=25))
def test_the_bytes_of_mcaps_own_writer_for_the_same_calls(operations: list[Any]) -> None:
    # Times in any order, empty chunks, metadata between chunks, unicode and empty topics.
    theirs, ours = _both(operations)
    assert ours == theirs


def test_the_same_bytes_with_messages_larger_than_the_chunk_buffer() -> None:
    # The open chunk's buffer starts small, doubles, and is kept from one chunk to the next:
    # a small chunk after a big one holds only its own records.
    big, bigger = bytes(range(256)) * 300, b"x" * (3 * FIRST_CHUNK_BYTES + 5)
    operations = [
        ("messages", [("a", big), ("b", bigger), ("a", b"{}")], 10, 11),
        ("close", None, 0, 0),
        ("messages", [("b", b"[1]")], 20, 21),
        ("close", None, 0, 0),
        ("messages", [("pursuit/x", bigger + big), ("a", b"")], 30, 31),
    ]
    theirs, ours = _both(operations)
    assert ours == theirs


def _log(chunk_size: int = 4000) -> bytes:
    """A LogWriter log of several chunks: sample models on their channels, a schemaless topic,
    several messages per time, metadata."""
    buf = io.BytesIO()
    clock = FakeClock()
    with LogWriter(buf, metadata={"scenario": "x"}, chunk_size=chunk_size, clock=clock) as log:
        samples = sample_messages()
        for tick in range(120):
            clock.now = tick * 0.05
            batch = [
                (topic, json.dumps({"t": tick, "k": i}).encode())
                for i in range(3)
                for topic in ("plain", "other")
            ]
            topic, model = samples[tick % len(samples)]
            log.write_model(topic, model, tick * 1_000_000, tick)
            log.write_many(batch, tick * 1_000_000, tick * 1000)
        log.add_metadata("end", {"ticks": "120"})
    return buf.getvalue()


def test_message_indexes_and_chunk_indexes_point_at_each_chunks_messages() -> None:
    data = _log()
    records = list(StreamReader(io.BytesIO(data), emit_chunks=True, validate_crcs=True).records)
    chunks: list[tuple[Chunk, list[MessageIndex]]] = []
    for record in records:
        if isinstance(record, Chunk):
            chunks.append((record, []))
        elif isinstance(record, MessageIndex):
            chunks[-1][1].append(record)
    assert len(chunks) > 5
    for chunk, indexes in chunks:
        raw = chunk.data if not chunk.compression else _unzstd(chunk)
        assert zlib.crc32(raw) == chunk.uncompressed_crc
        expected: dict[int, list[tuple[int, int]]] = {}
        at = 0
        while at < len(raw):
            opcode, length = struct.unpack_from("<BQ", raw, at)
            if opcode == 0x05:
                channel, _, log_time = struct.unpack_from("<HIQ", raw, at + 9)
                expected.setdefault(channel, []).append((log_time, at))
            at += 9 + length
        assert {i.channel_id: i.records for i in indexes} == expected
        assert [i.channel_id for i in indexes] == list(expected)  # first-message order
        times = [t for entries in expected.values() for t, _ in entries]
        assert (chunk.message_start_time, chunk.message_end_time) == (min(times), max(times))
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == len(chunks)
    for index in summary.chunk_indexes:
        assert isinstance(index, ChunkIndex)
        head = data[index.chunk_start_offset : index.chunk_start_offset + 9]
        assert struct.unpack("<BQ", head) == (0x06, index.chunk_length - 9)
        for channel, offset in index.message_index_offsets.items():
            assert data[offset] == 0x07
            assert struct.unpack_from("<H", data, offset + 9) == (channel,)
        first = min(index.message_index_offsets.values())
        assert first == index.chunk_start_offset + index.chunk_length
    footer = next(r for r in records if isinstance(r, Footer))
    tail = len(data) - 8 - 4  # the footer's CRC, then the magic
    assert zlib.crc32(data[footer.summary_start : tail]) == footer.summary_crc


def _unzstd(chunk: Chunk) -> bytes:
    return zstandard.ZstdDecompressor().decompress(
        chunk.data, max_output_size=chunk.uncompressed_size
    )


def test_mcap_reads_by_time_and_topic_through_the_summary() -> None:
    data = _log()
    everything = [
        (c.topic, m.log_time, m.sequence, m.data)
        for _, c, m in make_reader(io.BytesIO(data), validate_crcs=True).iter_messages()
    ]
    assert [s for _, _, s, _ in everything] == list(range(len(everything)))
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    lo, hi = 30 * 1_000_000, 70 * 1_000_000
    picked = [
        (c.topic, m.log_time, m.sequence, m.data)
        for _, c, m in reader.iter_messages(topics=["other"], starting_at=lo, ending_at=hi)
    ]
    assert picked == [m for m in everything if m[0] == "other" and lo <= m[1] <= hi]
    assert len(picked) == 41 * 3
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == len(everything) == 120 * 7
    topics = {c.id: c.topic for c in summary.channels.values()}
    counted = {topics[i]: n for i, n in stats.channel_message_counts.items()}
    assert counted["plain"] == counted["other"] == 360
    assert (stats.message_start_time, stats.message_end_time) == (0, 119 * 1_000_000)
    assert [m.name for m in reader.iter_metadata()] == ["pursuit", "end"]


def test_a_payload_that_is_not_bytes_is_refused_and_leaves_the_chunk_whole() -> None:
    buf = io.BytesIO()
    with LogWriter(buf) as log:
        log.write("a", b"{}", 1, 1)
        with pytest.raises(LogError, match="bytes, not str"):
            log.write("a", "{}", 2, 2)  # type: ignore[arg-type]
        log.write("a", b"[]", 3, 3)
    read = [
        (m.log_time, m.data) for _, _, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages()
    ]
    assert read == [(1, b"{}"), (3, b"[]")]


def _headless_log(path: Path) -> None:
    data = load_scenario(SCENARIOS / "paper-s1.yaml").model_dump(by_alias=True)
    data["end"]["max_time"] = 12.0
    scenario = Scenario.model_validate(data)
    sink = SimLogSink(path, scenario)
    try:
        simulate(scenario, sink=sink)
    finally:
        sink.close()


def _python_rows(path: Path) -> list[list[Any]]:
    with path.open("rb") as f:
        return [
            [c.topic, str(m.log_time), str(m.publish_time), m.sequence, m.data.decode()]
            for _, c, m in make_reader(f, validate_crcs=True).iter_messages()
        ]


@pytest.mark.parametrize("source", ["writer", "headless"])
def test_mcap_core_reads_what_mcap_reads(tmp_path: Path, source: str) -> None:
    # @mcap/core's indexed reader goes through the summary (its CRC checked), the chunk
    # indexes and the message indexes; its stream reader through every record, the data
    # section's CRC checked.
    require_mcap_reader()
    path = tmp_path / "log.mcap"
    if source == "writer":
        path.write_bytes(_log())
        topic = "other"
    else:
        _headless_log(path)
        topic = keys.cmd_key("default", "vpgl")
    rows = _python_rows(path)
    lo, hi = rows[len(rows) // 4][1], rows[len(rows) // 2][1]
    out = run_js("mcap_read.mjs", str(path), topic, lo, hi)
    assert out["_status"] == 0 and "error" not in out, out.get("error", out["_stderr"])
    assert out["messages"] == rows
    assert out["streamed"] == rows
    assert out["range"] == [r for r in rows if r[0] == topic and int(lo) <= int(r[1]) <= int(hi)]
    assert out["range"]
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert out["message_count"] == len(rows) and out["chunk_count"] == len(summary.chunk_indexes)
    counts: dict[str, int] = {}
    for row in rows:
        counts[row[0]] = counts.get(row[0], 0) + 1
    assert out["channel_counts"] == counts
    names = {s.id: s.name for s in summary.schemas.values()}
    assert out["schemas"] == {
        c.topic: names.get(c.schema_id, "") for c in summary.channels.values()
    }
    assert out["stream_done"] and out["records"]["Message"] == len(rows)
    assert out["records"]["MessageIndex"] >= out["chunk_count"] > 1
    assert out["metadata"][0][0] == "pursuit"
