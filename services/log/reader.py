"""Reading pursuit logs: `LogReader` (messages, info, schemas) over `RecordScan` (one sequential
pass over a file's records with mcap's `StreamReader`).

Reading never trusts the summary to find messages: `LogReader.messages()` walks the records from
the start (our writers write in log-time order), so an unfinalized or truncated file reads up
to its last complete chunk and says why it stopped (`stop_reason`). The summary, when present,
only makes `info()` quick (mcap's `make_reader`). A chunk is used whole or not at all: mcap's
`breakup_chunk` decompresses it and checks its CRC before any of its records is handed on.

What this relies on in mcap beyond its documented API: `StreamReader` reads the stream it is
given without read-ahead, so the stream's position after a record is yielded is that record's
end (which places a damaged record in the file), and `breakup_chunk` (mcap's own chunk decoder,
used by its `SeekingReader`). tests/unit/log/test_mcap_pin.py checks both of the installed mcap.
"""

from __future__ import annotations

import io
import json
import os
import struct
from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass, field
from typing import IO, Any, NamedTuple, cast

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from pursuit_msgs.errors import DecodeError
from services.log.errors import LogError, NotALog
from services.log.mcap_writer import MAGIC
from services.log.profile import MAX_TIME_NS, decode_payload, schema_of

RECORD_SIZE_LIMIT = 1 << 31
"""A record longer than this (bytes) is taken as corruption, not allocated."""

_TRUNCATED = (EndOfFile, struct.error)
"""What mcap raises when the file ends inside a record (a short read of a fixed-size field
comes out of `struct.unpack`)."""

_DAMAGED = (McapError, ValueError, UnicodeDecodeError, zstandard.ZstdError)
"""What mcap raises on a record it cannot parse (CRCValidationError is a ValueError)."""


class LogMessage(NamedTuple):
    """One message as stored: `data` is the UTF-8 JSON payload; times in int ns."""

    topic: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int

    def json(self) -> Any:
        return json.loads(self.data)

    def decode(self) -> Any:
        """The pydantic model for a key of docs/INTERFACES.md §1, else the parsed JSON. Raises
        DecodeError."""
        return decode_payload(self.topic, self.data)


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: bytes = field(repr=False)
    count: int


@dataclass(frozen=True)
class LogInfo:
    """What `LogReader.info()` finds. Times in int ns; `stop_reason` is None when the file
    was read to its footer."""

    size_bytes: int
    finalized: bool
    message_count: int
    start_ns: int | None
    end_ns: int | None
    chunk_count: int
    channels: dict[str, ChannelInfo]
    metadata: list[tuple[str, dict[str, str]]]
    stop_reason: str | None

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    def metadata_named(self, name: str) -> dict[str, str]:
        """All metadata records called `name`, merged in file order (later keys win)."""
        merged: dict[str, str] = {}
        for record_name, data in self.metadata:
            if record_name == name:
                merged.update(data)
        return merged


TopicFilter = Collection[str] | Callable[[str], bool] | None

DataRecord = Schema | Channel | Message | Metadata | Chunk
"""What `RecordScan.records()` yields."""


