"""`pursuit view` with real clients during real runs on 127.0.0.1: the Foxglove WebSocket client
of @foxglove/ws-protocol (node) and Debian's chromium driven by playwright-core; and the scene
that `pursuit up --record` writes, checked against Foxglove's own schema."""

from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
import urllib.request
from pathlib import Path
from typing import Any

import aiohttp
import jsonschema
import pytest

from pursuit_msgs import keys
from services.log.reader import LogReader
from services.runtime.zenoh_config import free_tcp_port
from tests.support.js_clients import (
    JS_DIR,
    foxglove_schema,
    require_chromium,
    require_node,
    run_js,
)
from tests.support.processes import REPO, Procs, wait_until

pytestmark = pytest.mark.e2e

ARENA = REPO / "tests" / "data" / "view-arena.yaml"
SMALL = REPO / "tests" / "data" / "e2e-small.yaml"
RATE_HZ = 20.0


def stats(http_port: int) -> dict[str, Any]:
    with urllib.request.urlopen(f"http://127.0.0.1:{http_port}/stats.json", timeout=5) as r:
        result: dict[str, Any] = json.load(r)
        return result


def start_watched_run(procs: Procs, endpoint: str) -> tuple[int, int]:
    """A real-time world of 6 robots, an agent host and a viewer; (http port, Foxglove port)
    once the viewer has states and statuses."""
    http_port, foxglove_port = free_tcp_port(), free_tcp_port()
    procs.start("world", "world", str(ARENA), "--mode", "realtime", "--rate", str(RATE_HZ),
                "--listen", endpoint)  # fmt: skip
    procs.start("agents", "agents", "--all", "--connect", endpoint, "--quiet")
    procs.start("view", "view", "--connect", endpoint, "--http-port", str(http_port),
                "--foxglove-port", str(foxglove_port), "--progress", "0")  # fmt: skip

    def ready() -> bool:
        try:
            received = stats(http_port)["received"]
        except OSError:
            return False
        return received.get("state", 0) > 10 and received.get("status", 0) > 10

    assert wait_until(ready, 60.0), procs.log("view") + procs.log("world")
    return http_port, foxglove_port


def test_foxglove_client_sees_channels_and_live_messages(procs: Procs, endpoint: str) -> None:
    require_node()
    _, foxglove_port = start_watched_run(procs, endpoint)
    got = run_js("foxglove_client.mjs", f"ws://127.0.0.1:{foxglove_port}", "4")
    assert got["_status"] == 0 and got["errors"] == [], got
    assert got["subprotocol"] == "foxglove.sdk.v1"
    assert got["serverInfo"]["capabilities"] == []  # nothing a client could publish
    channels = {c["topic"]: c for c in got["channels"]}
    w = keys.DEFAULT_WORLD
    assert channels[keys.scene_key(w)]["schemaName"] == "foxglove.SceneUpdate"
    assert channels[keys.state_key(w)]["schemaName"] == "pursuit_msgs.WorldState"
    assert channels[keys.events_key(w)]["schemaName"] == "pursuit_msgs.Event"
    statuses = [t for t in channels if t.endswith("/status")]
    assert len(statuses) == 6
    assert all(c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema"
               for c in channels.values())  # fmt: skip
    topics = got["topics"]
    # The world publishes 20 states/s: all reach Foxglove (under the 30/s cap); scenes at 10/s.
    # Rates are from first to last arrival, so a burst at the start may lift them a little.
    assert 12 <= topics[keys.state_key(w)]["rate"] <= 40, topics
    assert 5 <= topics[keys.scene_key(w)]["rate"] <= 15, topics
    assert any(topics.get(t, {}).get("count", 0) > 10 for t in statuses), topics
    assert got["invalid"] == {} and got["decodeErrors"] == 0  # every message fits its schema
    state = got["samples"][keys.state_key(w)]
    assert len(state["robots"]) == 6 and state["tick"] > 0
    ids = {e["id"] for e in got["samples"][keys.scene_key(w)]["entities"]}
    assert {"goal", "robot/r0", "robot/r5", "bounds", "trail/r0"} <= ids, ids
    assert any(i.startswith("obstacle/") for i in ids)  # a new subscriber gets the map
    assert "map" in {t.rsplit("/", 1)[-1] for t in topics}  # a late client gets the map
    # Garbage on Foxglove's socket: the server goes on serving the next client.
    asyncio.run(send_garbage(f"http://127.0.0.1:{foxglove_port}"))
    again = run_js("foxglove_client.mjs", f"ws://127.0.0.1:{foxglove_port}", "1")
    assert again["_status"] == 0 and again["serverInfo"] is not None


