"""The MCAP records of a pursuit log, packed here (docs/INTERFACES.md §5): `McapWriter`.

The layout is the one mcap's own `Writer` gives with the options `LogWriter` used to pass it
(unbounded chunk size, zstd, chunk, message and metadata indexes, schemas and channels repeated
in the summary, statistics, summary offsets, CRCs): the same bytes for the same calls, with
mcap's zstd level (tests/unit/log/test_mcap_writer.py checks it against mcap's `Writer`). What
differs is the cost: mcap's `Writer` builds a dataclass and several struct calls per message
(about 5 µs); here a message is one `struct.pack` of its head and its index entry one list
extend, and a call's records are joined and copied into the open chunk's buffer (`_Records`,
kept from one chunk to the next) at once (about 0.5 µs a message).

Record layouts follow the MCAP format specification (version 0):
- the open chunk holds Schema, Channel and Message records; `close_chunk` writes it as one
  Chunk record (zstd, with the CRC-32 of its uncompressed records) followed by one
  MessageIndex record per channel that has messages in it (the channels in the order their
  first message came), and keeps its ChunkIndex for the summary;
- a Metadata record goes straight to the output (ahead of the open chunk), its index kept;
- `finish` closes the chunk, writes DataEnd with the CRC-32 of every byte before it, the
  summary (schemas, channels, statistics, chunk indexes, metadata indexes, one SummaryOffset
  per group), the Footer with the CRC-32 of the summary and the footer's first fields, and the
  closing magic.
Times are int ns (u64), sequence numbers u32, schema and channel ids u16 from 1.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterable, Mapping
from typing import IO

import zstandard
from isal.isal_zlib import crc32

from services.log.errors import LogError

MAGIC = b"\x89MCAP0\r\n"
"""The bytes an MCAP file starts and ends with."""

ZSTD_LEVEL = 3
"""mcap's own level (its `Writer` calls `zstandard.compress`, whose default this is)."""

_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_CHUNK, _MESSAGE_INDEX, _CHUNK_INDEX, _STATISTICS = 0x06, 0x07, 0x08, 0x0B
_METADATA, _METADATA_INDEX, _DATA_END, _SUMMARY_OFFSET = 0x0C, 0x0D, 0x0F, 0x0E

_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
"""A Message record up to its data: opcode, record length, channel id, sequence, log time,
publish time."""
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
"""Bytes of a Message record's fields before its data."""
_RECORD_HEAD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<BQQQQI")
"""A Chunk record up to its compression string: opcode, record length, message start and end
time, uncompressed size, uncompressed CRC."""
_FOOTER_FIELDS = struct.Struct("<BQQQ")
"""The Footer up to its CRC: opcode, record length, summary start, summary offset start."""

_ZSTD = struct.pack("<I", 4) + b"zstd"
"""The Chunk's compression field."""

MAX_ID = 0xFFFF
"""Schema and channel ids are u16."""
FIRST_CHUNK_BYTES = 1 << 16
"""the open chunk's first buffer (it doubles as needed, and is kept)"""


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def _string_map(data: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in data.items())
    return struct.pack("<I", len(body)) + body


class _Records:
    """The open chunk's records, `size` bytes at the start of `buf`: a buffer that keeps its
    memory from one chunk to the next. An emptied bytearray gives its memory back, and
    filling a fresh one page-faults every page again: in a headless run, about a tenth of
    the log's CPU."""

    __slots__ = ("buf", "size")

    def __init__(self) -> None:
        self.buf = bytearray(FIRST_CHUNK_BYTES)
        self.size = 0

    def grow(self, need: int) -> bytearray:
        """Room for `need` bytes (doubling); the buffer, to write to."""
        self.buf.extend(bytes(max(need, 2 * len(self.buf)) - len(self.buf)))
        return self.buf

    def append(self, data: bytes) -> None:
        end = self.size + len(data)
        if end > len(self.buf):
            self.grow(end)
        self.buf[self.size : end] = data
        self.size = end

    def view(self) -> memoryview:
        """The records (release the view before the next append: it pins the buffer)."""
        return memoryview(self.buf)[: self.size]


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


def _id_map(pairs: Iterable[tuple[int, int]]) -> bytes:
    """A map<u16, u64> (channel id to an offset or a count)."""
    body = b"".join(struct.pack("<HQ", k, v) for k, v in pairs)
    return struct.pack("<I", len(body)) + body


