"""Writing pursuit logs: `LogWriter` (one MCAP file whose open chunk is closed by age) and
`SplitLogWriter` (a series of complete files, split by size or duration).

The layout is the pursuit profile (docs/INTERFACES.md §5, `services.log.profile`): one `json`
channel per key expression, `jsonschema` schemas, zstd chunks, metadata records, no
attachments. The records are packed by `services.log.mcap_writer.McapWriter` (the bytes mcap's
own `Writer` writes for the same calls, at a fraction of its cost per message).

A chunk is closed once it holds `chunk_size` uncompressed bytes, or once it is
`max_chunk_age_s` old (checked on each write and by `flush_due()`, which the owner calls from
its idle loop), and handed to the OS at once. A killed writer thus loses at most
`max_chunk_age_s` plus the owner's polling period.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO, Any

from pydantic import BaseModel

from pursuit_msgs import codec
from services.log.errors import LogError
from services.log.mcap_writer import McapWriter
from services.log.profile import (
    MESSAGE_ENCODING,
    METADATA_NAME,
    TopicSchema,
    check_times,
    publish_time_for,
    schema_for_topic,
)

DEFAULT_CHUNK_SIZE = 1 << 20
"""Uncompressed bytes per chunk before it is closed for size (1 MiB, mcap's default)."""

ZSTD_LEVEL = 1
"""The chunks' zstd level. On a swarm-chase log's chunks level 1 compresses at 1.6x the speed
of mcap's level 3 and to a smaller file (9.9 % of the raw bytes against 10.7 %)."""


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
        self._writer = McapWriter(
            self._stream, profile="", library="pursuit", zstd_level=ZSTD_LEVEL
        )
        self._channels: dict[str, int] = {}
        self._schemas: dict[TopicSchema, int] = {}
        self._open_since: float | None = None
        """Clock time of the open chunk's first message (None: no message in it)."""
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
    def message_count(self) -> int:
        return self._writer.message_count

    @property
    def chunk_count(self) -> int:
        """Chunks written (the last one by `finish`)."""
        return self._writer.chunk_count

    @property
    def channel_counts(self) -> dict[str, int]:
        """Messages written per topic (every registered topic, 0 for those without any)."""
        with self._lock:
            counts = self._writer.channel_message_counts()
            return {topic: counts.get(i, 0) for topic, i in self._channels.items()}

    def has_topic(self, topic: str) -> bool:
        """True once `topic` has a channel in this log."""
        return topic in self._channels

    @property
    def bytes_written(self) -> int:
        """Bytes in the output so far plus the uncompressed bytes of the open chunk."""
        with self._lock:
            return self._writer.offset + self._writer.open_bytes

    def register_topic(
        self,
        topic: str,
        schema: TopicSchema | None,
        *,
        message_encoding: str = MESSAGE_ENCODING,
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
                    schema_id = self._writer.add_schema(schema.name, schema.encoding, schema.data)
                    self._schemas[schema] = schema_id
            channel_id = self._writer.add_channel(
                topic, message_encoding, schema_id, dict(metadata or {})
            )
            self._channels[topic] = channel_id
            return channel_id

    def _new_topic(self, topic: str) -> int:
        return self.register_topic(topic, schema_for_topic(topic))

    def write(self, topic: str, payload: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one message (UTF-8 JSON bytes) to `topic`'s channel, creating it on first use.
        Times are int nanoseconds (see the module docstring)."""
        problem = check_times(topic, log_time_ns, publish_time_ns)
        if problem is not None:
            raise LogError(problem)
        self.write_many(((topic, payload),), log_time_ns, publish_time_ns)

    def write_many(
        self, messages: Iterable[tuple[str, bytes]], log_time_ns: int, publish_time_ns: int
    ) -> None:
        """`write(topic, payload, log_time_ns, publish_time_ns)` for each (topic, payload) in
        order: the same records and the same chunks, with the times checked, the lock taken
        and the clock read once for all of them (a headless run's tick is one call)."""
        problem = check_times("messages", log_time_ns, publish_time_ns)
        if problem is not None:
            raise LogError(problem)
        with self._lock:
            self._check_open()
            writer = self._writer
            now = self._clock()
            since = self._open_since
            pending: Iterable[tuple[str, bytes]] = messages
            if since is not None and now - since >= self._max_age:
                # One by one, the first write would find the chunk too old and close it after
                # adding its message; every later one in this call starts a chunk at `now`.
                pending = iter(messages)
                first = next(pending, None)
                if first is None:
                    return
                self._add((first,), log_time_ns, publish_time_ns)
                self._close_chunk()
            closed = writer.chunk_count
            self._add(pending, log_time_ns, publish_time_ns)
            if writer.chunk_count != closed:  # closed for size: the open chunk is new
                self._open_since = now if writer.open_messages else None
                self._handed_over()
            elif writer.open_messages and self._open_since is None:
                self._open_since = now

    def _add(
        self, messages: Iterable[tuple[str, bytes]], log_time_ns: int, publish_time_ns: int
    ) -> None:
        self._writer.add_messages(
            messages,
            log_time_ns,
            publish_time_ns,
            self._channels,
            self._new_topic,
            self._chunk_size,
        )

    def write_model(
        self,
        topic: str,
        message: BaseModel,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Encode and write a wire message; the publish time defaults to its `stamp`, else the
        log time (`profile.publish_time_for`)."""
        if publish_time_ns is None:
            publish_time_ns = publish_time_for(message, log_time_ns)
        self.write(topic, codec.encode(message), log_time_ns, publish_time_ns)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record (string keys and values) now."""
        with self._lock:
            self._check_open()
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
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
            self._finished = True
            self._open_since = None
            try:
                self._writer.finish()
                self._stream.flush()
                self._sync()
            finally:
                if self._owns_stream:
                    self._stream.close()

    def _close_chunk(self) -> None:
        # A chunk without messages stays open (its channel records go into the next one).
        self._writer.close_chunk()
        self._open_since = None
        self._handed_over()

    def _handed_over(self) -> None:
        """Closed chunks go to the OS (and to the disk with fsync) at once."""
        self._stream.flush()
        self._sync()

    def _sync(self) -> None:
        if self._fsync and self._owns_stream:
            os.fsync(self._stream.fileno())

    def _check_open(self) -> None:
        if self._finished:
            raise LogError("the log is finished; no more records can be written")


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
        """Bytes of every part so far (the open part's as `LogWriter.bytes_written`)."""
        if self._writer.finished:  # already added by finish_part
            return self.bytes_before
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
        if not self._writer.has_topic(topic):
            self._writer.register_topic(topic, schema)

    def write(self, topic: str, payload: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if self.split and self._due():
            self.finish_part()
            self._open()
        writer = self._writer
        if not writer.has_topic(topic) and topic in self._schemas:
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
