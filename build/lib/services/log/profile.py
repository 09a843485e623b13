"""The pursuit profile of MCAP (docs/INTERFACES.md §5): which channels a log has, with which
schemas and times.

- One channel per key expression: the topic is the key, the message encoding `json` (UTF-8
  JSON bytes of the wire model, `pursuit_msgs.codec`).
- A topic that carries a wire model (the keys of docs/INTERFACES.md §1) gets a schema named
  `pursuit_msgs.<Model>` of encoding `jsonschema`: the pydantic model's JSON Schema. Any other
  topic is schemaless unless its writer registers a schema itself (the Foxglove scene does).
- Times are int nanoseconds in [0, 2**64): log time = when the message was received (Unix
  epoch; a headless run uses the sim stamp), publish time = the message's own `stamp`
  (simulated seconds since the world's start) in ns, or the log time when it has no stamp.
- A metadata record named `pursuit` holds what the writer was given about the run.
"""

from __future__ import annotations

import json
from typing import Any, NamedTuple

from mcap.well_known import MessageEncoding, SchemaEncoding
from pydantic import BaseModel

from pursuit_msgs import codec
from pursuit_msgs.errors import DecodeError

METADATA_NAME = "pursuit"
"""Name of the metadata record a LogWriter writes from its `metadata` argument."""

MESSAGE_ENCODING = MessageEncoding.JSON
"""The message encoding of every pursuit channel."""

MAX_TIME_NS = 2**64 - 1
"""The largest MCAP time (times are unsigned 64-bit nanoseconds)."""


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


def stamp_ns(stamp_s: float) -> int:
    """Seconds (a message's `stamp`) to MCAP nanoseconds (negative stamps clamp to 0)."""
    return max(0, round(stamp_s * 1e9))


def publish_time_for(message: BaseModel, log_time_ns: int) -> int:
    """A message's publish time: its `stamp` in ns, else its log time (ns)."""
    stamp = getattr(message, "stamp", None)
    return stamp_ns(stamp) if isinstance(stamp, float) else log_time_ns


def check_times(topic: str, log_time_ns: int, publish_time_ns: int) -> str | None:
    """Why these times cannot be stored (they must be in [0, 2**64) ns), or None."""
    if 0 <= log_time_ns <= MAX_TIME_NS and 0 <= publish_time_ns <= MAX_TIME_NS:
        return None
    return (
        f"{topic}: times must be in [0, 2**64) ns, got log {log_time_ns}, publish {publish_time_ns}"
    )


def decode_payload(topic: str, data: bytes) -> Any:
    """The pydantic model for a key of docs/INTERFACES.md §1, else the parsed JSON. Raises
    DecodeError."""
    model = codec.model_for_key(topic)
    if model is not None:
        return codec.decode(model, data)
    try:
        return json.loads(data)
    except ValueError as exc:
        raise DecodeError(topic, str(exc)) from None


def schema_of(schema_encoding: str, schema: bytes) -> dict[str, Any] | None:
    """A channel's parsed JSON Schema, or None when it has no `jsonschema` schema."""
    if schema_encoding == SchemaEncoding.JSONSchema and schema:
        parsed: dict[str, Any] = json.loads(schema)
        return parsed
    return None