class McapWriter:
    """Writes MCAP records to `stream` (a binary stream, left open), starting with the magic
    and the Header at once.

    Not thread-safe: its owner serialises calls (LogWriter holds a lock). Offsets in the file
    are counted from where `stream` stood when the writer was made.
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        profile: str = "",
        library: str = "pursuit",
        zstd_level: int = ZSTD_LEVEL,
    ) -> None:
        self._stream = stream
        try:
            self._offset = stream.tell()
        except (OSError, ValueError):  # a pipe: offsets from here
            self._offset = 0
        self._compress = zstandard.ZstdCompressor(level=zstd_level).compress
        self._data_crc = 0
        self._chunk = _Records()
        """The open chunk's records."""
        self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._index: dict[int, list[int]] = {}
        """Channel id -> [log time, offset in the chunk, log time, offset, ...] of the open
        chunk's messages, the channels in the order their first message came."""
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        """Messages per channel in the closed chunks, in the order of their first message."""
        self.message_count = 0
        """Messages added (the next one's sequence number, modulo 2**32)."""
        self.chunk_count = 0
        """Chunks written."""
        self._metadata_count = 0
        self._start_ns = self._end_ns = 0
        self.finished = False
        self._put(MAGIC + _record(_HEADER, _string(profile) + _string(library)))

    @property
    def offset(self) -> int:
        """Bytes written to the stream so far."""
        return self._offset

    @property
    def open_bytes(self) -> int:
        """Uncompressed bytes in the open chunk."""
        return self._chunk.size

    @property
    def open_messages(self) -> int:
        """Messages in the open chunk."""
        return self._chunk_messages

    def channel_message_counts(self) -> dict[int, int]:
        """Messages per channel id so far (channels without messages left out)."""
        counts = dict(self._counts)
        for channel_id, entries in self._index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(entries) // 2
        return counts

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A Schema record in the open chunk; returns its id."""
        schema_id = len(self._schemas) + 1
        if schema_id > MAX_ID:
            raise LogError(f"a log holds at most {MAX_ID} schemas")
        record = _record(
            _SCHEMA,
            struct.pack("<H", schema_id)
            + _string(name)
            + _string(encoding)
            + struct.pack("<I", len(data))
            + data,
        )
        self._schemas.append(record)
        self._chunk.append(record)
        return schema_id

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]
    ) -> int:
        """A Channel record in the open chunk (`schema_id` 0: schemaless); returns its id."""
        channel_id = len(self._channels) + 1
        if channel_id > MAX_ID:
            raise LogError(f"a log holds at most {MAX_ID} channels")
        record = _record(
            _CHANNEL,
            struct.pack("<HH", channel_id, schema_id)
            + _string(topic)
            + _string(message_encoding)
            + _string_map(metadata),
        )
        self._channels.append(record)
        self._chunk.append(record)
        return channel_id

    def add_messages(
        self,
        messages: Iterable[tuple[str, bytes]],
        log_time_ns: int,
        publish_time_ns: int,
        channels: Mapping[str, int],
        new_channel: Callable[[str], int],
        chunk_size: int,
    ) -> None:
        """Message records of (topic, data) pairs into the open chunk, all with these times
        (u64 ns, not checked here), sequence numbers counting on from `message_count`.
        `channels` maps a topic to its channel id; a topic missing there gets one from
        `new_channel(topic)` (which adds its records). The chunk is closed after any message
        that brings it to `chunk_size` uncompressed bytes or more."""
        records = self._chunk
        size = records.size
        """the open chunk's size with the records in `parts`"""
        parts: list[bytes | bytearray | memoryview] = []
        """records not yet in the chunk's buffer: one join and one copy a call (a copy per
        message into the buffer costs twice as much)"""
        index = self._index
        pack = _MESSAGE_HEAD.pack
        head = _MESSAGE_HEAD.size
        sequence = self.message_count
        added = 0
        try:
            for topic, data in messages:
                channel_id = channels.get(topic)
                if channel_id is None:
                    records.append(b"".join(parts))  # the channel's records after them
                    parts.clear()
                    channel_id = new_channel(topic)
                    size = records.size
                if type(data) is not bytes and not isinstance(data, bytearray | memoryview):
                    raise LogError(f"{topic}: a payload is bytes, not {type(data).__name__}")
                n = len(data)
                parts.append(
                    pack(
                        _MESSAGE,
                        _MESSAGE_FIELDS + n,
                        channel_id,
                        sequence & 0xFFFFFFFF,
                        log_time_ns,
                        publish_time_ns,
                    )
                )
                parts.append(data)
                entries = index.get(channel_id)
                if entries is None:
                    entries = index[channel_id] = []
                entries += (log_time_ns, size)
                size += head + n
                sequence += 1
                added += 1
                if size >= chunk_size:
                    records.append(b"".join(parts))
                    parts.clear()
                    self._note_times(added, log_time_ns)
                    added = 0
                    self.message_count = sequence
                    self.close_chunk()  # empties the chunk and the index in place
                    size = records.size
        finally:
            if parts:
                records.append(b"".join(parts))
            self._note_times(added, log_time_ns)
            self.message_count = sequence

    def _note_times(self, added: int, log_time_ns: int) -> None:
        """`added` messages of log time `log_time_ns` went into the open chunk."""
        if not added:
            return
        if self._chunk_messages:
            self._chunk_start_ns = min(self._chunk_start_ns, log_time_ns)
            self._chunk_end_ns = max(self._chunk_end_ns, log_time_ns)
        else:
            self._chunk_start_ns = self._chunk_end_ns = log_time_ns
        # message_count does not count these yet
        first = self.message_count == 0
        self._start_ns = log_time_ns if first else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        self._chunk_messages += added

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record, written out now (ahead of the open chunk)."""
        record = _record(_METADATA, _string(name) + _string_map(data))
        index = struct.pack("<QQ", self._offset, len(record)) + _string(name)
        self._metadata_indexes.append(_record(_METADATA_INDEX, index))
        self._metadata_count += 1
        self._put(record)

    def close_chunk(self) -> bool:
        """Write the open chunk and its message indexes out; True if it did. A chunk without
        messages stays open (its schema and channel records go out with the next one)."""
        if not self._chunk_messages:
            return False
        with self._chunk.view() as records:
            compressed = self._compress(records)
            size, crc = len(records), crc32(records)
        compression = _ZSTD
        body_length = 8 + 8 + 8 + 4 + len(compression) + 8 + len(compressed)
        head = _CHUNK_HEAD.pack(
            _CHUNK, body_length, self._chunk_start_ns, self._chunk_end_ns, size, crc
        )
        chunk_offset = self._offset
        chunk_record = b"".join([head, compression, struct.pack("<Q", len(compressed)), compressed])
        index_offset = chunk_offset + len(chunk_record)
        offsets: list[tuple[int, int]] = []
        message_indexes: list[bytes] = []
        at = index_offset
        counts = self._counts
        for channel_id, entries in self._index.items():
            n = len(entries)
            record = struct.pack(
                f"<BQHI{n}Q", _MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n, *entries
            )
            offsets.append((channel_id, at))
            message_indexes.append(record)
            at += len(record)
            counts[channel_id] = counts.get(channel_id, 0) + n // 2
        self._chunk_indexes.append(
            _record(
                _CHUNK_INDEX,
                struct.pack(
                    "<QQQQ",
                    self._chunk_start_ns,
                    self._chunk_end_ns,
                    chunk_offset,
                    len(chunk_record),
                )
                + _id_map(offsets)
                + struct.pack("<Q", at - index_offset)
                + compression
                + struct.pack("<QQ", len(compressed), size),
            )
        )
        self._put(chunk_record)
        self._put(b"".join(message_indexes))
        self.chunk_count += 1
        # Emptied in place: add_messages holds both while it fills them.
        self._chunk.size = 0
        self._index.clear()
        self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        return True

    def finish(self) -> None:
        """Close the open chunk; write DataEnd, the summary, the Footer and the magic. The
        stream is left open (and not flushed)."""
        if self.finished:
            return
        self.close_chunk()
        self.finished = True
        data_crc = self._data_crc
        self._put(_record(_DATA_END, struct.pack("<I", data_crc)))
        summary_start = self._offset
        groups: list[tuple[int, bytes]] = [
            (_SCHEMA, b"".join(self._schemas)),
            (_CHANNEL, b"".join(self._channels)),
            (_STATISTICS, self._statistics()),
            (_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (_METADATA_INDEX, b"".join(self._metadata_indexes)),
        ]
        offsets = []
        at = summary_start
        for opcode, group in groups:
            offsets.append(_record(_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, at, len(group))))
            at += len(group)
        summary = b"".join(group for _, group in groups) + b"".join(offsets)
        footer_head = _FOOTER_FIELDS.pack(_FOOTER, 8 + 8 + 4, summary_start, at)
        summary_crc = crc32(footer_head, crc32(summary))
        self._put(summary + footer_head + struct.pack("<I", summary_crc) + MAGIC)

    def _statistics(self) -> bytes:
        counts = self.channel_message_counts()
        return _record(
            _STATISTICS,
            struct.pack(
                "<QHIIIIQQ",
                self.message_count,
                len(self._schemas),
                len(self._channels),
                0,  # attachments
                self._metadata_count,
                self.chunk_count,
                self._start_ns,
                self._end_ns,
            )
            + _id_map(counts.items()),
        )

    def _put(self, data: bytes) -> None:
        """Write bytes of the data section (or, after DataEnd, of the summary)."""
        self._stream.write(data)
        self._offset += len(data)
        if not self.finished:
            self._data_crc = crc32(data, self._data_crc)