class RecordScan:
    """One pass over a file's records from the start, tolerant of a cut-off or damaged end.

    `records()` yields, in file order, each Schema, Channel, Metadata and Message record of the
    data section; a Chunk record comes just before the records it holds, and only once the
    whole chunk has decoded. Afterwards `stop_reason` says why the pass stopped (None: it read
    the file to its closing magic), `good_end` is the offset (bytes) just past the last
    complete data record, and `data_end_seen` whether the data section's end was reached.
    """

    def __init__(self, stream: IO[bytes], name: str = "<stream>") -> None:
        self._stream = stream
        self._name = name
        self.stop_reason: str | None = None
        self.good_end = 0
        self.data_end_seen = False

    def records(self) -> Iterator[DataRecord]:
        stream = self._stream
        stream.seek(0)
        magic = stream.read(len(MAGIC))
        if magic != MAGIC:
            raise NotALog(self._name, magic)
        stream.seek(0)
        self.good_end = len(MAGIC)
        records = StreamReader(
            stream, emit_chunks=True, record_size_limit=RECORD_SIZE_LIMIT
        ).records
        while True:
            try:
                record = next(records)
            except StopIteration:  # the footer and the closing magic were read
                return
            except (*_TRUNCATED, *_DAMAGED) as exc:
                self.stop_reason = self._why_stopped(exc)
                return
            if self.data_end_seen:
                continue  # the summary: schemas, channels, statistics, indexes, offsets
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except (*_TRUNCATED, *_DAMAGED) as exc:
                    self.stop_reason = f"corrupt chunk at byte {self.good_end}: {_text(exc)}"
                    return
                yield record
                # breakup_chunk returns only Channel, Schema and Message records (it skips
                # any other kind), so they need no second look here.
                yield from cast(list[Channel | Schema | Message], inner)
            elif isinstance(record, Message | Channel | Schema | Metadata):
                yield record
            elif isinstance(record, DataEnd):
                self.data_end_seen = True
            self.good_end = stream.tell()

    def _why_stopped(self, exc: Exception) -> str:
        offset = self.good_end
        size = _size(self._stream)
        if self.data_end_seen:
            return f"data end found but the summary or footer is damaged: {_text(exc)}"
        if isinstance(exc, _TRUNCATED):
            if size <= offset:
                return f"file ends at byte {offset} without a footer (not finalized)"
            return f"truncated record at byte {offset}: the file ends {size - offset} bytes into it"
        return f"corrupt record at byte {offset}: {_text(exc)}"


def _text(exc: Exception) -> str:
    return str(exc) or type(exc).__name__


def _size(stream: IO[bytes]) -> int:
    stream.seek(0, io.SEEK_END)
    return stream.tell()


def _topic_predicate(topics: TopicFilter) -> Callable[[str], bool]:
    if topics is None:
        return lambda _topic: True
    if callable(topics):
        return topics
    wanted = frozenset(topics)
    return wanted.__contains__


