"""Replay: map first, filters, offsets, timing at rate 1 and 10; then as a real process."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from pursuit_msgs import codec, keys
from pursuit_msgs.models import Map, VelocityCommand
from services.log.profile import stamp_ns
from services.log.reader import LogReader
from services.log.writer import LogWriter
from services.runtime.signals import StopFlag
from services.transport.replay import Selection, replay_once
from tests.support.bus import client_config
from tests.support.processes import Procs, wait_until

CMD = keys.cmd_key("default", "r0")
CMD1 = keys.cmd_key("default", "r1")
T0 = 1_800_000_000_000_000_000  # log times are Unix ns


def make_log(path: Path, n: int = 50, dt_s: float = 0.02, map_at_end: bool = True) -> None:
    """n commands for r0 and r1, one pair every dt_s of log time (stamp = log time - T0); the
    Map is written last, as when a recorder started before the world."""
    with LogWriter(path) as writer:
        for i in range(n):
            stamp = i * dt_s
            for robot, topic in (("r0", CMD), ("r1", CMD1)):
                cmd = VelocityCommand(robot_id=robot, tick=i, stamp=stamp, v=1.0, w=0.0)
                writer.write_model(topic, cmd, T0 + stamp_ns(stamp))
        if map_at_end:
            writer.write_model(keys.map_key(), Map(), T0 + stamp_ns(n * dt_s))


class Sink:
    def __init__(self) -> None:
        self.got: list[tuple[str, bytes, float]] = []

    def __call__(self, topic: str, payload: bytes) -> None:
        self.got.append((topic, payload, time.monotonic()))

    def stamps(self, topic: str) -> list[tuple[float, float]]:
        """(stamp, arrival) of each command on `topic`."""
        return [(codec.decode(VelocityCommand, p).stamp, t) for k, p, t in self.got if k == topic]


def check_timing(
    pairs: list[tuple[float, float]], rate: float, typical_s: float, early_s: float = 0.005
) -> None:
    """Arrivals follow the stamps over `rate`: never early, typically within `typical_s`, and
    no drift (a late message does not delay the next ones: the schedule is anchored).

    The bounds on lateness are loose on purpose: on a loaded 2-core machine a thread may wait
    tens of milliseconds for a core. Being early, or a wrong rate, still fails them."""
    stamp0, wall0 = pairs[0]
    lateness = sorted((wall - wall0) - (stamp - stamp0) / rate for stamp, wall in pairs)
    assert lateness[0] > -early_s, lateness[:3]
    assert lateness[len(lateness) // 2] < typical_s, lateness[-10:]
    assert lateness[-1] < 1.0, lateness[-10:]
    last_stamp, last_wall = pairs[-1]
    assert (last_wall - wall0) - (last_stamp - stamp0) / rate < max(typical_s, 0.5)


@pytest.mark.parametrize("rate", [1.0, 10.0])
def test_timing_follows_the_log(tmp_path: Path, rate: float) -> None:
    make_log(tmp_path / "a.mcap", n=50 if rate == 1.0 else 200)
    sink = Sink()
    with LogReader(tmp_path / "a.mcap") as reader:
        started = time.monotonic()
        sent = replay_once(reader, sink, rate=rate)
        elapsed = time.monotonic() - started
    n = 50 if rate == 1.0 else 200
    assert sent == 2 * n + 1
    expected = (n - 1) * 0.02 / rate
    assert expected - 0.01 < elapsed < expected + 1.0
    check_timing(sink.stamps(CMD), rate, 0.1)


def test_map_first_filters_offset_and_fast_mode(tmp_path: Path) -> None:
    make_log(tmp_path / "a.mcap")
    with LogReader(tmp_path / "a.mcap") as reader:
        sink = Sink()
        started = time.monotonic()
        assert replay_once(reader, sink, rate=0) == 101
        assert time.monotonic() - started < 0.5
        assert sink.got[0][0] == keys.map_key()
        assert [k for k, _, _ in sink.got].count(keys.map_key()) == 1
        sink = Sink()
        only_r1 = Selection.of([r"/r1/"], None)
        replay_once(reader, sink, rate=0, keep=only_r1)
        assert {k for k, _, _ in sink.got} == {CMD1}
        sink = Sink()
        replay_once(reader, sink, rate=0, keep=Selection.of(None, [r"/cmd$"]))
        assert [k for k, _, _ in sink.got] == [keys.map_key()]
        sink = Sink()
        replay_once(reader, sink, rate=0, start_offset_s=0.5)
        stamps = [s for s, _ in sink.stamps(CMD)]
        assert sink.got[0][0] == keys.map_key() and stamps[0] == pytest.approx(0.5)
        assert len(stamps) == 25


def test_stop_flag_ends_a_pass(tmp_path: Path) -> None:
    make_log(tmp_path / "a.mcap", n=500)  # 10 s of log
    stop = StopFlag()
    threading.Timer(0.2, stop.set).start()
    started = time.monotonic()
    with LogReader(tmp_path / "a.mcap") as reader:
        replay_once(reader, Sink(), rate=1.0, stop=stop)
    assert time.monotonic() - started < 1.0


def test_unfinalized_log(tmp_path: Path) -> None:
    path = tmp_path / "cut.mcap"
    make_log(tmp_path / "a.mcap", map_at_end=False)
    data = (tmp_path / "a.mcap").read_bytes()
    path.write_bytes(data[: len(data) // 2])  # inside the summary or the chunk
    sink = Sink()
    with LogReader(path) as reader:
        sent = replay_once(reader, sink, rate=0)
    assert sent == len(list(LogReader(path).messages()))


# ------------------------------------------------------------------------ real processes


@pytest.fixture
def session(procs: Procs, endpoint: str) -> Iterator[zenoh.Session]:
    router = procs.start("router", "router", "--listen", endpoint)
    try:
        with zenoh.open(client_config(endpoint)) as s:  # waits for the router
            yield s
    finally:
        procs.stop(router)


@pytest.mark.e2e
@pytest.mark.parametrize("rate", ["1", "10"])
def test_replay_process_publishes_in_time(
    procs: Procs, endpoint: str, session: zenoh.Session, tmp_path: Path, rate: str
) -> None:
    make_log(tmp_path / "a.mcap", n=50 if rate == "1" else 250)
    sink = Sink()
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            sink(str(sample.key_expr), sample.payload.to_bytes())
        assert str(sample.encoding).startswith("application/json")

    with session.declare_subscriber("pursuit/**", on_sample):
        time.sleep(0.3)
        child = procs.start(
            "replay", "replay", str(tmp_path / "a.mcap"), "--rate", rate, "--connect", endpoint
        )
        assert procs.wait(child, 20.0) == 0, procs.log("replay")
        n = 50 if rate == "1" else 250
        assert wait_until(lambda: len(sink.got) == 2 * n + 1, 3.0), len(sink.got)
    with lock:
        assert sink.got[0][0] == keys.map_key()
        # Measured from the first arrival, which itself crossed the network: allow it to be late.
        check_timing(sink.stamps(CMD), float(rate), 0.15, early_s=0.1)


@pytest.mark.e2e
def test_replay_process_stops_cleanly_on_sigint(
    procs: Procs, endpoint: str, session: zenoh.Session, tmp_path: Path
) -> None:
    make_log(tmp_path / "a.mcap", n=100)
    got = threading.Event()
    with session.declare_subscriber(CMD, lambda _s: got.set()):
        child = procs.start(
            "replay",
            "replay",
            str(tmp_path / "a.mcap"),
            "--loop",
            "--connect",
            endpoint,
            stop_signal=signal.SIGINT,
        )
        assert got.wait(15.0), procs.log("replay")
        child.signal_group(signal.SIGINT)
        assert procs.wait(child, 5.0) == 128 + signal.SIGINT
    assert "published" in procs.log("replay")
