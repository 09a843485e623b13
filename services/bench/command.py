"""`pursuit bench sim|loop|record|swarms|sweep|view`: benchmarks that print their figures.

Each prints its measurements beside a baseline measured in the same run, so the ratios mean
something on a loaded or slow machine.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from typing import Any

SUITES = {
    "sim": "services.bench.sim",
    "loop": "services.bench.loop",
    "record": "services.bench.record",
    "sweep": "services.bench.sweep",
    "view": "services.bench.view",
    "swarms": "services.bench.swarms",
}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("suite", choices=sorted(SUITES), help="what to measure")
    parser.add_argument("--scenarios", type=Path, default=Path("scenarios"))
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    parser.add_argument(
        "--long-seconds",
        type=float,
        default=10.0,
        metavar="S",
        help="loop: wall s of the real-time points judged by their share of ticks, 100 agent "
        "processes and 1000 robots (default 10; the 1000-robot target is 30)",
    )
    parser.add_argument(
        "--points",
        metavar="P,P",
        help="loop: which points to run, of one,ten,dense100,procs100,scale,dense1000 "
        "(default all; the baselines always run)",
    )
    parser.add_argument("--runs", type=int, default=2000, help="swarms: random swarms run each way")


def run(args: argparse.Namespace) -> int:
    module: Any = importlib.import_module(SUITES[args.suite])
    return int(module.bench(args))