class LogReader:
    """Reads a log written by LogWriter (or any MCAP file of JSON channels).

    `source` is a path or a seekable binary stream. Every iteration starts a new pass from the
    beginning of the file; `stop_reason` tells why the last pass ended early (None: it read
    the whole file).
    """

    def __init__(self, source: str | os.PathLike[str] | IO[bytes]) -> None:
        if isinstance(source, str | os.PathLike):
            self.name = os.fspath(source)
            try:
                # Owned by this reader, closed by close().
                self._stream: IO[bytes] = open(source, "rb")  # noqa: SIM115
            except OSError as exc:
                raise LogError(f"{source}: cannot open log: {exc.strerror}") from None
            self._owns_stream = True
        else:
            self.name = "<stream>"
            self._stream = source
            self._owns_stream = False
        self.stop_reason: str | None = None

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._owns_stream:
            self._stream.close()

    @property
    def size_bytes(self) -> int:
        return _size(self._stream)

    def scan(self) -> RecordScan:
        """A new sequential pass over this file's records (see RecordScan)."""
        return RecordScan(self._stream, self.name)

    def messages(
        self,
        topics: TopicFilter = None,
        *,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Messages in file order (log-time order for our writers), optionally only those of
        `topics` (a collection of topics or a predicate) with start_ns <= log time < end_ns."""
        keep = _topic_predicate(topics)
        scan = self.scan()
        channel_topics: dict[int, str | None] = {}
        lo = -1 if start_ns is None else start_ns
        hi = MAX_TIME_NS + 1 if end_ns is None else end_ns
        try:
            for record in scan.records():
                if isinstance(record, Message):
                    topic = channel_topics.get(record.channel_id)
                    if topic is not None and lo <= record.log_time < hi:
                        yield LogMessage(topic, record.data, record.log_time, record.publish_time)
                elif isinstance(record, Channel):
                    channel_topics[record.id] = record.topic if keep(record.topic) else None
        finally:
            self.stop_reason = scan.stop_reason

    def decoded(self, topics: TopicFilter = None) -> Iterator[tuple[str, Any, int, int]]:
        """(topic, model or parsed JSON, log time ns, publish time ns) per message; a payload
        that fails validation comes as its parsed JSON (or raw text when not JSON)."""
        for message in self.messages(topics):
            try:
                value = message.decode()
            except DecodeError:
                try:
                    value = message.json()
                except ValueError:
                    value = message.data.decode(errors="replace")
            yield message.topic, value, message.log_time_ns, message.publish_time_ns

    def info(self, *, scan: bool = False) -> LogInfo:
        """Channels with counts, metadata, times. Uses the summary of a finalized file unless
        `scan`; reads the whole file otherwise."""
        if not scan:
            summary_info = self.summary_info()
            if summary_info is not None:
                return summary_info
        return self._scan_info()

    def metadata(self) -> list[tuple[str, dict[str, str]]]:
        return self.info().metadata

    def schemas(self) -> dict[str, dict[str, Any]]:
        """Parsed JSON Schema per topic (topics without a schema are left out)."""
        out: dict[str, dict[str, Any]] = {}
        for topic, channel in self.info().channels.items():
            parsed = schema_of(channel.schema_encoding, channel.schema)
            if parsed is not None:
                out[topic] = parsed
        return out

    def summary_info(self) -> LogInfo | None:
        """What the summary section says, or None when the file has no usable summary."""
        size = self.size_bytes
        if size < 2 * len(MAGIC):
            return None
        self._stream.seek(size - len(MAGIC))
        if self._stream.read(len(MAGIC)) != MAGIC:
            return None
        try:
            self._stream.seek(0)
            reader = make_reader(self._stream)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        except Exception:  # any damage in the summary: the caller falls back to a full scan
            return None
        stats = summary.statistics
        channels: dict[str, ChannelInfo] = {}
        for channel in summary.channels.values():
            counts = stats.channel_message_counts.get(channel.id, 0)
            _add_channel(channels, channel, summary.schemas.get(channel.schema_id), int(counts))
        empty = stats.message_count == 0
        return LogInfo(
            size_bytes=size,
            finalized=True,
            message_count=stats.message_count,
            start_ns=None if empty else stats.message_start_time,
            end_ns=None if empty else stats.message_end_time,
            chunk_count=stats.chunk_count,
            channels=channels,
            metadata=metadata,
            stop_reason=None,
        )

    def _scan_info(self) -> LogInfo:
        scan = self.scan()
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        metadata: list[tuple[str, dict[str, str]]] = []
        start: int | None = None
        end: int | None = None
        total = chunks = 0
        for record in scan.records():
            if isinstance(record, Message):
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                total += 1
                log_time = record.log_time
                start = log_time if start is None else min(start, log_time)
                end = log_time if end is None else max(end, log_time)
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Metadata):
                metadata.append((record.name, dict(record.metadata)))
            elif isinstance(record, Chunk):
                chunks += 1
        by_topic: dict[str, ChannelInfo] = {}
        for channel_id, channel in channels.items():
            _add_channel(
                by_topic, channel, schemas.get(channel.schema_id), counts.get(channel_id, 0)
            )
        self.stop_reason = scan.stop_reason
        return LogInfo(
            size_bytes=self.size_bytes,
            finalized=scan.data_end_seen and scan.stop_reason is None,
            message_count=total,
            start_ns=start,
            end_ns=end,
            chunk_count=chunks,
            channels=by_topic,
            metadata=metadata,
            stop_reason=scan.stop_reason,
        )


def _add_channel(
    channels: dict[str, ChannelInfo], channel: Channel, schema: Schema | None, count: int
) -> None:
    """Describe `channel` under its topic; two channels of one topic add their counts."""
    before = channels.get(channel.topic)
    channels[channel.topic] = ChannelInfo(
        topic=channel.topic,
        message_encoding=channel.message_encoding,
        schema_name=schema.name if schema else "",
        schema_encoding=schema.encoding if schema else "",
        schema=schema.data if schema else b"",
        count=count + (before.count if before else 0),
    )
