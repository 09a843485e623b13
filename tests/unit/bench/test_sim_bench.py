"""`pursuit bench sim`'s machine probe."""

from __future__ import annotations

from services.bench import sim


def test_the_probe_times_its_loop_and_says_so() -> None:
    seconds = sim.machine_probe()
    assert 0.0 < seconds < 60.0
    line = sim._probe_line("at the start")
    assert line.startswith("machine, at the start: a fixed Python loop of 5,000,000 additions")
    assert line.endswith(" s of CPU (the figures move with it)")