async def send_garbage(url: str) -> None:
    async with (
        aiohttp.ClientSession() as client,
        client.ws_connect(url, protocols=("foxglove.sdk.v1",)) as ws,
    ):
        for junk in (
            "not json",
            '{"op": "subscribe", "subscriptions": 7}',
            '{"op": "advertise", "channels": [{"id": 1, "topic": "pursuit/x/cmd"}]}',
        ):
            await ws.send_str(junk)
        await ws.send_bytes(b"\x01\xff\x00")
        with contextlib.suppress(TimeoutError):  # what it answers (status messages), briefly
            for _ in range(50):
                if (await ws.receive(timeout=0.5)).type != aiohttp.WSMsgType.TEXT:
                    break


def test_browser_draws_moving_robots_and_a_polar_diagram(procs: Procs, endpoint: str) -> None:
    """Then the world is restarted: the page starts over (new run, trails cleared)."""
    require_chromium()
    http_port, _ = start_watched_run(procs, endpoint)
    browser = subprocess.Popen(
        ["node", str(JS_DIR / "browser_check.mjs"), f"http://127.0.0.1:{http_port}/",
         "--wait", "1.5", "--await-reset", "60"],
        cwd=JS_DIR, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert browser.stdout is not None
        ready = json.loads(browser.stdout.readline() or "{}")
        assert ready.get("phase") == "ready", browser.stderr.read() if browser.stderr else ""
        world = next(c for c in procs.started if c.name == "world")
        procs.stop(world)  # a restarted world: its tick starts again from 0
        procs.start("world2", "world", str(ARENA), "--mode", "realtime", "--rate",
                    str(RATE_HZ), "--listen", endpoint)  # fmt: skip
        out, err = browser.communicate(timeout=120)
    finally:
        if browser.poll() is None:
            browser.kill()
            browser.wait()
    got = json.loads(out.splitlines()[-1])
    assert browser.returncode == 0 and got["errors"] == [], (got, err)
    assert got["status"] == 200 and got["console"] == []
    first, second = got["first"], got["second"]
    assert len(first["drawn"]) == 6 and first["inked"] == 6  # every robot drawn on the canvas
    assert second["tick"] > first["tick"] and second["frames"] > first["frames"] + 10
    assert got["moved"] >= 4  # robots move on the page (a captor or a blocked one may not)
    assert second["rows"] == 6 and second["trails"] == 7  # the table and every trail
    polar = got["polar"]
    assert polar["hidden"] is False and polar["robot"] == got["clicked"] == polar["focusRobot"]
    assert polar["inkedPixels"] > 1000  # H1, H2 and H are drawn
    reset = got["reset"]
    assert reset["gen"] > reset["before"]["gen"] and reset["bodyGen"] == str(reset["gen"])
    assert reset["drawn"] == 6 and reset["longest"] < reset["before"]["longest"]
    page = stats(http_port)
    assert page["frames_built"] > 0 and page["rejected"] == {}


def test_up_records_the_scene_and_prints_the_viewer(
    procs: Procs, free_port: int, tmp_path: Path
) -> None:
    require_node()
    log = tmp_path / "run.mcap"
    http_port, foxglove_port = free_tcp_port(), free_tcp_port()
    # Real time at 5x: the 20 s chase takes about 4 s of wall time, whatever the machine's load.
    child = procs.start(
        "up", "up", str(SMALL), "--record", str(log), "--port", str(free_port), "--quiet",
        "--mode", "realtime", "--rate", "20", "--time-scale", "5",
        "--view", "--http-port", str(http_port), "--foxglove-port", str(foxglove_port),
    )  # fmt: skip
    assert procs.wait(child, timeout=120) == 0, procs.log("up")
    out = procs.log("up")
    assert f"watch the run at http://127.0.0.1:{http_port}/" in out
    assert f"Foxglove: ws://127.0.0.1:{foxglove_port}" in out
    reader = LogReader(log)
    scene_key = keys.scene_key()
    assert reader.info().channels[scene_key].schema_name == "foxglove.SceneUpdate"
    schema = foxglove_schema("SceneUpdate")
    scenes = [m.json() for m in reader.messages({scene_key})]
    assert len(scenes) > 5
    for update in scenes:
        jsonschema.validate(update, schema)
    assert any(e["id"].startswith("obstacle/") for u in scenes for e in u["entities"])


def test_replay_view_shows_a_recorded_run(procs: Procs, tmp_path: Path) -> None:
    log = tmp_path / "small.mcap"
    sim = procs.start("sim", "sim", str(SMALL), "--out", str(log))
    assert procs.wait(sim, timeout=120) == 0, procs.log("sim")
    http_port, foxglove_port = free_tcp_port(), free_tcp_port()
    replay = procs.start(
        "replay", "replay", str(log), "--rate", "5", "--view", "--progress", "0",
        "--http-port", str(http_port), "--foxglove-port", str(foxglove_port),
    )  # fmt: skip

    def watching() -> bool:
        try:
            got = stats(http_port)
        except OSError:
            return False
        return got["received"].get("map", 0) >= 1 and got["received"].get("state", 0) > 50

    assert wait_until(watching, 60.0), procs.log("replay")
    assert stats(http_port)["rejected"] == {}
    procs.stop(replay)
    assert f"watch at http://127.0.0.1:{http_port}/" in procs.log("replay")
