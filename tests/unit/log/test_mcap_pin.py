"""What services/log relies on in the installed mcap beyond its documented API, and the version
range pyproject.toml pins for it: reader.py reads through StreamReader, and test_mcap_writer.py
holds McapWriter to the bytes of mcap's Writer closing chunks with flush(). A failure here
means that mcap release changed something the log room depends on: re-check reader.py and
mcap_writer.py against it before widening the pin."""

from __future__ import annotations

import io
import struct
import tomllib
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Message, MessageIndex
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer
from packaging.requirements import Requirement

PYPROJECT = Path(__file__).resolve().parents[3] / "pyproject.toml"


def _started_writer(buf: io.BytesIO) -> tuple[Writer, int]:
    writer = Writer(
        buf,
        chunk_size=2**64 - 1,  # as LogWriter: mcap never closes a chunk by itself
        compression=CompressionType.ZSTD,
        index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA,
    )
    writer.start(profile="", library="pin-test")
    channel = writer.register_channel(topic="a", message_encoding="json", schema_id=0)
    return writer, channel


def _log_of_chunks(chunks: int) -> bytes:
    buf = io.BytesIO()
    writer, channel = _started_writer(buf)
    for i in range(chunks):
        for k in range(5):
            writer.add_message(channel, log_time=10 * i + k, data=b'{"k": %d}' % k, publish_time=0)
        writer.flush()
    writer.finish()
    return buf.getvalue()


def test_installed_mcap_is_in_the_pinned_range() -> None:
    deps = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    (pin,) = [Requirement(d) for d in deps if Requirement(d).name == "mcap"]
    assert pin.specifier, "mcap must be pinned to a range"
    assert pin.specifier.contains(version("mcap")), (pin, version("mcap"))


def test_flush_writes_the_open_chunk_at_once_and_nothing_else_closes_it() -> None:
    buf = io.BytesIO()
    writer, channel = _started_writer(buf)
    for k in range(1000):
        writer.add_message(channel, log_time=k, data=b"x" * 100, publish_time=k)
    before = len(buf.getvalue())
    writer.flush()
    written = buf.getvalue()
    assert len(written) > before  # the chunk is in the stream now, before finish()
    records = StreamReader(io.BytesIO(written), emit_chunks=True)
    chunks: list[Chunk] = []
    with pytest.raises(EndOfFile):  # no footer yet: the stream ends after the chunk
        for record in records.records:
            if isinstance(record, Chunk):
                chunks.append(record)
    assert len(chunks) == 1  # 100 kB of messages, one chunk: nothing closed it for size
    messages = [r for r in breakup_chunk(chunks[0]) if isinstance(r, Message)]
    assert [m.log_time for m in messages] == list(range(1000))
    assert len(buf.getvalue()) == len(written)
    writer.flush()  # no messages open: writes no chunk
    assert len(buf.getvalue()) == len(written)
    writer.finish()


def test_stream_reader_leaves_the_stream_at_the_end_of_each_record() -> None:
    data = _log_of_chunks(4)
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    chunk_ends = [c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes]
    stream = io.BytesIO(data)
    seen: list[tuple[str, int]] = []
    for record in StreamReader(stream, emit_chunks=True).records:
        seen.append((type(record).__name__, stream.tell()))
        if isinstance(record, DataEnd):
            break
    assert [end for kind, end in seen if kind == "Chunk"] == chunk_ends
    # the message indexes follow each chunk, as separate records
    kinds = [kind for kind, _ in seen]
    assert kinds.count(MessageIndex.__name__) == 4
    assert Channel.__name__ not in kinds  # channel records are inside the chunks


def test_breakup_chunk_checks_the_crc() -> None:
    data = _log_of_chunks(1)
    (chunk,) = (
        r for r in StreamReader(io.BytesIO(data), emit_chunks=True).records if isinstance(r, Chunk)
    )
    kinds = [type(r).__name__ for r in breakup_chunk(chunk, validate_crc=True)]
    assert kinds == ["Channel"] + ["Message"] * 5
    damaged = replace(chunk, uncompressed_crc=chunk.uncompressed_crc ^ 1)
    with pytest.raises(CRCValidationError):
        breakup_chunk(damaged, validate_crc=True)
    assert issubclass(CRCValidationError, ValueError)  # reader.py catches it as ValueError


def test_a_cut_inside_a_record_raises_instead_of_yielding_part_of_it() -> None:
    data = _log_of_chunks(2)
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    second = summary.chunk_indexes[1]
    for cut in (second.chunk_start_offset + 5, second.chunk_start_offset + 40, len(data) - 3):
        stream = StreamReader(io.BytesIO(data[:cut]), emit_chunks=True)
        chunks = 0
        with pytest.raises((EndOfFile, struct.error)):
            for record in stream.records:
                chunks += isinstance(record, Chunk)
        assert chunks == (1 if cut < len(data) - 3 else 2), cut
