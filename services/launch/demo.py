"""`make demo`: the main job on a fresh machine.

Starts a world, one agent process per robot and a recorder (`pursuit up`) on the 20-robot
swarm scenario, then draws the recorded log (`pursuit plot`), and says where the files are.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from services import cli

SCENARIO = Path("scenarios/swarm-chase.yaml")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.launch.demo", description=__doc__)
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / args.scenario.stem
    log, summary, picture = (
        stem.with_suffix(".mcap"),
        stem.with_name(stem.name + "-summary.json"),
        stem.with_suffix(".png"),
    )
    print(f"demo: world + one agent process per robot + recorder on {args.scenario}", flush=True)
    status = cli.main(
        [
            "up",
            str(args.scenario),
            "--mode",
            args.mode,
            "--record",
            str(log),
            "--summary",
            str(summary),
            "--port",
            "0",
            "--quiet",
        ]
    )
    if status != 0:
        print(f"demo: pursuit up exited with {status}", file=sys.stderr)
        return status
    status = cli.main(["plot", str(log), "-o", str(picture), "--ranges"])
    if status != 0:
        return status
    cli.main(["log", "info", str(log)])
    print(f"\ndemo: log {log}\n      summary {summary}\n      plot {picture}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
