"""Helpers for tests of the log room: a settable clock, sample wire messages, and a log
written at a steady rate of fake wall time."""

from __future__ import annotations

import io
import json

from pydantic import BaseModel

from pursuit_msgs import keys
from pursuit_msgs.models import (
    AgentStatus,
    BodyState,
    CircleObstacle,
    Event,
    Map,
    Observation,
    Pose2D,
    VelocityCommand,
    WorldState,
)
from services.log.writer import LogWriter


class FakeClock:
    """A clock (seconds) that moves only when the test sets `now`."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def body(ident: str, x: float = 0.0, y: float = 0.0) -> BodyState:
    return BodyState(id=ident, pose=Pose2D(x=x, y=y, theta=0.0))


def sample_messages() -> list[tuple[str, BaseModel]]:
    goal = body("goal", 1.0, 2.0)
    robot = body("r0", -3.0, 4.0)
    return [
        (keys.map_key(), Map(obstacles=[CircleObstacle(id="o0", x=1, y=1, radius=2)])),
        (keys.state_key(), WorldState(tick=1, stamp=0.01, goal=goal, robots=[robot])),
        (keys.obs_key("default", "r0"), Observation(tick=1, stamp=0.01, robot=robot, goal=goal)),
        (
            keys.cmd_key("default", "r0"),
            VelocityCommand(robot_id="r0", tick=1, stamp=0.01, v=1.25, w=0.1),
        ),
        (
            keys.status_key("default", "r0"),
            AgentStatus(
                robot_id="r0",
                tick=1,
                stamp=0.01,
                mode="pursuit",
                law="vpgl",
                range=5.0,
                los=0.3,
                los_rate=0.0,
            ),
        ),
        (keys.events_key(), Event(tick=2, stamp=0.02, kind="captured", robot_id="r0")),
    ]


def timed_log(n: int, dt_s: float, max_age_s: float) -> tuple[bytes, list[tuple[float, int]]]:
    """n messages at one per dt_s of fake wall time; returns the finished file and, per message,
    (time written, file length right after)."""
    clock = FakeClock()
    buf = io.BytesIO()
    trail: list[tuple[float, int]] = []
    with LogWriter(buf, max_chunk_age_s=max_age_s, clock=clock) as writer:
        for i in range(n):
            clock.now = i * dt_s
            payload = json.dumps({"i": i, "pad": "p" * (i % 50)}).encode()
            writer.write(keys.state_key(), payload, i, i)
            trail.append((clock.now, len(buf.getbuffer())))
    return buf.getvalue(), trail
