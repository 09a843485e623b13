"""JSON codec and JSON Schemas of the wire messages (docs/INTERFACES.md §1, §5)."""

from __future__ import annotations

import json
from functools import cache
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from pursuit_msgs import keys
from pursuit_msgs.errors import DecodeError, NonFiniteError, OversizedError
from pursuit_msgs.models import (
    AgentStatus,
    CommandBatch,
    Event,
    HostObservation,
    Map,
    Observation,
    VelocityCommand,
    WorldState,
)

ENCODING = "application/json"
"""zenoh encoding of every payload."""

MAX_ROBOTS = 1000
"""The largest world the byte limits below are sized for."""

MAX_PAYLOAD_BYTES = 512 * 1024
"""The largest payload of any message, bytes. The largest legitimate ones grow with the robots:
at `MAX_ROBOTS` a WorldState is 135 KB (swarm-1000) and 245 KB at worst (64-character ids,
every float printed with 17 digits); an Observation that sees every other robot is as large;
swarm-1000's Map is 106 KB (tests/unit/runtime/test_limits.py). 512 KiB leaves that worst case
twice its size. zenoh's own limit (services/runtime/zenoh_config.py) is set just above it, so the
router drops a larger message before it holds it whole."""

MAX_BYTES: dict[type[BaseModel], int] = {
    Map: MAX_PAYLOAD_BYTES,
    WorldState: MAX_PAYLOAD_BYTES,
    Observation: MAX_PAYLOAD_BYTES,
    VelocityCommand: 1024,  # about 110 bytes; 64-character id and long floats: 250
    AgentStatus: 64 * 1024,  # blocked sectors: at most one per obstacle, about 60 bytes each
    Event: 16 * 1024,  # details are cut to a few hundred characters
    # A host's messages: the world splits a larger one into several (services/convert.py
    # `host_observations`, `command_batches`); 1000 commands of a host are 110 KB (250 KB at
    # worst).
    HostObservation: MAX_PAYLOAD_BYTES,
    CommandBatch: MAX_PAYLOAD_BYTES,
}
"""Byte limit of each message type's payload: a receiver drops a larger one unread."""

M = TypeVar("M", bound=BaseModel)

MODEL_BY_KIND: dict[str, type[BaseModel]] = {
    "map": Map,
    "state": WorldState,
    "events": Event,
    "notices": Event,
    "obs": Observation,
    "cmd": VelocityCommand,
    "status": AgentStatus,
    "host_obs": HostObservation,
    "host_cmd": CommandBatch,
}


def encode(message: BaseModel) -> bytes:
    """UTF-8 JSON of a message."""
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes | bytearray | memoryview | str) -> M:
    """Parse and validate `payload` as `model`; raise DecodeError with the first problem."""
    if isinstance(payload, str):
        payload = payload.encode()
    limit = max_bytes(model)
    if len(payload) > limit:
        raise OversizedError(model.__name__, len(payload), limit)
    try:
        return model.model_validate_json(bytes(payload))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "payload"
        error = NonFiniteError if first.get("type") == "finite_number" else DecodeError
        raise error(model.__name__, f"{where}: {first.get('msg', 'invalid')}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise DecodeError(model.__name__, str(exc)) from None


def max_bytes(model: type[BaseModel]) -> int:
    """The byte limit of `model`'s payloads (`MAX_PAYLOAD_BYTES` for any other model)."""
    limit = MAX_BYTES.get(model)
    if limit is not None:
        return limit
    for kind, limit in MAX_BYTES.items():
        if issubclass(model, kind):
            return limit
    return MAX_PAYLOAD_BYTES


def max_bytes_for_key(key: str) -> int:
    """The byte limit of payloads on `key` (`MAX_PAYLOAD_BYTES` for keys of no known type)."""
    model = model_for_key(key)
    return MAX_PAYLOAD_BYTES if model is None else max_bytes(model)


def model_for_key(key: str) -> type[BaseModel] | None:
    """The message type carried on `key`, or None for keys outside docs/INTERFACES.md §1."""
    kind = keys.topic_kind(key)
    return MODEL_BY_KIND.get(kind) if kind else None


@cache
def json_schema(model: type[BaseModel]) -> dict[str, Any]:
    """JSON Schema of a model: `"type": "object"` with internal `$defs` references only."""
    schema = model.model_json_schema()
    schema.setdefault("type", "object")
    return schema


def json_schema_bytes(model: type[BaseModel]) -> bytes:
    return json.dumps(json_schema(model), sort_keys=True).encode()
