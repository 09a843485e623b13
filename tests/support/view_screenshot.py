"""`make screenshot`: docs/img/view.png, the viewer's page during a real-time run, taken by
Debian's chromium through tests/js/browser_check.mjs (which also clicks a robot, so the
picture shows a polar diagram)."""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

from services.runtime.children import Children
from services.runtime.zenoh_config import free_tcp_port, loopback_endpoint
from tests.support.js_clients import chromium_missing, run_js
from tests.support.processes import REPO, Procs

SCENARIO = REPO / "scenarios" / "swarm-chase.yaml"
WATCH_S = 16.0
"""wall s of the run before the picture (trails long enough to show the chase)"""


def main(out: Path) -> int:
    reason = chromium_missing()
    if reason is not None:
        print(f"screenshot: {reason}", file=sys.stderr)
        return 1
    endpoint = loopback_endpoint(free_tcp_port())
    http_port = free_tcp_port()
    logs = Path(tempfile.mkdtemp(prefix="pursuit-screenshot-"))
    try:
        with Children(grace=3.0) as children:
            procs = Procs(children, logs)
            procs.start("world", "world", str(SCENARIO), "--mode", "realtime", "--rate", "20",
                        "--time-scale", "2", "--listen", endpoint)  # fmt: skip
            procs.start("agents", "agents", "--all", "--connect", endpoint, "--quiet")
            procs.start("view", "view", "--connect", endpoint, "--http-port", str(http_port),
                        "--foxglove-port", str(free_tcp_port()), "--progress", "0")  # fmt: skip
            time.sleep(WATCH_S)
            got = run_js("browser_check.mjs", f"http://127.0.0.1:{http_port}/",
                         "--screenshot", str(out.resolve()), "--prefer-mode", "avoidance",
                         timeout=120)  # fmt: skip
        if got["_status"] != 0:
            print(f"screenshot: failed: {got['errors']}", file=sys.stderr)
            return 1
    finally:
        shutil.rmtree(logs, ignore_errors=True)
    print(f"screenshot: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img/view.png")))
