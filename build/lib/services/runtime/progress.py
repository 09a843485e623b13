"""The progress of a run on a terminal: a bar of the simulated time against the scenario's
`max_time`, with ticks per wall second and the real-time factor (simulated s per wall s).
Nothing is drawn when stderr is not a terminal (a log file, a pipe, a test)."""

from __future__ import annotations

import sys
import time
from typing import Never, TextIO

from tqdm import tqdm

from services.runtime.closing import ClosedOnExit

BAR_FORMAT = "{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} sim s [{elapsed}, {postfix}]"


class RunProgress(ClosedOnExit):
    """`update(sim_time, tick)` as often as convenient (the bar redraws at most ~10 times a
    second); `write(line)` prints a line above the bar; `close()` leaves the last state."""

    def __init__(
        self, max_time: float, *, desc: str = "", enabled: bool = True, stream: TextIO | None = None
    ) -> None:
        self.stream = stream or sys.stderr
        self.max_time = max_time
        on_terminal = enabled and self.stream.isatty()
        self._bar: tqdm[Never] | None = (
            tqdm(
                total=max_time,
                desc=desc,
                file=self.stream,
                bar_format=BAR_FORMAT,
                dynamic_ncols=True,
                mininterval=0.1,
                leave=True,
            )
            if on_terminal
            else None
        )
        self._wall0 = time.monotonic()
        self._last = (self._wall0, 0, 0.0)
        """(wall s, tick, sim s) at the last rate measurement"""
        self.ticks_per_s = 0.0
        self.realtime_factor = 0.0

    @property
    def drawing(self) -> bool:
        return self._bar is not None

    def update(self, sim_time: float, tick: int) -> None:
        """The run is at `sim_time` (s) after `tick` steps."""
        now = time.monotonic()
        wall0, tick0, sim0 = self._last
        if now - wall0 >= 0.5:
            self.ticks_per_s = (tick - tick0) / (now - wall0)
            self.realtime_factor = (sim_time - sim0) / (now - wall0)
            self._last = (now, tick, sim_time)
        bar = self._bar
        if bar is None:
            return
        bar.n = min(sim_time, self.max_time)
        bar.set_postfix_str(
            f"{self.ticks_per_s:,.0f} ticks/s, x{self.realtime_factor:.2f} real time",
            refresh=False,
        )
        bar.refresh()

    def write(self, line: str) -> None:
        if self._bar is not None:
            self._bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
