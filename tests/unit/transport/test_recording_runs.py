"""The recorder's writer side and the runs of a world: a Map of another run id starts a new
log (or, without one, stops the recording); the world's `end` Event is noticed."""

from __future__ import annotations

from pathlib import Path

from pursuit_msgs import codec, keys
from pursuit_msgs.models import BodyState, Event, Map, Pose2D, WorldState
from services.log.reader import LogReader
from services.log.writer import SplitLogWriter
from services.transport.recording import Recording, run_path


def state(tick: int) -> bytes:
    goal = BodyState(id="goal", pose=Pose2D(x=0.0, y=0.0))
    robot = BodyState(id="r0", pose=Pose2D(x=1.0, y=tick * 0.1))
    return codec.encode(WorldState(tick=tick, stamp=tick * 0.01, goal=goal, robots=[robot]))


def feed_run(rec: Recording, run_id: str, start_ns: int) -> None:
    rec.record(keys.map_key(), codec.encode(Map(run_id=run_id)), start_ns)
    for k in range(5):
        rec.record(keys.state_key(), state(k), start_ns + 1 + k)
    end = Event(tick=4, stamp=0.04, kind="end", detail="first_capture")
    rec.record(keys.events_key(), codec.encode(end), start_ns + 10)


def run_ids(path: Path) -> set[str | None]:
    with LogReader(path) as reader:
        return {codec.decode(Map, m.data).run_id for m in reader.messages({keys.map_key()})}


def test_a_new_run_goes_into_a_new_file(tmp_path: Path) -> None:
    base = tmp_path / "rec.mcap"
    rec = Recording(
        SplitLogWriter(base),
        world="default",
        new_file=lambda n: SplitLogWriter(run_path(base, n)),
    )
    feed_run(rec, "a", 100)
    assert rec.run_ended and rec.run_id == "a"
    feed_run(rec, "b", 200)
    rec.out.finish()
    second = tmp_path / "rec-run2.mcap"
    assert rec.paths == [base] and rec.out.paths == [second] and rec.runs == 2
    assert run_ids(base) == {"a"} and run_ids(second) == {"b"}
    with LogReader(second) as reader:
        ticks = [m.json()["tick"] for m in reader.messages({keys.state_key()})]
    assert ticks == [0, 1, 2, 3, 4]


def test_without_a_new_file_the_recording_stops_at_the_next_run(tmp_path: Path) -> None:
    rec = Recording(SplitLogWriter(tmp_path / "rec.mcap"), world="default")
    feed_run(rec, "a", 100)
    rec.record(keys.map_key(), codec.encode(Map(run_id="a")), 150)  # the same run: goes on
    assert not rec.halted
    feed_run(rec, "b", 200)
    rec.out.finish()
    assert rec.halted
    assert run_ids(tmp_path / "rec.mcap") == {"a"}
    with LogReader(tmp_path / "rec.mcap") as reader:
        assert len(list(reader.messages({keys.state_key()}))) == 5
