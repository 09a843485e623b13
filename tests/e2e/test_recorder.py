"""The recorder: its writer side in memory, then as a real process on 127.0.0.1 (stopped by
SIGTERM: everything is in the file; killed by SIGKILL: at most the last second is lost)."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import jsonschema
import pytest
import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.models import BodyState, CircleObstacle, Map, Pose2D, VelocityCommand, WorldState
from services.log import scene
from services.log.reader import LogReader
from services.log.recovery import recover
from services.log.writer import SplitLogWriter, part_path
from services.runtime.children import Child
from services.transport.recording import Recording, _stamp_of
from tests.support.bus import client_config
from tests.support.processes import Procs, wait_until


def command(i: int) -> bytes:
    return codec.encode(VelocityCommand(robot_id="r0", tick=i, stamp=i * 0.01, v=1.0, w=0.0))


def state(i: int) -> bytes:
    goal = BodyState(id="goal", pose=Pose2D(x=0.0, y=i * 0.01))
    robot = BodyState(id="r0", pose=Pose2D(x=5.0, y=5.0))
    return codec.encode(WorldState(tick=i, stamp=i * 0.01, goal=goal, robots=[robot]))


MAP = codec.encode(Map(obstacles=[CircleObstacle(id="o", x=1, y=2, radius=1)]))


def run_recording(rec: Recording) -> tuple[threading.Thread, threading.Event]:
    stop = threading.Event()
    thread = threading.Thread(target=rec.run, args=(stop,))
    thread.start()
    return thread, stop


def test_stamp_of() -> None:
    assert _stamp_of(command(7)) == (7, 0.07)
    assert _stamp_of(MAP) == (None, None)
    assert _stamp_of(b'{"tick": 3, "stamp": 1e-3}') == (3, 0.001)


def test_writer_thread_records_everything_with_times(tmp_path: Path) -> None:
    out = SplitLogWriter(tmp_path / "r.mcap", metadata={"k": "v"})
    rec = Recording(out, world="default")
    thread, stop = run_recording(rec)
    rec.push(keys.map_key(), MAP)
    for i in range(1000):
        rec.push(keys.cmd_key("default", "r0"), command(i))
    stop.set()
    thread.join()
    out.finish()
    assert rec.error is None and rec.inbox.dropped == 0
    messages = list(LogReader(tmp_path / "r.mcap").messages())
    assert len(messages) == 1001 and messages[0].topic == keys.map_key()
    assert messages[0].publish_time_ns == messages[0].log_time_ns  # a Map has no stamp
    assert [m.publish_time_ns for m in messages[1:4]] == [0, 10_000_000, 20_000_000]
    log_times = [m.log_time_ns for m in messages]
    assert log_times == sorted(log_times) and abs(log_times[0] - time.time_ns()) < 10e9


def test_overflow_is_counted_written_and_published(tmp_path: Path) -> None:
    out = SplitLogWriter(tmp_path / "r.mcap")
    published: list[tuple[str, bytes]] = []
    rec = Recording(out, world="w1", capacity=10, publish=lambda k, p: published.append((k, p)))
    rec.push(keys.state_key("w1"), state(5))
    for i in range(30):  # nobody drains yet: 19 of these do not fit
        rec.push(keys.cmd_key("w1", "r0"), command(i))
    thread, stop = run_recording(rec)
    stop.set()
    thread.join()
    out.finish()
    assert rec.inbox.dropped == 21
    events = [m for m in LogReader(tmp_path / "r.mcap").decoded() if m[0] == keys.events_key("w1")]
    assert len(events) == 1
    event = events[0][1]
    assert event.kind == "recorder_dropped" and "21 messages dropped" in event.detail
    assert event.tick == 5 and event.stamp == 0.05
    assert published == [(keys.events_key("w1"), codec.encode(event))]


def test_split_by_size_rewrites_the_map_in_every_part(tmp_path: Path) -> None:
    base = tmp_path / "run.mcap"
    out = SplitLogWriter(base, split_bytes=20_000, max_chunk_age_s=0.05)
    rec = Recording(out, world="default")
    rec.record(keys.map_key(), MAP, 1)
    for i in range(3000):
        rec.record(keys.cmd_key("default", "r0"), command(i), 10 + i)
    out.finish()
    assert len(out.paths) >= 3 and out.paths[0] == part_path(base, 0) == tmp_path / "run-000.mcap"
    total = 0
    for index, path in enumerate(out.paths):
        reader = LogReader(path)
        first = next(iter(reader.messages()))
        assert first.topic == keys.map_key() and first.data == MAP
        info = reader.info()
        assert info.finalized and info.metadata_named("pursuit")["part"] == str(index)
        total += info.channels[keys.cmd_key("default", "r0")].count
    assert total == 3000 == out.channel_counts[keys.cmd_key("default", "r0")]


def test_split_by_duration(tmp_path: Path) -> None:
    now = [0.0]
    out = SplitLogWriter(tmp_path / "d.mcap", split_duration_s=1.0, clock=lambda: now[0])
    for i in range(30):
        now[0] = i * 0.1  # 3 s of wall time: parts of 1 s
        out.write(keys.cmd_key("default", "r0"), command(i), i, i)
    out.finish()
    counts = [LogReader(p).info().message_count for p in out.paths]
    assert counts == [10, 10, 10]


def test_scene_channel_from_state_and_map(tmp_path: Path) -> None:
    out = SplitLogWriter(tmp_path / "s.mcap")
    rec = Recording(out, world="default", scene_rate_hz=10.0)
    rec.record(keys.map_key(), MAP, 0)
    for i in range(100):  # 100 states over 1 s of log time: 10 scenes
        rec.record(keys.state_key(), state(i), i * 10_000_000)
    out.finish()
    reader = LogReader(tmp_path / "s.mcap")
    scenes = list(reader.messages({keys.scene_key()}))
    assert len(scenes) == 10
    schema = reader.schemas()[keys.scene_key()]
    strict = scene.scene_update_schema(strict=True)
    for message in scenes:
        jsonschema.validate(message.json(), schema)
        jsonschema.validate(message.json(), strict)
    first_ids = {e["id"] for e in scenes[0].json()["entities"]}
    assert first_ids == {"goal", "robot/r0", "obstacle/o"}
    assert "obstacle/o" not in {e["id"] for e in scenes[1].json()["entities"]}


# ------------------------------------------------------------------------ real processes


@pytest.fixture
def router(procs: Procs, endpoint: str) -> Iterator[str]:
    child = procs.start("router", "router", "--listen", endpoint)
    yield endpoint
    procs.stop(child)


@pytest.fixture
def session(router: str) -> Iterator[zenoh.Session]:
    with zenoh.open(client_config(router)) as s:  # waits for the router
        yield s


def wait_for_recorder(session: zenoh.Session, ident: str, publisher: zenoh.Publisher) -> None:
    key = keys.alive_key("default", "recorder", ident)

    def alive() -> bool:
        return any(r.ok is not None for r in session.liveliness().get(key, timeout=0.5))

    assert wait_until(alive, 15.0), "the recorder never declared its token"
    assert wait_until(lambda: publisher.matching_status, 5.0)


def start_recorder(procs: Procs, router: str, out: Path, *extra: str) -> Child:
    return procs.start(
        "recorder",
        "record",
        "--out",
        str(out),
        "--connect",
        router,
        "--id",
        "t1",
        "--progress",
        "1",
        *extra,
    )


@pytest.mark.e2e
def test_sigterm_finishes_the_file_with_every_message(
    procs: Procs, router: str, session: zenoh.Session, tmp_path: Path
) -> None:
    out = tmp_path / "rec.mcap"
    # the world's map queryable: a recorder that starts late still gets the map
    queryable = session.declare_queryable(
        keys.map_key(), lambda q: q.reply(keys.map_key(), MAP, encoding=codec.ENCODING)
    )
    child = start_recorder(procs, router, out, "--split-duration", "60")
    out = part_path(out, 0)
    topic = keys.cmd_key("default", "r0")
    publisher = session.declare_publisher(
        topic, encoding=codec.ENCODING, congestion_control=zenoh.CongestionControl.BLOCK
    )
    wait_for_recorder(session, "t1", publisher)
    n = 3000
    for i in range(n):
        publisher.put(command(i))
    time.sleep(1.0)
    procs.stop(child)  # SIGTERM
    queryable.undeclare()
    assert child.poll() == 128 + signal.SIGTERM, procs.log("recorder")
    reader = LogReader(out)
    info = reader.info()
    assert info.finalized, info.stop_reason
    assert info.channels[topic].count == n
    assert [m.json()["tick"] for m in reader.messages({topic})] == list(range(n))
    first = next(iter(reader.messages()))
    assert first.topic == keys.map_key() and first.data == MAP
    end = info.metadata_named("pursuit.recorder.end")
    assert end["messages"] == str(n + 1) and end["dropped"] == "0"
    assert "record" in info.metadata_named("pursuit")["command"]
    assert "messages" in procs.log("recorder")


@pytest.mark.e2e
def test_sigkill_loses_at_most_about_a_second(
    procs: Procs, router: str, session: zenoh.Session, tmp_path: Path
) -> None:
    out = tmp_path / "killed.mcap"
    child = start_recorder(procs, router, out)
    topic = keys.cmd_key("default", "r0")
    publisher = session.declare_publisher(
        topic, encoding=codec.ENCODING, congestion_control=zenoh.CongestionControl.BLOCK
    )
    wait_for_recorder(session, "t1", publisher)
    sent_at: list[float] = []
    start = time.monotonic()
    i = 0
    while time.monotonic() - start < 2.5:  # about 1000 messages a second
        publisher.put(command(i))
        sent_at.append(time.monotonic())
        i += 1
        time.sleep(0.001)
    killed_at = time.monotonic()
    child.signal_group(signal.SIGKILL)
    assert wait_until(lambda: child.poll() is not None, 5.0)
    reader = LogReader(out)
    ticks = [m.json()["tick"] for m in reader.messages({topic})]
    assert reader.stop_reason is not None  # not finalized
    assert ticks == list(range(len(ticks)))
    older = sum(1 for t in sent_at if t < killed_at - 1.0)
    lost_s = killed_at - sent_at[len(ticks) - 1] if ticks else float("inf")
    print(f"SIGKILL: kept {len(ticks)} of {len(sent_at)}, lost the last {lost_s:.2f} s")
    assert len(ticks) >= older, (len(ticks), older, len(sent_at))
    report = recover(out, tmp_path / "recovered.mcap")
    assert report.kept_messages == len(list(reader.messages()))
    assert LogReader(tmp_path / "recovered.mcap").info().finalized
