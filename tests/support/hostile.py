"""Hypothesis strategies for hostile payloads: what a broken or malicious peer may put on the
pursuit keys. Each example knows the rejection reason the receiver must count it under."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hypothesis import strategies as st

NON_FINITE_LITERALS = ("NaN", "Infinity", "-Infinity", "1e999", "-1e999")
"""As they appear in JSON text: Python's json writes the first three, 1e999 overflows."""

WRONG_TYPES: tuple[Any, ...] = (None, [], {}, [1, 2], {"a": 1}, 3.5, True)
"""Values no string field accepts (3.5 and true are wrong for a robot id, not for a speed)."""
NOT_NUMBERS: tuple[Any, ...] = (None, [], {}, [1, 2], {"a": 1}, "fast", "", "1,5")
"""Values no lax numeric field accepts (pydantic coerces "5" to 5 and true to 1.0)."""
BAD_IDS: tuple[Any, ...] = (*WRONG_TYPES, "", "r0/../x", "a b", "x" * 65, "r*", "$r")

ID_CHUNK = st.from_regex(r"\A[A-Za-z0-9_\-]{1,24}\Z")

HUGE = st.one_of(
    st.floats(min_value=1.1e6, max_value=1.7e308),
    st.floats(min_value=-1.7e308, max_value=-1.1e6),
)


@dataclass(frozen=True)
class Hostile:
    """One payload for the key of robot `robot` (`build(tick)` fills in the current tick)."""

    reason: str
    """what the receiver must count it as ('accepted' for a valid, if extreme, message)"""
    robot: str
    build: Callable[[int], bytes]


def _text_with(fields: dict[str, Any], field: str, literal: str) -> bytes:
    """`fields` as JSON with `field`'s value written as the raw `literal`."""
    marked = dict(fields, **{field: "@@LITERAL@@"})
    return json.dumps(marked).replace('"@@LITERAL@@"', literal).encode()


def _fixed(payload: bytes) -> Callable[[int], bytes]:
    return lambda _tick: payload


def command_fields(robot_id: str, tick: int, v: float = 0.5, w: float = 0.1) -> dict[str, Any]:
    return {"robot_id": robot_id, "tick": tick, "stamp": tick * 0.01, "v": v, "w": w}


def hostile_commands(target: str, other: str, known: frozenset[str]) -> st.SearchStrategy[Hostile]:
    """Commands for the robot `target` (whose only sender is the test), naming `other` when an
    id mismatch is wanted; `known` are the world's robot ids (never used as unknown ones)."""
    random_bytes = st.binary(max_size=400).map(lambda b: Hostile("invalid", target, _fixed(b)))
    not_objects = st.sampled_from(
        [b"", b"null", b"[]", b'"cmd"', b"123", b"{", b'{"robot_id": "r2"', b"\x00" * 64]
    ).map(lambda b: Hostile("invalid", target, _fixed(b)))

    vw = st.tuples(st.floats(-2.0, 2.0), st.floats(-4.0, 4.0))

    @st.composite
    def wrong_type(draw: st.DrawFn) -> Hostile:
        field = draw(st.sampled_from(["robot_id", "tick", "stamp", "v", "w"]))
        bad = {
            "robot_id": BAD_IDS,
            "tick": (*NOT_NUMBERS, 1.5, -1, 2**53, 2**64),
            "stamp": (*NOT_NUMBERS, -1.0, -1e-9),
        }.get(field, NOT_NUMBERS)
        value = draw(st.sampled_from(bad))
        drop = draw(st.booleans())
        fields = command_fields(target, 0, *draw(vw))
        if drop:
            del fields[field]
        else:
            fields[field] = value
        return Hostile("invalid", target, _fixed(json.dumps(fields).encode()))

    @st.composite
    def non_finite(draw: st.DrawFn) -> Hostile:
        field = draw(st.sampled_from(["v", "w", "stamp"]))
        literal = draw(st.sampled_from(NON_FINITE_LITERALS))
        v, w = draw(vw)
        return Hostile(
            "non_finite",
            target,
            lambda tick: _text_with(command_fields(target, tick, v, w), field, literal),
        )

    unknown = st.tuples(ID_CHUNK.filter(lambda rid: rid not in known), st.binary(max_size=64)).map(
        lambda pair: Hostile("unknown_robot", pair[0], _fixed(pair[1]))
    )
    mismatch = st.tuples(st.sampled_from([other, *sorted(known - {target})]), vw).map(
        lambda pair: Hostile(
            "wrong_robot",
            target,
            lambda tick: json.dumps(command_fields(pair[0], tick, *pair[1])).encode(),
        )
    )
    future = st.integers(min_value=2**40, max_value=2**53 - 1).map(
        lambda t: Hostile("future", target, _fixed(json.dumps(command_fields(target, t)).encode()))
    )
    stale = st.tuples(st.integers(min_value=0, max_value=200), vw).map(
        lambda t: Hostile(
            "stale", target, _fixed(json.dumps(command_fields(target, t[0], *t[1])).encode())
        )
    )
    huge = st.tuples(HUGE, HUGE).map(
        lambda vw: Hostile(
            "accepted",
            target,
            lambda tick: json.dumps(command_fields(target, tick, vw[0], vw[1])).encode(),
        )
    )
    return st.one_of(
        random_bytes, not_objects, wrong_type(), non_finite(), unknown, mismatch, future, stale,
        huge,
    )  # fmt: skip


def oversized(target: str, size: int) -> Hostile:
    """A syntactically valid command padded past the codec's size limit for commands."""
    padding = "x" * size

    def build(tick: int) -> bytes:
        return json.dumps({**command_fields(target, tick), "pad": padding}).encode()

    return Hostile("oversized", target, build)


