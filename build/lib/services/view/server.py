"""The viewer process: a zenoh client of one world serving a Foxglove WebSocket server
(`ws://HOST:FOXGLOVE_PORT`, foxglove_bridge.py) and the built-in page (`http://HOST:HTTP_PORT/`,
web.py), both fed from one `LiveRun` (live.py) that `Intake` (intake.py) fills.

It listens to the world's map, state, events and agent statuses (`pursuit/{w}/...`); the
observations and commands are not drawn, so not subscribed to (at 1000 robots they would cost
the viewer 40 000 samples a second). Read-only: it declares no publisher, and neither server
lets a client send anything on to zenoh. Every thread, socket, subscriber and token is closed
on the way out, whatever ends the run.
"""

from __future__ import annotations

import asyncio
import sys
import threading
import time
from dataclasses import dataclass

import zenoh

from pursuit_msgs import keys
from pursuit_msgs.errors import ConfigError
from services.runtime.liveliness import process_ident
from services.runtime.signals import StopFlag
from services.view.foxglove_bridge import FoxgloveBridge, FoxgloveOptions
from services.view.intake import Handle, Intake
from services.view.live import LiveRun
from services.view.web import PageServer, WebOptions

SWITCH_INTERVAL_S = 0.005
"""Python's default interpreter switch interval."""


@dataclass(frozen=True)
class ViewOptions:
    world: str
    web: WebOptions
    foxglove: FoxgloveOptions
    duration_s: float | None = None
    """stop after this many wall s; None: until a signal"""
    progress_s: float = 10.0
    """wall s between two progress lines on stderr; 0: quiet"""


def _handlers(live: LiveRun, bridge: FoxgloveBridge) -> dict[str, Handle]:
    def on_map(key: str, payload: bytes) -> None:
        live.put_map(payload)
        bridge.forward_map(payload)

    def on_state(key: str, payload: bytes) -> None:
        live.put_state(payload)
        bridge.forward_state(payload)

    def on_event(key: str, payload: bytes) -> None:
        live.put_event(payload)
        bridge.forward_event(payload)

    def on_status(key: str, payload: bytes) -> None:
        robot_id = keys.robot_id_of(key)
        if robot_id is not None:
            live.put_status(robot_id, payload)
            bridge.forward_status(robot_id, payload)

    return {"map": on_map, "state": on_state, "events": on_event, "status": on_status}


def _query_map(session: zenoh.Session, world: str, live: LiveRun, bridge: FoxgloveBridge) -> None:
    """The world's map queryable answers a viewer that starts after the world."""
    for reply in session.get(keys.map_key(world), timeout=1.0):
        if reply.ok is not None:
            payload = reply.ok.payload.to_bytes()
            live.put_map(payload)
            bridge.forward_map(payload)


def _start_foxglove(live: LiveRun, options: ViewOptions) -> FoxgloveBridge:
    try:
        return FoxgloveBridge(live, options.world, options.foxglove)
    except RuntimeError as exc:  # the SDK's error for a port in use or a bad address
        raise ConfigError(f"Foxglove server on {options.foxglove.host}:"
                          f"{options.foxglove.port}: {exc}") from None  # fmt: skip


async def serve(session: zenoh.Session, options: ViewOptions, stop: StopFlag) -> None:
    """Serve both kinds of viewer of `options.world` over `session` until `stop` is set or the
    duration passes. A port in use or a bad address: ConfigError, before anything runs."""
    live = LiveRun()
    bridge = _start_foxglove(live, options)
    page = PageServer(live, options.world, options.web)
    threads_stop = threading.Event()
    scenes = threading.Thread(target=bridge.run_scenes, args=(threads_stop,), name="scenes")
    intake: Intake | None = None
    drain: threading.Thread | None = None
    token = None
    try:
        try:
            http_port = await page.start()
        except OSError as exc:
            raise ConfigError(
                f"web server on {options.web.host}:{options.web.port}: {exc}"
            ) from None
        scenes.start()
        intake = Intake(session, options.world, _handlers(live, bridge))
        drain = threading.Thread(target=intake.run, args=(threads_stop,), name="intake")
        drain.start()
        ident = process_ident("view-")
        token = session.liveliness().declare_token(keys.alive_key(options.world, "viewer", ident))
        await asyncio.to_thread(_query_map, session, options.world, live, bridge)
        host = options.web.host
        print(
            f"pursuit view: world {options.world!r}: page http://{host}:{http_port}/ ,"
            f" Foxglove ws://{host}:{bridge.port}",
            file=sys.stderr,
            flush=True,
        )
        stopped = asyncio.Event()
        watcher = asyncio.create_task(_watch(stop, stopped, options, page, bridge))
        await page.run(stopped)
        await watcher
    finally:
        threads_stop.set()
        for thread in (drain, scenes):
            if thread is not None and thread.is_alive():
                thread.join()
        if intake is not None:
            intake.close()
        if token is not None:
            token.undeclare()
        await page.close()
        bridge.close()
    _report(page, bridge, live)


async def _watch(
    stop: StopFlag,
    stopped: asyncio.Event,
    options: ViewOptions,
    page: PageServer,
    bridge: FoxgloveBridge,
) -> None:
    """Sets `stopped` on a signal or after the duration; prints progress meanwhile."""
    started = last = time.monotonic()
    while not stop.is_set():
        now = time.monotonic()
        if options.duration_s is not None and now - started >= options.duration_s:
            break
        if options.progress_s > 0 and now - last >= options.progress_s:
            _report(page, bridge, page.live)
            last = now
        await asyncio.sleep(0.1)
    stopped.set()


def _report(page: PageServer, bridge: FoxgloveBridge, live: LiveRun) -> None:
    sent = sum(v.sent for v in page.viewers.values())
    dropped = sum(v.dropped for v in page.viewers.values())
    rejected = ", ".join(f"{k} {n}" for k, n in sorted(live.rejected.items())) or "none"
    print(
        f"pursuit view: {len(page.viewers)} pages ({sent} messages sent, {dropped} frames"
        f" skipped for slow pages), {page.frames_built} frames, {bridge.scenes} scenes;"
        f" rejected: {rejected}"
        + (f" (last: {live.last_rejection})" if live.last_rejection else ""),
        file=sys.stderr,
        flush=True,
    )
