"""JSON codec and JSON Schemas of the wire messages (docs/INTERFACES.md §1, §5)."""

from __future__ import annotations

import json
from functools import cache
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from pursuit_msgs import keys
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import (
    AgentStatus,
    Event,
    Map,
    Observation,
    VelocityCommand,
    WorldState,
)

ENCODING = "application/json"
"""zenoh encoding of every payload."""

MAX_PAYLOAD_BYTES = 1 << 20
"""Payloads larger than this are rejected before parsing (a world map of 1 MiB is plenty)."""

M = TypeVar("M", bound=BaseModel)

MODEL_BY_KIND: dict[str, type[BaseModel]] = {
    "map": Map,
    "state": WorldState,
    "events": Event,
    "obs": Observation,
    "cmd": VelocityCommand,
    "status": AgentStatus,
}


def encode(message: BaseModel) -> bytes:
    """UTF-8 JSON of a message."""
    return message.model_dump_json().encode()


def decode(model: type[M], payload: bytes | bytearray | memoryview | str) -> M:
    """Parse and validate `payload` as `model`; raise DecodeError with the first problem."""
    if isinstance(payload, str):
        payload = payload.encode()
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise DecodeError(model.__name__, f"payload of {len(payload)} bytes is over the limit")
    try:
        return model.model_validate_json(bytes(payload))
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ())) or "payload"
        raise DecodeError(model.__name__, f"{where}: {first.get('msg', 'invalid')}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise DecodeError(model.__name__, str(exc)) from None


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
