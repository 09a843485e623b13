"""`make demo`: the main job on a fresh machine.

Starts a world, one agent process per robot, a recorder and a viewer (`pursuit up --view`) on
the 20-robot swarm scenario, says where to watch it live in a browser (http://127.0.0.1:8080,
or a free port when that one is taken) and in Foxglove, then draws the recorded log
(`pursuit plot`), and says where the files are.
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path

from services import cli
from services.view.options import DEFAULT_FOXGLOVE_PORT, DEFAULT_HTTP_PORT

SCENARIO = Path("scenarios/swarm-chase.yaml")


def _port_or_free(port: int) -> int:
    """`port` when nothing listens on it on 127.0.0.1, else 0 (a free one)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return 0
    return port


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.launch.demo", description=__doc__)
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--no-view", action="store_true", help="no live viewer")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / args.scenario.stem
    log, summary, picture = (
        stem.with_suffix(".mcap"),
        stem.with_name(stem.name + "-summary.json"),
        stem.with_suffix(".png"),
    )
    print(f"demo: world + one agent process per robot + recorder on {args.scenario}", flush=True)
    view: list[str] = []
    if not args.no_view:
        http_port = _port_or_free(DEFAULT_HTTP_PORT)
        view = ["--view", "--http-port", str(http_port)]
        view += ["--foxglove-port", str(_port_or_free(DEFAULT_FOXGLOVE_PORT))]
        if http_port:
            print(f"demo: open http://127.0.0.1:{http_port} to watch", flush=True)
        else:
            print("demo: port 8080 is taken; the viewer's address follows", flush=True)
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
            *view,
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