def all_finite(values: list[float]) -> bool:
    return all(math.isfinite(v) for v in values)


# -- observations ----------------------------------------------------------------------------

OBS_PATHS: tuple[tuple[str | int, ...], ...] = (
    ("stamp",),
    ("robot", "pose", "x"),
    ("robot", "pose", "theta"),
    ("robot", "twist", "v"),
    ("goal", "pose", "y"),
    ("goal", "twist", "v"),
    ("obstacles", 0, "x"),
    ("obstacles", 0, "radius"),
    ("neighbors", 0, "pose", "y"),
    ("neighbors", 0, "radius"),
)
"""Numeric fields of an Observation (with one obstacle and one neighbour), as JSON paths."""
MISSING: tuple[tuple[str, ...], ...] = (
    ("tick",), ("robot",), ("goal",), ("robot", "pose"), ("goal", "pose", "x"),
)  # fmt: skip


def observation_fields(robot_id: str, tick: int, nudge: float = 0.0) -> dict[str, Any]:
    """A sound Observation as plain data: the robot closes in on a goal moving up, with one
    obstacle and one neighbour in sight (moved by `nudge` m, to vary hostile ones)."""
    t = tick * 0.02

    def body(ident: str, x: float, y: float, theta: float, v: float) -> dict[str, Any]:
        return {"id": ident, "pose": {"x": x, "y": y, "theta": theta},
                "twist": {"v": v, "w": 0.0}, "radius": 0.3}  # fmt: skip

    return {
        "tick": tick,
        "stamp": t,
        "robot": body(robot_id, -20.0 + 1.2 * t, -10.0 + 0.3 * t, 0.3, 1.25),
        "goal": body("goal", 0.0, 0.5 * t, 1.5707963, 0.5),
        "obstacles": [{"kind": "circle", "id": "o0", "x": -8.0, "y": -6.0, "radius": 1.5}],
        "neighbors": [body("r9", -15.0 + nudge, -14.0, 0.0, 0.0)],
    }


def _set(data: dict[str, Any], path: tuple[str | int, ...], value: Any) -> dict[str, Any]:
    out = json.loads(json.dumps(data))
    node: Any = out
    for step in path[:-1]:
        node = node[step]
    node[path[-1]] = value
    return out


def _drop(data: dict[str, Any], path: tuple[str | int, ...]) -> dict[str, Any]:
    out = json.loads(json.dumps(data))
    node: Any = out
    for step in path[:-1]:
        node = node[step]
    del node[path[-1]]
    return out


def hostile_observations(robot: str, other: str) -> st.SearchStrategy[Hostile]:
    """Observations for `robot`'s key; `build(tick)` gets the last tick answered: every kind
    but `stale` uses the next one, so only its own fault can get it dropped."""
    paths = st.sampled_from(OBS_PATHS)
    nudges = st.floats(-1.0, 1.0)

    def edited(
        reason: str, edit: Callable[[dict[str, Any]], dict[str, Any]], nudge: float
    ) -> Hostile:
        def build(tick: int) -> bytes:
            return json.dumps(edit(observation_fields(robot, tick + 1, nudge))).encode()

        return Hostile(reason, robot, build)

    random_bytes = st.binary(max_size=400).map(lambda b: Hostile("invalid", robot, _fixed(b)))
    not_objects = st.sampled_from([b"", b"null", b"[]", b"{}", b'{"tick": 1', b"\x00" * 64]).map(
        lambda b: Hostile("invalid", robot, _fixed(b))
    )
    wrong_type = st.builds(
        lambda p, v, n: edited("invalid", lambda d: _set(d, p, v), n),
        paths, st.sampled_from(NOT_NUMBERS), nudges,
    )  # fmt: skip
    negative = st.builds(
        lambda p, v, n: edited("invalid", lambda d: _set(d, p, v), n),
        st.sampled_from([("obstacles", 0, "radius"), ("neighbors", 0, "radius"), ("stamp",)]),
        st.floats(max_value=-1e-9, min_value=-1e300),
        nudges,
    )
    missing = st.builds(
        lambda p, n: edited("invalid", lambda d: _drop(d, p), n),
        st.sampled_from(
            [("tick",), ("robot",), ("goal",), ("robot", "pose"), ("goal", "pose", "x")]
        ),
        nudges,
    )
    non_finite = st.builds(
        lambda p, lit, n: Hostile(
            "non_finite",
            robot,
            lambda tick: json.dumps(_set(observation_fields(robot, tick + 1, n), p, "@@LITERAL@@"))
            .replace('"@@LITERAL@@"', lit)
            .encode(),
        ),
        paths, st.sampled_from(NON_FINITE_LITERALS), nudges,
    )  # fmt: skip
    mismatch = st.builds(
        lambda rid, n: edited("wrong_robot", lambda d: _set(d, ("robot", "id"), rid), n),
        st.sampled_from([other, "goal", "r9"]),
        nudges,
    )
    huge = st.builds(
        lambda p, v, n: edited("out_of_range", lambda d: _set(d, p, v), n),
        st.sampled_from([p for p in OBS_PATHS if p[-1] != "radius" and p != ("stamp",)]),
        HUGE,
        nudges,
    )
    stale = st.builds(
        lambda back, n: Hostile(
            "stale",
            robot,
            lambda tick: json.dumps(observation_fields(robot, max(0, tick - back), n)).encode(),
        ),
        st.integers(min_value=1, max_value=10**6),
        nudges,
    )
    return st.one_of(
        random_bytes, not_objects, wrong_type, negative, missing, non_finite, mismatch, huge,
        stale,
    )  # fmt: skip
