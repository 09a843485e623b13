"""recover: a killed writer loses at most the chunk age; every complete chunk is kept at any cut."""

from __future__ import annotations

import io
import random

from mcap.reader import make_reader

from services.log.reader import LogReader
from services.log.recovery import recover
from tests.support.logs import timed_log


def test_killed_writer_loses_at_most_the_chunk_age() -> None:
    max_age, dt, n = 0.25, 0.001, 3000
    data, trail = timed_log(n, dt, max_age)
    rng = random.Random(1)
    for _ in range(40):
        k = rng.randrange(n)
        kill_time, length = trail[k]
        report = recover(io.BytesIO(data[:length]), out := io.BytesIO())
        kept = [m.log_time_ns for m in LogReader(io.BytesIO(out.getvalue())).messages()]
        assert kept == list(range(len(kept))), "a prefix of the messages, in order"
        assert report.kept_messages == len(kept)
        older = [i for i in range(n) if i * dt < kill_time - max_age - dt]
        assert len(kept) >= len(older), (kill_time, len(kept), len(older))


def test_recover_keeps_every_complete_chunk_at_any_cut() -> None:
    data, _ = timed_log(2000, 0.001, 0.05)
    reader = make_reader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 20
    rng = random.Random(2)
    cuts = [rng.randrange(8, len(data)) for _ in range(60)] + [len(data) - 1, 9]
    for cut in cuts:
        out = io.BytesIO()
        report = recover(io.BytesIO(data[:cut]), out)
        expected = sorted(
            i
            for c in summary.chunk_indexes
            if c.chunk_start_offset + c.chunk_length <= cut
            for i in range(c.message_start_time, c.message_end_time + 1)
        )
        kept = [m.log_time_ns for m in LogReader(io.BytesIO(out.getvalue())).messages()]
        assert kept == expected, cut
        assert report.kept_chunks == sum(
            1 for c in summary.chunk_indexes if c.chunk_start_offset + c.chunk_length <= cut
        )
        assert report.reason != "complete" and not report.source_finalized
        recovered = LogReader(io.BytesIO(out.getvalue())).info()
        assert recovered.finalized
        assert recovered.metadata_named("pursuit.recover")["kept_messages"] == str(len(kept))


def test_recover_complete_and_corrupt_files() -> None:
    data, _ = timed_log(500, 0.001, 0.05)
    report = recover(io.BytesIO(data), io.BytesIO())
    assert report.reason == "complete" and report.lost_messages == 0
    assert report.kept_messages == 500 and report.lost_bytes == 0 and report.source_finalized
    # damage one byte in the middle of the third chunk's compressed data
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    third = summary.chunk_indexes[2]
    damaged = bytearray(data)
    damaged[third.chunk_start_offset + third.chunk_length - 20] ^= 0xFF
    out = io.BytesIO()
    report = recover(io.BytesIO(bytes(damaged)), out)
    assert "corrupt chunk" in report.reason
    first_two = third.message_start_time
    assert report.kept_messages == first_two
    assert report.lost_messages == 500 - first_two and report.lost_bytes > 0
