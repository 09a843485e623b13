"""Recovery of a damaged or unfinalized log (`pursuit log recover`): copy every complete chunk
of it into a new, finalized log, and say what was lost.

The source is read by one sequential pass (`services.log.reader.RecordScan`, over mcap's
`StreamReader`), so a file whose writer was killed, or whose end was cut or damaged, yields
every schema, channel, metadata record and message up to its first unusable record; a chunk is
kept whole or not at all.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import IO

from mcap.records import Channel, Chunk, Message, Metadata, Schema

from services.log.profile import TopicSchema
from services.log.reader import LogReader
from services.log.writer import DEFAULT_CHUNK_SIZE, LogWriter

RECOVER_METADATA_NAME = "pursuit.recover"
"""Name of the metadata record `recover` adds: source, reason, kept_messages, lost_bytes."""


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
    `src` into a new, finalized log `dst` (`chunk_size` in uncompressed bytes), stopping at the
    first damaged or missing record."""
    with LogReader(src) as reader:
        summary = reader.summary_info()
        scan = reader.scan()
        schemas: dict[int, Schema] = {}
        topics: dict[int, str] = {}
        kept = chunks = 0
        # The copy is not written live: no chunk needs closing by age.
        with LogWriter(dst, chunk_size=chunk_size, max_chunk_age_s=1e9) as writer:
            for record in scan.records():
                if isinstance(record, Message):
                    topic = topics.get(record.channel_id)
                    if topic is not None:
                        writer.write(topic, record.data, record.log_time, record.publish_time)
                        kept += 1
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    topics[record.id] = record.topic
                    if not writer.has_topic(record.topic):
                        schema = schemas.get(record.schema_id)
                        writer.register_topic(
                            record.topic,
                            TopicSchema(schema.name, schema.encoding, schema.data)
                            if schema
                            else None,
                            message_encoding=record.message_encoding,
                            metadata=record.metadata,
                        )
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, record.metadata)
                elif isinstance(record, Chunk):
                    chunks += 1
            data_end = scan.good_end if scan.data_end_seen else reader.size_bytes
            lost_bytes = 0 if scan.stop_reason is None else max(0, data_end - scan.good_end)
            reason = scan.stop_reason or "complete"
            writer.add_metadata(
                RECOVER_METADATA_NAME,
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
