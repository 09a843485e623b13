"""Fast read-only decoding of the messages read once per robot per tick: the Observation (by
the agents) and the VelocityCommand (by the world).

The pydantic models in `pursuit_msgs.models` define the messages and their JSON Schemas. An
agent host decodes one Observation per robot per tick, and pydantic's validation of a model
tree was the largest share of that; here the same message decodes into frozen msgspec
structs with the same field names, defaults and bounds (`ObservationView`, `CommandView`),
several times faster. Anything the fast decoder does not take is handed to the pydantic
model, which has the last word: what it accepts is accepted (converted to the view), and what
it rejects is rejected with its error. So a view accepts exactly what its model accepts, with
the same values (tested against the models on hostile and sound payloads).
"""

from __future__ import annotations

from typing import Annotated, Literal, TypeVar

import msgspec
from pydantic import BaseModel

from pursuit_msgs.codec import decode, max_bytes
from pursuit_msgs.models import ROBOT_ID_PATTERN, Observation, VelocityCommand

NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]
_ROBOT_ID = ROBOT_ID_PATTERN.removesuffix("$") + r"\Z"
"""The model's pattern for Python's `re` (whose `$` also matches before a final newline)."""


class PoseView(msgspec.Struct, frozen=True, kw_only=True):
    x: float
    y: float
    theta: float = 0.0


class TwistView(msgspec.Struct, frozen=True, kw_only=True):
    v: float = 0.0
    w: float = 0.0


class BodyView(msgspec.Struct, frozen=True, kw_only=True):
    id: str
    pose: PoseView
    twist: TwistView = msgspec.field(default_factory=TwistView)
    radius: NonNegative = 0.0


class CircleView(msgspec.Struct, frozen=True, kw_only=True):
    kind: Literal["circle"] = "circle"
    id: str
    x: float
    y: float
    radius: NonNegative


class ObservationView(msgspec.Struct, frozen=True, kw_only=True):
    """`models.Observation` as msgspec decodes it: same fields, units and bounds."""

    tick: Annotated[int, msgspec.Meta(ge=0, lt=2**53)]
    stamp: NonNegative
    robot: BodyView
    goal: BodyView
    obstacles: list[CircleView] = msgspec.field(default_factory=list)
    neighbors: list[BodyView] = msgspec.field(default_factory=list)


class CommandView(msgspec.Struct, frozen=True, kw_only=True):
    """`models.VelocityCommand` as msgspec decodes it."""

    robot_id: Annotated[str, msgspec.Meta(pattern=_ROBOT_ID)]
    tick: Annotated[int, msgspec.Meta(ge=0, lt=2**53)]
    stamp: NonNegative
    v: float
    w: float


V = TypeVar("V", bound=msgspec.Struct)

_OBSERVATIONS = msgspec.json.Decoder(ObservationView)
_COMMANDS = msgspec.json.Decoder(CommandView)


def _decode(
    decoder: msgspec.json.Decoder[V], view: type[V], model: type[BaseModel], payload: bytes
) -> V:
    if len(payload) <= max_bytes(model):  # a larger one is the model's to refuse, as oversized
        try:
            return decoder.decode(payload)
        except (msgspec.ValidationError, msgspec.DecodeError):
            pass
    # The model decides (it coerces what msgspec's strict types refuse, e.g. 5.0 for a tick,
    # and names the reason of a rejection: DecodeError and its categories).
    return msgspec.convert(decode(model, payload).model_dump(), view)


def decode_command(payload: bytes) -> CommandView:
    """Parse and validate a VelocityCommand; raise DecodeError (of the model's category)."""
    return _decode(_COMMANDS, CommandView, VelocityCommand, payload)


def decode_observation(payload: bytes) -> ObservationView:
    """Parse and validate an Observation; raise DecodeError (of the model's category).

    msgspec rejects NaN and infinities (no JSON literal, and a number that overflows a
    double is out of range), so every float of the view is finite."""
    return _decode(_OBSERVATIONS, ObservationView, Observation, payload)
