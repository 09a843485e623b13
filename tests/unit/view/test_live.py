"""The viewer's picture of a run: newest state only, bounded trails, new runs, rejections."""

from __future__ import annotations

import itertools

from pursuit_msgs import codec
from pursuit_msgs.models import Event
from services.view.live import LiveRun
from tests.support.view_messages import map_payload, state_payload, status_payload


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_only_the_newest_state_is_decoded_and_trails_are_bounded() -> None:
    live = LiveRun(trail_points=5, trail_spacing_m=0.5, status_refresh_s=0.0)
    live.put_state(state_payload(1, dx=0.0))
    live.put_state(state_payload(2, dx=0.1))  # replaces tick 1 before anybody read it
    snap = live.refresh()
    assert snap.state is not None and snap.state.tick == 2 and snap.version == 1
    assert live.refresh().version == 1  # nothing new: nothing decoded again
    for k in range(3, 40):
        live.put_state(state_payload(k, dx=0.3 * k))
        live.refresh()
    trails = live.trails()
    assert set(trails) == {"goal", "r0", "r1", "r2"}
    assert all(len(t) == 5 for t in trails.values())
    xs = [x for x, _ in trails["r0"]]
    assert all(b - a >= 0.5 for a, b in itertools.pairwise(xs))  # spacing kept
    assert live.trails(max_points=2)["r0"] == trails["r0"][-2:]


def test_tick_going_back_starts_a_new_run() -> None:
    live = LiveRun(status_refresh_s=0.0)
    live.put_map(map_payload())
    live.put_state(state_payload(50))
    live.put_status("r0", status_payload("r0"))
    live.put_event(codec.encode(Event(tick=50, stamp=2.5, kind="captured", robot_id="r0")))
    first = live.refresh()
    assert first.gen == 0 and "r0" in first.statuses and first.captures == [("r0", 2.5)]
    live.put_state(state_payload(0))  # a restarted world
    second = live.refresh()
    assert second.gen == 1
    assert second.state is not None and second.state.tick == 0
    assert second.statuses == {} and second.captures == [] and second.events == []
    assert second.world_map is not None  # the map stays until a new one comes
    live.put_map(map_payload())  # the same map again: still the same run
    assert live.refresh().gen == 1
    live.put_map(map_payload(radius=2.0))  # another map: another run
    third = live.refresh()
    assert third.gen == 2 and third.world_map is not None
    assert third.world_map.obstacles[0].radius == 2.0


def test_bad_messages_are_counted_with_their_reason() -> None:
    live = LiveRun(status_refresh_s=0.0)
    live.put_state(b"not json at all")
    live.put_state(b'{"tick": 3, "stamp": 0.1, "goal": 7}')
    live.put_status("r0", b"{}")
    live.put_status("r1", status_payload("r9"))  # the status of another robot
    live.put_event(b'{"tick": 1}')
    live.put_map(b"[]")
    snap = live.refresh()
    assert snap.state is None and snap.statuses == {}
    assert live.rejected == {"state": 2, "status": 2, "events": 1, "map": 1}
    assert "robot 'r9' on the key of 'r1'" in live.last_rejection


def test_real_time_factor_and_rate() -> None:
    clock = Clock()
    live = LiveRun(clock=clock)
    for k in range(21):  # 20 states over 1 s of wall time, 0.05 s of sim time each: x 2 at dt
        clock.now = k * 0.05
        live.put_state(state_payload(k, dt=0.1))
    rates = live.refresh().rates
    assert rates.realtime_factor is not None
    assert abs(rates.realtime_factor - 2.0) < 1e-9
    assert abs(rates.states_per_s - 20.0) < 1e-6


def test_statuses_are_decoded_at_their_refresh_rate() -> None:
    clock = Clock()
    live = LiveRun(status_refresh_s=0.5, clock=clock)
    live.put_status("r0", status_payload("r0", tick=1))
    assert live.refresh().statuses["r0"].tick == 1
    live.put_status("r0", status_payload("r0", tick=2))
    clock.now = 0.1
    assert live.refresh().statuses["r0"].tick == 1  # not yet due
    clock.now = 0.6
    assert live.refresh().statuses["r0"].tick == 2
