"""Wire payloads for the viewer's tests: states, statuses, maps of a small world."""

from __future__ import annotations

from pursuit_msgs import codec
from pursuit_msgs.models import AgentStatus, BodyState, CircleObstacle, Map, Pose2D, WorldState


def state_payload(tick: int, robots: int = 3, dx: float = 0.0, dt: float = 0.05) -> bytes:
    """A WorldState at `tick` (stamp tick * dt s) whose robots stand at x = i + dx."""
    bodies = [
        BodyState(id=f"r{i}", pose=Pose2D(x=i + dx, y=0.0, theta=0.1), radius=0.3)
        for i in range(robots)
    ]
    goal = BodyState(id="goal", pose=Pose2D(x=dx, y=5.0))
    return codec.encode(WorldState(tick=tick, stamp=tick * dt, goal=goal, robots=bodies))


def status_payload(robot_id: str, tick: int = 1, mode: str = "pursuit") -> bytes:
    return codec.encode(
        AgentStatus(
            robot_id=robot_id,
            tick=tick,
            stamp=tick * 0.05,
            mode=mode,
            law="dpgl",  # type: ignore[arg-type]
            alpha=0.2,
            range=4.0,
            los=0.3,
            los_rate=0.01,
            blocked=[(0.1, 0.6)],
        )
    )


def map_payload(radius: float = 1.0) -> bytes:
    return codec.encode(
        Map(
            bounds=((-10.0, -10.0), (10.0, 10.0)),
            obstacles=[CircleObstacle(id="c0", x=2.0, y=2.0, radius=radius)],
        )
    )
