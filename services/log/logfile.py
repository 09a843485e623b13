"""MCAP I/O for every pursuit log (docs/INTERFACES.md §5): a writer with a bounded loss window, a
reader
that also reads files whose writer was killed, and a recovery tool.

Layout of a log: one channel per key expression (topic = the key), message encoding `json`,
schema encoding `jsonschema` carrying the pydantic model's JSON Schema (no schema for a topic
outside docs/INTERFACES.md §1), zstd chunks, metadata records, no attachments. Times are int
nanoseconds: log time = when the message was received (Unix epoch), publish time = the
message's own `stamp` (simulated seconds since the world's start) in ns, or the log time when
the message has no stamp.

The mcap writer closes a chunk only when it is full or at `finish()`, so a killed writer would
lose everything since the last full chunk. `LogWriter` closes the open chunk once it is
`max_chunk_age_s` old (checked on each write and by `flush_due()`, which the owner calls from
its idle loop), so a killed writer loses at most that much plus the owner's polling period.

Reading never trusts the summary to find messages: `LogReader` walks the records from the start
(our writers write in log-time order), so an unfinalized or truncated file reads up to its
last complete chunk; the summary, when present, only makes `info()` quick.
"""

from __future__ import annotations

import io
import json
import os
import struct
import threading
import time
import zlib
from collections.abc import Callable, Collection, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Metadata, Schema
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, IndexType, Writer
from pydantic import BaseModel

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError, PursuitError

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes at both ends of an MCAP file."""

METADATA_NAME = "pursuit"
"""Name of the metadata record a LogWriter writes from its `metadata` argument."""

DEFAULT_CHUNK_SIZE = 1 << 20
"""Uncompressed bytes per chunk before it is closed for size (1 MiB, mcap's default)."""

RECORD_SIZE_LIMIT = 1 << 31
"""A record longer than this is taken as corruption, not allocated."""

_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_TIMES = struct.Struct("<QQQI")
_FOOTER_LENGTH = 20  # summary_start u64, summary_offset_start u64, summary_crc u32
_MAX_NS = 2**64 - 1
_MESSAGE_OVERHEAD = _RECORD_HEAD.size + _MESSAGE_HEAD.size


class LogError(PursuitError):
    """A log that cannot be written or read as asked."""


class NotALog(LogError):
    """A file that does not start with the MCAP magic."""

    def __init__(self, name: str, magic: bytes) -> None:
        super().__init__(f"{name}: not an MCAP file (starts with {magic!r})")


def stamp_ns(stamp_s: float) -> int:
    """Seconds (a message's `stamp`) to MCAP nanoseconds."""
    return max(0, round(stamp_s * 1e9))


class TopicSchema(NamedTuple):
    """The schema of one channel."""

    name: str
    encoding: str
    data: bytes


def schema_for_topic(topic: str) -> TopicSchema | None:
    """The JSON Schema of the model a key of docs/INTERFACES.md §1 carries, or None for any other
    topic."""
    model = codec.model_for_key(topic)
    if model is None:
        return None
    return TopicSchema(
        name=f"pursuit_msgs.{model.__name__}",
        encoding=SchemaEncoding.JSONSchema,
        data=codec.json_schema_bytes(model),
    )


class LogWriter:
    """Writes one MCAP log; use as a context manager (leaving it calls `finish()`).

    `output` is a path (created or truncated) or a binary stream (left open). `metadata` goes
    into a metadata record named `pursuit` at the start. `chunk_size` is in uncompressed bytes;
    `max_chunk_age_s` bounds, in seconds of `clock` time (monotonic wall clock by default),
    how long a message may wait in the open chunk. `fsync=True` also asks the OS to put every
    closed chunk on disk (a killed process loses nothing the OS already has; a power cut can).

    Methods may be called from several threads (a lock serialises them).
    """

    def __init__(
        self,
        output: str | os.PathLike[str] | IO[bytes],
        *,
        metadata: Mapping[str, str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_age_s: float = 1.0,
        fsync: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if chunk_size <= 0:
            raise LogError(f"chunk_size must be positive, not {chunk_size}")
        if not max_chunk_age_s > 0:
            raise LogError(f"max_chunk_age_s must be positive, not {max_chunk_age_s}")
        self.path: Path | None = None
        if isinstance(output, str | os.PathLike):
            self.path = Path(output)
            try:
                # Owned by this writer, closed by finish().
                self._stream: IO[bytes] = open(self.path, "wb")  # noqa: SIM115
            except OSError as exc:
                raise LogError(f"{output}: cannot create log: {exc.strerror}") from None
        else:
            self._stream = output
        self._owns_stream = self.path is not None
        self._chunk_size = chunk_size
        self._max_age = float(max_chunk_age_s)
        self._fsync = fsync
        self._clock = clock
        self._lock = threading.RLock()
        # Chunks are closed here (for size and for age), never by the mcap writer itself, so
        # that the age of the open chunk is always known.
        self._writer = Writer(
            self._stream,
            chunk_size=_MAX_NS,
            compression=CompressionType.ZSTD,
            index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA,
        )
        self._writer.start(profile="", library="pursuit")
        self._channels: dict[str, int] = {}
        self._schemas: dict[TopicSchema, int] = {}
        self.channel_counts: dict[str, int] = {}
        """Messages written per topic."""
        self.message_count = 0
        self.chunk_count = 0
        self._open_bytes = 0
        self._open_since: float | None = None
        self._finished = False
        if metadata:
            self.add_metadata(METADATA_NAME, metadata)

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.finish()

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def bytes_written(self) -> int:
        """Bytes in the output so far plus the uncompressed bytes of the open chunk."""
        with self._lock:
            return self._tell() + self._open_bytes

    def register_topic(
        self,
        topic: str,
        schema: TopicSchema | None,
        *,
        message_encoding: str = MessageEncoding.JSON,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Create the channel of `topic` with an explicit schema (None: schemaless); return its
        id. `write` does this itself, with `schema_for_topic`, for a topic it has not seen."""
        with self._lock:
            self._check_open()
            if topic in self._channels:
                raise LogError(f"topic {topic!r} is already registered")
            schema_id = 0
            if schema is not None:
                schema_id = self._schemas.get(schema, 0)
                if not schema_id:
                    schema_id = self._writer.register_schema(
                        name=schema.name, encoding=schema.encoding, data=schema.data
                    )
                    self._schemas[schema] = schema_id
                    self._open_bytes += len(schema.data) + len(schema.name) + 32
            channel_id: int = self._writer.register_channel(
                topic=topic,
                message_encoding=message_encoding,
                schema_id=schema_id,
                metadata=dict(metadata or {}),
            )
            self._channels[topic] = channel_id
            self.channel_counts[topic] = 0
            self._open_bytes += len(topic) + 32
            return channel_id

    def write(self, topic: str, payload: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one message (UTF-8 JSON bytes) to `topic`'s channel, creating it on first use.
        Times are int nanoseconds (see the module docstring)."""
        if not (0 <= log_time_ns <= _MAX_NS and 0 <= publish_time_ns <= _MAX_NS):
            raise LogError(
                f"{topic}: times must be in [0, 2**64) ns, got log {log_time_ns}, "
                f"publish {publish_time_ns}"
            )
        with self._lock:
            self._check_open()
            channel_id = self._channels.get(topic)
            if channel_id is None:
                channel_id = self.register_topic(topic, schema_for_topic(topic))
            self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=payload,
                publish_time=publish_time_ns,
                sequence=self.message_count & 0xFFFFFFFF,
            )
            self.message_count += 1
            self.channel_counts[topic] += 1
            self._open_bytes += _MESSAGE_OVERHEAD + len(payload)
            now = self._clock()
            if self._open_since is None:
                self._open_since = now
            if self._open_bytes >= self._chunk_size or now - self._open_since >= self._max_age:
                self._close_chunk()

    def write_model(
        self,
        topic: str,
        message: BaseModel,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Encode and write a wire message; the publish time defaults to its `stamp`, else the
        log time."""
        if publish_time_ns is None:
            stamp = getattr(message, "stamp", None)
            publish_time_ns = stamp_ns(stamp) if isinstance(stamp, float) else log_time_ns
        self.write(topic, codec.encode(message), log_time_ns, publish_time_ns)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record (string keys and values) now."""
        with self._lock:
            self._check_open()
            clean = {str(k): str(v) for k, v in data.items()}
            self._writer.add_metadata(name, clean)
            self._stream.flush()

    def flush_due(self) -> bool:
        """Close the open chunk if it has reached `max_chunk_age_s`; True if it did. Call this
        from the owner's idle loop, at least every tenth of `max_chunk_age_s`."""
        with self._lock:
            if self._finished or self._open_since is None:
                return False
            if self._clock() - self._open_since < self._max_age:
                return False
            self._close_chunk()
            return True

    def flush(self) -> None:
        """Close the open chunk now and hand everything to the OS."""
        with self._lock:
            if not self._finished:
                self._close_chunk()

    def finish(self) -> None:
        """Close the last chunk, write the summary (schemas, channels, statistics, chunk and
        metadata indexes) and the footer; close the file if this writer opened it."""
        with self._lock:
            if self._finished:
                return
            if self._open_since is not None:
                self.chunk_count += 1
            self._finished = True
            try:
                self._writer.finish()
                self._stream.flush()
                self._sync()
            finally:
                if self._owns_stream:
                    self._stream.close()

    def _close_chunk(self) -> None:
        if self._open_since is not None:
            self.chunk_count += 1
        _finish_chunk(self._writer)
        self._stream.flush()
        self._sync()
        self._open_bytes = 0
        self._open_since = None

    def _sync(self) -> None:
        if self._fsync and self._owns_stream:
            os.fsync(self._stream.fileno())

    def _tell(self) -> int:
        try:
            return self._stream.tell()
        except (OSError, ValueError):
            return 0

    def _check_open(self) -> None:
        if self._finished:
            raise LogError("the log is finished; no more records can be written")


def _finish_chunk(writer: Writer) -> None:
    """Write out the open chunk (mcap >= 1.6 has `Writer.flush()` for this; older releases
    only have the private method that `finish()` and `flush()` call)."""
    public = getattr(writer, "flush", None)
    if public is not None:
        public()
    else:
        private = "_Writer__finalize_chunk"
        getattr(writer, private)()


# ---------------------------------------------------------------------------------- reading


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
        model = codec.model_for_key(self.topic)
        if model is not None:
            return codec.decode(model, self.data)
        try:
            return json.loads(self.data)
        except ValueError as exc:
            raise DecodeError(self.topic, str(exc)) from None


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


class _Scan:
    """One pass over a file's records, from the start, tolerant of a cut-off end.

    Yields (offset, opcode, body) for each complete top-level record up to the data end;
    afterwards `stop_reason` says why it stopped (None: reached the footer cleanly) and
    `good_end` is the offset just past the last complete data record.
    """

    def __init__(self, stream: IO[bytes]) -> None:
        self._stream = stream
        self.stop_reason: str | None = None
        self.good_end = 0
        self.data_end_seen = False

    def records(self) -> Iterator[tuple[int, int, bytes]]:
        stream = self._stream
        stream.seek(0)
        magic = stream.read(len(MAGIC))
        if magic != MAGIC:
            raise NotALog(getattr(stream, "name", "<stream>"), magic)
        offset = self.good_end = len(MAGIC)
        while True:
            head = stream.read(_RECORD_HEAD.size)
            if len(head) < _RECORD_HEAD.size:
                self.stop_reason = (
                    f"file ends at byte {offset + len(head)} without a footer (not finalized)"
                    if len(head) == 0
                    else f"truncated record header at byte {offset}"
                )
                return
            opcode, length = _RECORD_HEAD.unpack(head)
            if length > RECORD_SIZE_LIMIT:
                self.stop_reason = f"corrupt record at byte {offset}: length {length}"
                return
            body = stream.read(length)
            if len(body) < length:
                self.stop_reason = (
                    f"truncated {_opcode_name(opcode)} record at byte {offset}: "
                    f"{len(body)} of {length} bytes"
                )
                return
            if opcode == Opcode.DATA_END:
                self.data_end_seen = True
                self._skip_summary(stream, offset + _RECORD_HEAD.size + length)
                return
            if opcode == Opcode.FOOTER:
                self.good_end = offset + _RECORD_HEAD.size + length
                return
            yield offset, opcode, body
            offset += _RECORD_HEAD.size + length
            self.good_end = offset

    def _skip_summary(self, stream: IO[bytes], after: int) -> None:
        """Past the data end: only the summary and footer remain; check the file ends well."""
        self.good_end = after
        stream.seek(0, io.SEEK_END)
        size = stream.tell()
        tail = _RECORD_HEAD.size + _FOOTER_LENGTH + len(MAGIC)
        if size < after + tail:
            self.stop_reason = "data end found but the footer is missing"
            return
        stream.seek(size - len(MAGIC))
        if stream.read(len(MAGIC)) != MAGIC:
            self.stop_reason = "data end found but the closing magic is missing"


def _opcode_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"unknown (opcode {opcode:#x})"


def _decode_chunk(body: bytes, offset: int) -> bytes:
    """The uncompressed records of a chunk record; LogError if it is damaged."""
    try:
        _start, _end, size, crc = _CHUNK_TIMES.unpack_from(body, 0)
        pos = _CHUNK_TIMES.size
        (name_len,) = struct.unpack_from("<I", body, pos)
        compression = body[pos + 4 : pos + 4 + name_len].decode()
        pos += 4 + name_len
        (data_len,) = struct.unpack_from("<Q", body, pos)
        pos += 8
    except (struct.error, UnicodeDecodeError):
        raise LogError(f"corrupt chunk header at byte {offset}") from None
    data = body[pos : pos + data_len]
    if len(data) != data_len:
        raise LogError(f"corrupt chunk at byte {offset}: data length {data_len}")
    try:
        if compression == "zstd":
            records = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif compression == "":
            records = data
        else:
            raise LogError(f"chunk at byte {offset}: unsupported compression {compression!r}")
    except zstandard.ZstdError as exc:
        raise LogError(f"corrupt chunk at byte {offset}: {exc}") from None
    if len(records) != size:
        raise LogError(f"corrupt chunk at byte {offset}: {len(records)} of {size} bytes")
    if crc and zlib.crc32(records) != crc:
        raise LogError(f"corrupt chunk at byte {offset}: CRC mismatch")
    return records


def _parse(cls: Any, body: bytes) -> Any:
    return cls.read(ReadDataStream(io.BytesIO(body)))


class _Records:
    """Flattens top-level and chunked records into (kind, value) events, in file order:
    ("schema", Schema), ("channel", Channel), ("message", (channel_id, log, pub, data)),
    ("metadata", Metadata), ("chunk", offset)."""

    def __init__(self, stream: IO[bytes]) -> None:
        self.scan = _Scan(stream)

    def events(self) -> Iterator[tuple[str, Any]]:
        for offset, opcode, body in self.scan.records():
            if opcode == Opcode.CHUNK:
                try:
                    records = _decode_chunk(body, offset)
                except LogError as exc:
                    self.scan.good_end = offset
                    self.scan.stop_reason = str(exc)
                    return
                yield "chunk", offset
                yield from self._inner(records, offset)
            elif opcode == Opcode.MESSAGE:
                yield "message", self._message(body, 0, len(body))
            elif opcode == Opcode.SCHEMA:
                yield "schema", _parse(Schema, body)
            elif opcode == Opcode.CHANNEL:
                yield "channel", _parse(Channel, body)
            elif opcode == Opcode.METADATA:
                yield "metadata", _parse(Metadata, body)

    def _inner(self, buf: bytes, offset: int) -> Iterator[tuple[str, Any]]:
        pos, end = 0, len(buf)
        head, message = _RECORD_HEAD.unpack_from, self._message
        while pos < end:
            if pos + _RECORD_HEAD.size > end:
                raise LogError(f"chunk at byte {offset}: truncated inner record")
            opcode, length = head(buf, pos)
            start, pos = pos + _RECORD_HEAD.size, pos + _RECORD_HEAD.size + length
            if pos > end:
                raise LogError(f"chunk at byte {offset}: inner record overruns the chunk")
            if opcode == Opcode.MESSAGE:
                yield "message", message(buf, start, pos)
            elif opcode == Opcode.SCHEMA:
                yield "schema", _parse(Schema, buf[start:pos])
            elif opcode == Opcode.CHANNEL:
                yield "channel", _parse(Channel, buf[start:pos])

    @staticmethod
    def _message(buf: bytes, start: int, end: int) -> tuple[int, int, int, bytes]:
        channel_id, _seq, log_time, publish_time = _MESSAGE_HEAD.unpack_from(buf, start)
        return channel_id, log_time, publish_time, buf[start + _MESSAGE_HEAD.size : end]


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
        records = _Records(self._stream)
        channel_topics: dict[int, str | None] = {}
        lo = -1 if start_ns is None else start_ns
        hi = _MAX_NS + 1 if end_ns is None else end_ns
        try:
            for kind, value in records.events():
                if kind == "message":
                    channel_id, log_time, publish_time, data = value
                    topic = channel_topics.get(channel_id)
                    if topic is not None and lo <= log_time < hi:
                        yield LogMessage(topic, data, log_time, publish_time)
                elif kind == "channel":
                    channel_topics[value.id] = value.topic if keep(value.topic) else None
        except NotALog:
            raise
        except LogError as exc:
            records.scan.stop_reason = str(exc)
        finally:
            self.stop_reason = records.scan.stop_reason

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
            summary_info = self._summary_info()
            if summary_info is not None:
                return summary_info
        return self._scan_info()

    def metadata(self) -> list[tuple[str, dict[str, str]]]:
        return self.info().metadata

    def schemas(self) -> dict[str, dict[str, Any]]:
        """Parsed JSON Schema per topic (topics without a schema are left out)."""
        out: dict[str, dict[str, Any]] = {}
        for topic, channel in self.info().channels.items():
            if channel.schema_encoding == SchemaEncoding.JSONSchema and channel.schema:
                out[topic] = json.loads(channel.schema)
        return out

    def _size(self) -> int:
        self._stream.seek(0, io.SEEK_END)
        return self._stream.tell()

    def _summary_info(self) -> LogInfo | None:
        """From the summary section, or None when the file has no usable summary."""
        size = self._size()
        if size < 2 * len(MAGIC) + _RECORD_HEAD.size + _FOOTER_LENGTH:
            return None
        self._stream.seek(size - len(MAGIC))
        if self._stream.read(len(MAGIC)) != MAGIC:
            return None
        try:
            self._stream.seek(0)
            reader = SeekingReader(self._stream, record_size_limit=RECORD_SIZE_LIMIT)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        except Exception:  # any damage in the summary: fall back to a full scan
            return None
        stats = summary.statistics
        channels: dict[str, ChannelInfo] = {}
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            channels[channel.topic] = ChannelInfo(
                topic=channel.topic,
                message_encoding=channel.message_encoding,
                schema_name=schema.name if schema else "",
                schema_encoding=schema.encoding if schema else "",
                schema=schema.data if schema else b"",
                count=int(stats.channel_message_counts.get(channel.id, 0))
                + channels.get(channel.topic, _NO_CHANNEL).count,
            )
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
        records = _Records(self._stream)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        metadata: list[tuple[str, dict[str, str]]] = []
        start: int | None = None
        end: int | None = None
        total = chunks = 0
        try:
            for kind, value in records.events():
                if kind == "message":
                    channel_id, log_time, _pub, _data = value
                    counts[channel_id] = counts.get(channel_id, 0) + 1
                    total += 1
                    start = log_time if start is None else min(start, log_time)
                    end = log_time if end is None else max(end, log_time)
                elif kind == "channel":
                    channels[value.id] = value
                elif kind == "schema":
                    schemas[value.id] = value
                elif kind == "metadata":
                    metadata.append((value.name, dict(value.metadata)))
                elif kind == "chunk":
                    chunks += 1
        except NotALog:
            raise
        except LogError as exc:
            records.scan.stop_reason = str(exc)
        by_topic: dict[str, ChannelInfo] = {}
        for channel_id, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            by_topic[channel.topic] = ChannelInfo(
                topic=channel.topic,
                message_encoding=channel.message_encoding,
                schema_name=schema.name if schema else "",
                schema_encoding=schema.encoding if schema else "",
                schema=schema.data if schema else b"",
                count=counts.get(channel_id, 0) + by_topic.get(channel.topic, _NO_CHANNEL).count,
            )
        self.stop_reason = records.scan.stop_reason
        return LogInfo(
            size_bytes=self._size(),
            finalized=records.scan.data_end_seen and records.scan.stop_reason is None,
            message_count=total,
            start_ns=start,
            end_ns=end,
            chunk_count=chunks,
            channels=by_topic,
            metadata=metadata,
            stop_reason=records.scan.stop_reason,
        )


_NO_CHANNEL = ChannelInfo("", "", "", "", b"", 0)


# --------------------------------------------------------------------------------- recovery


@dataclass(frozen=True)
class RecoverReport:
    """What `recover` kept. `lost_bytes`: data-section bytes that could not be used (from the
    first damaged or cut-off record to the end of the data). `lost_messages`: known only when
    the source's summary survived (None otherwise)."""

    kept_messages: int
    kept_chunks: int
    lost_bytes: int
    lost_messages: int | None
    reason: str
    source_finalized: bool


def recover(
    src: str | os.PathLike[str] | IO[bytes],
    dst: str | os.PathLike[str] | IO[bytes],
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
) -> RecoverReport:
    """Copy every schema, channel, metadata record and message of every complete chunk of
    `src` into a new, finalized log `dst`, stopping at the first damaged or missing record."""
    with LogReader(src) as reader:
        summary = reader._summary_info()
        records = _Records(reader._stream)
        schemas: dict[int, Schema] = {}
        topics: dict[int, str] = {}
        kept = chunks = 0
        with LogWriter(dst, chunk_size=chunk_size, max_chunk_age_s=1e9) as writer:
            try:
                for kind, value in records.events():
                    if kind == "message":
                        channel_id, log_time, publish_time, data = value
                        topic = topics.get(channel_id)
                        if topic is not None:
                            writer.write(topic, data, log_time, publish_time)
                            kept += 1
                    elif kind == "schema":
                        schemas[value.id] = value
                    elif kind == "channel":
                        topics[value.id] = value.topic
                        if value.topic not in writer.channel_counts:
                            schema = schemas.get(value.schema_id)
                            writer.register_topic(
                                value.topic,
                                TopicSchema(schema.name, schema.encoding, schema.data)
                                if schema
                                else None,
                                message_encoding=value.message_encoding,
                                metadata=value.metadata,
                            )
                    elif kind == "metadata":
                        writer.add_metadata(value.name, value.metadata)
                    elif kind == "chunk":
                        chunks += 1
            except NotALog:
                raise
            except LogError as exc:
                records.scan.stop_reason = str(exc)
            scan = records.scan
            size = reader._size()
            data_end = size if not scan.data_end_seen else scan.good_end
            lost_bytes = 0 if scan.stop_reason is None else max(0, data_end - scan.good_end)
            reason = scan.stop_reason or "complete"
            writer.add_metadata(
                "pursuit.recover",
                {
                    "source": reader.name,
                    "reason": reason,
                    "kept_messages": str(kept),
                    "lost_bytes": str(lost_bytes),
                },
            )
    lost: int | None = None
    if summary is not None:
        lost = max(0, summary.message_count - kept)
    elif scan.stop_reason is None:
        lost = 0
    return RecoverReport(
        kept_messages=kept,
        kept_chunks=chunks,
        lost_bytes=lost_bytes,
        lost_messages=lost,
        reason=reason,
        source_finalized=summary is not None,
    )


# ------------------------------------------------------------------------------ split files


def part_path(base: str | os.PathLike[str], index: int) -> Path:
    """`F.mcap` -> `F-000.mcap`, `F-001.mcap`, ...: the parts of a split log."""
    path = Path(base)
    suffix = path.suffix or ".mcap"
    return path.with_name(f"{path.stem}-{index:03d}{suffix}")


class SplitLogWriter:
    """A LogWriter that moves on to a new file once the current one holds `split_bytes` or has
    been open for `split_duration_s` (clock seconds). Without either limit it writes `base`
    itself; with one, the parts are `part_path(base, 0)`, `part_path(base, 1)`, ...

    Each part is a complete log: it gets `metadata` plus `part` (its index), and `on_open(writer)`
    runs right after it is opened (the recorder writes the latest Map there, so a part can be
    read alone). Topics registered with `register_topic` keep their schema in every part.
    """

    def __init__(
        self,
        base: str | os.PathLike[str],
        *,
        split_bytes: int | None = None,
        split_duration_s: float | None = None,
        metadata: Mapping[str, str] | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_chunk_age_s: float = 1.0,
        fsync: bool = False,
        on_open: Callable[[LogWriter], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if split_bytes is not None and split_bytes <= 0:
            raise LogError(f"split size must be positive, not {split_bytes} bytes")
        if split_duration_s is not None and not split_duration_s > 0:
            raise LogError(f"split duration must be positive, not {split_duration_s} s")
        self.base = Path(base)
        self.split = split_bytes is not None or split_duration_s is not None
        self._split_bytes = split_bytes
        self._split_duration = split_duration_s
        self._metadata = dict(metadata or {})
        self._writer_options: dict[str, Any] = {
            "chunk_size": chunk_size,
            "max_chunk_age_s": max_chunk_age_s,
            "fsync": fsync,
            "clock": clock,
        }
        self.on_open = on_open
        """Called with each new part's writer; may be set after construction."""
        self._clock = clock
        self._schemas: dict[str, TopicSchema | None] = {}
        self.paths: list[Path] = []
        self.message_count = 0
        self.bytes_before = 0
        """bytes in the parts already finished"""
        self._counts_before: dict[str, int] = {}
        self._open()

    def __enter__(self) -> SplitLogWriter:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.finish()

    @property
    def current(self) -> LogWriter:
        return self._writer

    @property
    def bytes_written(self) -> int:
        return self.bytes_before + self._writer.bytes_written

    @property
    def channel_counts(self) -> dict[str, int]:
        """Messages per topic over all parts."""
        counts = dict(self._counts_before)
        if self._writer.finished:  # already added by finish_part
            return counts
        for topic, count in self._writer.channel_counts.items():
            counts[topic] = counts.get(topic, 0) + count
        return counts

    def register_topic(self, topic: str, schema: TopicSchema | None) -> None:
        self._schemas[topic] = schema
        if topic not in self._writer.channel_counts:
            self._writer.register_topic(topic, schema)

    def write(self, topic: str, payload: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self.split and self._due():
            self.finish_part()
            self._open()
        writer = self._writer
        if topic not in writer.channel_counts and topic in self._schemas:
            writer.register_topic(topic, self._schemas[topic])
        writer.write(topic, payload, log_time_ns, publish_time_ns)
        self.message_count += 1

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush_due(self) -> bool:
        return self._writer.flush_due()

    def flush(self) -> None:
        self._writer.flush()

    def finish_part(self) -> None:
        """Finish the current part (the next write opens a new one)."""
        for topic, count in self._writer.channel_counts.items():
            self._counts_before[topic] = self._counts_before.get(topic, 0) + count
        self._writer.finish()
        self.bytes_before += self.paths[-1].stat().st_size

    def finish(self) -> None:
        if not self._writer.finished:
            self.finish_part()

    def _due(self) -> bool:
        writer = self._writer
        if writer.message_count == 0:
            return False
        if self._split_bytes is not None and writer.bytes_written >= self._split_bytes:
            return True
        duration = self._split_duration
        return duration is not None and self._clock() - self._opened_at >= duration

    def _open(self) -> None:
        index = len(self.paths)
        path = part_path(self.base, index) if self.split else self.base
        metadata = dict(self._metadata)
        if self.split:
            metadata["part"] = str(index)
        self._writer = LogWriter(path, metadata=metadata, **self._writer_options)
        self.paths.append(path)
        self._opened_at = self._clock()
        for topic, schema in self._schemas.items():
            self._writer.register_topic(topic, schema)
        if self.on_open is not None:
            self.on_open(self._writer)
