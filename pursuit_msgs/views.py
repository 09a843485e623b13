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

An agent host's HostObservation decodes whole into tables (`HostObservationView`, its
columns ready for numpy); `observations_in` gives each robot's Observation from it. A
CommandBatch decodes item by item (`decode_command_batch`): a bad item is rejected alone,
with its model's reason, and the others are kept.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Annotated, Literal, NamedTuple, TypeVar

import msgspec
from pydantic import BaseModel

from pursuit_msgs.codec import decode, max_bytes
from pursuit_msgs.errors import DecodeError
from pursuit_msgs.models import (
    ROBOT_ID_PATTERN,
    CommandBatch,
    HostObservation,
    Observation,
    VelocityCommand,
    expand_observations,
)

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


_ROBOT_IDS = re.compile(f"(?:{ROBOT_ID_PATTERN.removeprefix('^').removesuffix('$')}\n)*")
"""Robot ids (`ROBOT_ID_PATTERN`), each followed by a newline: a table's ids checked in one
match, not one constraint per id"""


class BodyTableView(msgspec.Struct, frozen=True, kw_only=True):
    """`models.BodyTable` as msgspec decodes it."""

    id: list[str]
    x: list[float]
    y: list[float]
    theta: list[float]
    v: list[float]
    w: list[float]
    radius: list[float]

    def __post_init__(self) -> None:
        n = len(self.id)
        if not (
            len(self.x) == len(self.y) == len(self.theta) == n
            and len(self.v) == len(self.w) == len(self.radius) == n
        ):
            raise ValueError("columns of unequal lengths")
        joined = "".join([i + "\n" for i in self.id])
        if joined.count("\n") != n or not _ROBOT_IDS.fullmatch(joined):
            raise ValueError("a robot id not of the pattern")
        if len(set(self.id)) != n:
            raise ValueError("a body twice")
        if min(self.radius, default=0.0) < 0.0:
            raise ValueError("a negative radius")


class CircleTableView(msgspec.Struct, frozen=True, kw_only=True):
    """`models.CircleTable` as msgspec decodes it."""

    id: list[str]
    x: list[float]
    y: list[float]
    radius: list[float]

    def __post_init__(self) -> None:
        if not len(self.x) == len(self.y) == len(self.radius) == len(self.id):
            raise ValueError("columns of unequal lengths")
        if len(set(self.id)) != len(self.id):
            raise ValueError("an obstacle twice")
        if min(self.radius, default=0.0) < 0.0:
            raise ValueError("a negative radius")


class HostObservationView(msgspec.Struct, frozen=True, kw_only=True):
    """`models.HostObservation` as msgspec decodes it: same fields, units and checks."""

    tick: Annotated[int, msgspec.Meta(ge=0, lt=2**53)]
    stamp: NonNegative
    bodies: BodyTableView
    goal_x: list[float]
    goal_y: list[float]
    goal_speed: float
    goal_heading: float
    obstacles: CircleTableView
    sensed_robots: list[list[int]]
    sensed_obstacles: list[list[int]]

    def __post_init__(self) -> None:
        m = len(self.sensed_robots)
        bodies, obstacles = len(self.bodies.id), len(self.obstacles.id)
        if not (len(self.sensed_obstacles) == len(self.goal_x) == len(self.goal_y) == m):
            raise ValueError("columns of unequal lengths")
        if m > bodies:
            raise ValueError("more observed robots than bodies")
        for rows, limit in ((self.sensed_robots, bodies), (self.sensed_obstacles, obstacles)):
            filled = list(filter(None, rows))
            if min(map(min, filled), default=0) < 0 or max(map(max, filled), default=-1) >= limit:
                raise ValueError("a sensed row outside the table")
        if any(k in row for k, row in enumerate(self.sensed_robots)):
            raise ValueError("an observed robot senses itself")

    @property
    def observed(self) -> list[str]:
        """The observed robots' ids, in row order."""
        return self.bodies.id[: len(self.sensed_robots)]


class _CommandBatchView(msgspec.Struct, frozen=True):
    commands: list[CommandView]


class _CommandItems(msgspec.Struct, frozen=True):
    """A batch split into its items, each left undecoded."""

    commands: list[msgspec.Raw]


class _Named(msgspec.Struct, frozen=True):
    robot_id: str


class BadItem(NamedTuple):
    """An item of a batch that its model rejects."""

    error: DecodeError
    robot_id: str | None
    """the robot it names, when that much of it reads"""


V = TypeVar("V", bound=msgspec.Struct)

_OBSERVATIONS = msgspec.json.Decoder(ObservationView)
_COMMANDS = msgspec.json.Decoder(CommandView)
_HOST_OBSERVATION = msgspec.json.Decoder(HostObservationView)
_COMMAND_BATCH = msgspec.json.Decoder(_CommandBatchView)
_COMMAND_ITEMS = msgspec.json.Decoder(_CommandItems)
_NAMED = msgspec.json.Decoder(_Named)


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


def decode_command_batch(payload: bytes) -> list[CommandView | BadItem]:
    """The commands of a CommandBatch, each a view or the BadItem that rejects it alone;
    raise DecodeError (the model's category) when the batch itself is not one (not JSON, no
    `commands` list, oversized)."""
    if len(payload) <= max_bytes(CommandBatch):
        try:
            return list(_COMMAND_BATCH.decode(payload).commands)
        except (msgspec.ValidationError, msgspec.DecodeError):
            pass
    items = _items(_COMMAND_ITEMS, CommandBatch, payload).commands
    return _one_by_one(items, decode_command, _named_robot)


def decode_host_observation(payload: bytes) -> HostObservationView:
    """Parse and validate a HostObservation; raise DecodeError (of the model's category)."""
    return _decode(_HOST_OBSERVATION, HostObservationView, HostObservation, payload)


def observations_in(host: HostObservationView) -> list[ObservationView]:
    """The Observation of each robot observed in `host`, in row order: the same fields and
    floats as the world's Observation of that robot (tested)."""
    return expand_observations(
        host,
        body=BodyView,
        pose=PoseView,
        twist=TwistView,
        circle=CircleView,
        observation=ObservationView,
    )


def _one_by_one(
    items: list[msgspec.Raw],
    decode_item: Callable[[bytes], V],
    robot_of: Callable[[msgspec.Raw], str | None],
) -> list[V | BadItem]:
    """Each item decoded alone: its view, or the BadItem naming the robot it names."""
    out: list[V | BadItem] = []
    for item in items:
        try:
            out.append(decode_item(bytes(item)))
        except DecodeError as exc:
            out.append(BadItem(exc, robot_of(item)))
    return out


def _named_robot(item: msgspec.Raw) -> str | None:
    try:
        return _NAMED.decode(item).robot_id
    except (msgspec.ValidationError, msgspec.DecodeError):
        return None


def _items(
    decoder: msgspec.json.Decoder[_CommandItems], model: type[BaseModel], payload: bytes
) -> _CommandItems:
    """The batch's items undecoded; when it does not split, the model rejects it (its reason),
    or, if the model takes it after all, the model's items re-encoded."""
    if len(payload) <= max_bytes(model):
        try:
            return decoder.decode(payload)
        except (msgspec.ValidationError, msgspec.DecodeError):
            pass
    return decoder.decode(decode(model, payload).model_dump_json().encode())
