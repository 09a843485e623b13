"""`make demo`: the main job on a fresh machine.

Starts a world, one agent process per robot, a recorder and a viewer (`pursuit up --view`) on
the 20-robot swarm scenario, says where to watch it live in a browser (http://127.0.0.1:8080,
or a free port when that one is taken) and in Foxglove, then draws the recorded log
(`pursuit plot`), and lists the files it wrote.
Everything is written into a fresh folder inside the output folder first and moved into place
only when the whole demo succeeded, so an interrupted or failed demo leaves the outputs of the
last complete one (never a log, a summary and plots of two different runs).
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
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


def view_flags() -> list[str]:
    """`pursuit up`'s viewer flags, on the default ports when they are free; says where."""
    http_port = _port_or_free(DEFAULT_HTTP_PORT)
    flags = ["--view", "--http-port", str(http_port)]
    flags += ["--foxglove-port", str(_port_or_free(DEFAULT_FOXGLOVE_PORT))]
    if http_port:
        print(f"demo: open http://127.0.0.1:{http_port} to watch", flush=True)
    else:
        print("demo: port 8080 is taken; the viewer's address follows", flush=True)
    return flags


def outputs(folder: Path, stem: str) -> dict[str, Path]:
    """What the demo writes, by what it is."""
    return {
        "log": folder / f"{stem}.mcap",
        "summary": folder / f"{stem}-summary.json",
        "trajectories": folder / f"{stem}.png",
        "ranges": folder / f"{stem}-ranges.png",
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.launch.demo", description=__doc__)
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--no-view", action="store_true", help="no live viewer")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.scenario.stem
    print(
        f"demo: world + one agent process per robot + recorder + viewer on {args.scenario}",
        flush=True,
    )
    with tempfile.TemporaryDirectory(prefix=".demo-", dir=args.out) as work:
        staged = outputs(Path(work), stem)
        view = [] if args.no_view else view_flags()
        status = run_demo(args.scenario, args.mode, staged, view)
        if status != 0:
            return status
        final = outputs(args.out, stem)
        for what, path in staged.items():
            path.replace(final[what])
    width = max(len(str(p)) for p in final.values())
    lines = [f"  {path!s:<{width}}  {what}" for what, path in final.items()]
    print("\ndemo: wrote\n" + "\n".join(lines))
    print(f"(more on the log: pursuit log info {final['log']})")
    return 0


def run_demo(scenario: Path, mode: str, out: dict[str, Path], view: list[str]) -> int:
    """The run and its pictures, into the files of `out`; the exit status."""
    status = cli.main(
        [
            "up", str(scenario), "--mode", mode, "--record", str(out["log"]),
            "--summary", str(out["summary"]), "--port", "0", "--quiet", *view,
        ]
    )  # fmt: skip
    if status != 0:
        print(f"demo: pursuit up exited with {status}; nothing written", file=sys.stderr)
        return status
    status = cli.main(["plot", str(out["log"]), "-o", str(out["trajectories"]), "--ranges"])
    if status != 0:
        print(f"demo: pursuit plot exited with {status}; nothing written", file=sys.stderr)
    return status


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("demo: interrupted; the outputs of the last complete demo are left", file=sys.stderr)
        sys.exit(130)
