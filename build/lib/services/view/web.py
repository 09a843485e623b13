"""The built-in page: an HTTP server (aiohttp) that serves `static/` and pushes the run to each
page over a WebSocket at `/ws` (messages: services/view/page_frames.py).

Load: a ticker builds one frame per new state, at most `fps` a second whatever the world's
rate, encodes it once and offers it to every viewer. A viewer holds only the newest frame not
yet sent: a slow viewer skips frames (each one counted as dropped) instead of queueing them,
so memory stays one frame per viewer whatever the link. A send that takes longer than
`send_timeout_s` closes that viewer. At most `max_viewers` pages at once (503 past that).

Refusals, never a crash: unknown paths get 404, other methods 405, request bodies over
MAX_BODY_BYTES 413, over-long request lines or headers 400 (aiohttp's own limits); a WebSocket
message over MAX_WS_MESSAGE_BYTES closes that socket with 1009; a text message that is not
`{"select": ROBOT_ID | null}` gets an `error` message naming the problem, a binary one too,
and a page that sends more than MAX_BAD_MESSAGES of them is closed with 1008. A WebSocket from
a page of another origin is refused (403): the run is only shown to pages this server served.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import re
import time
from collections import deque
from dataclasses import dataclass
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from aiohttp import WSCloseCode, WSMsgType, web

from pursuit_msgs.models import ROBOT_ID_PATTERN, AgentStatus
from services.view import page_frames
from services.view.live import LiveRun, Snapshot

MAX_BODY_BYTES = 4096
MAX_WS_MESSAGE_BYTES = 4096
MAX_BAD_MESSAGES = 20
HELLO_MAX_AGE_S = 1.0
CONTROL_BACKLOG = 16
"""Control messages (hello, map, error) a viewer may have waiting; past that it is closed."""

STATIC_FILES = {
    "/": ("index.html", "text/html"),
    "/app.js": ("app.js", "text/javascript"),
    "/style.css": ("style.css", "text/css"),
}
_ROBOT_ID = re.compile(ROBOT_ID_PATTERN)
_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; connect-src 'self'",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-store",
}


@dataclass(frozen=True)
class WebOptions:
    host: str = "127.0.0.1"
    port: int = 8080
    """0: a free port (the bound one is returned by `PageServer.start`)"""
    fps: float = 30.0
    """frames a second to each page, at most"""
    max_viewers: int = 64
    send_timeout_s: float = 15.0


class Viewer:
    """One page: its newest unsent frame, its waiting control messages, its selection."""

    def __init__(self, ident: int, ws: web.WebSocketResponse) -> None:
        self.ident = ident
        self.ws = ws
        self.wake = asyncio.Event()
        self.control: deque[str] = deque()
        self.frame: str | None = None
        self.focus: str | None = None
        self.selected: str | None = None
        self.focus_of: AgentStatus | None = None
        self.focus_sent_none = False
        self.sent = 0
        self.dropped = 0
        self.bad_messages = 0
        self.overflowed = False

    def offer_frame(self, frame: str) -> None:
        if self.frame is not None:
            self.dropped += 1
        self.frame = frame
        self.wake.set()

    def offer_control(self, message: str, *, reset: bool = False) -> None:
        if reset:  # what was waiting belongs to the old run
            self.control.clear()
            self.frame = self.focus = None
            self.focus_of, self.focus_sent_none = None, False
        if len(self.control) >= CONTROL_BACKLOG:
            self.overflowed = True
        else:
            self.control.append(message)
        self.wake.set()

    def next_message(self) -> str | None:
        if self.control:
            return self.control.popleft()
        if self.focus is not None:
            message, self.focus = self.focus, None
            return message
        if self.frame is not None:
            message, self.frame = self.frame, None
            return message
        return None


class _CountBadRequests(logging.Filter):
    """aiohttp logs a request it refuses before routing (an over-long line or header: 400) with
    a traceback; count it as a refusal instead."""

    def __init__(self, refused: dict[str, int]) -> None:
        super().__init__()
        self._refused = refused

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage().startswith("Error handling request"):
            self._refused["400"] = self._refused.get("400", 0) + 1
            return False
        return True


class PageServer:
    def __init__(self, live: LiveRun, world: str, options: WebOptions) -> None:
        self.live = live
        self.world = world
        self.options = options
        self.viewers: dict[int, Viewer] = {}
        self._next_id = 0
        self.frames_built = 0
        self.refused: dict[str, int] = {}
        self._files = {
            path: (resources.files("services.view").joinpath("static", name).read_bytes(), ctype)
            for path, (name, ctype) in STATIC_FILES.items()
        }
        app = web.Application(client_max_size=MAX_BODY_BYTES)
        for path in self._files:
            app.router.add_get(path, self._static)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/stats.json", self._stats)
        app.router.add_get("/favicon.ico", self._no_icon)
        app.middlewares.append(self._count_refusals)
        self._quiet = _CountBadRequests(self.refused)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        self._last: Snapshot | None = None
        self._hello: tuple[tuple[int, int], float, str] | None = None
        self._last_frame: str | None = None
        """the newest frame built, which a page that joins gets at once"""

    async def start(self) -> int:
        """Bind and serve; the port bound."""
        logging.getLogger("aiohttp.server").addFilter(self._quiet)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.options.host, self.options.port, backlog=64)
        await site.start()
        server = site._server  # aiohttp keeps the listening sockets there
        sockets = getattr(server, "sockets", None) or []
        return int(sockets[0].getsockname()[1]) if sockets else self.options.port

    async def close(self) -> None:
        for viewer in list(self.viewers.values()):
            with contextlib.suppress(Exception):  # a socket already gone
                await viewer.ws.close(code=WSCloseCode.GOING_AWAY, message=b"server stopping")
        await self._runner.cleanup()
        logging.getLogger("aiohttp.server").removeFilter(self._quiet)

    # -------------------------------------------------------------------------- HTTP

    @web.middleware
    async def _count_refusals(self, request: web.Request, handler: Any) -> web.StreamResponse:
        try:
            response: web.StreamResponse = await handler(request)
        except web.HTTPException as exc:
            self.refused[str(exc.status)] = self.refused.get(str(exc.status), 0) + 1
            raise
        return response

    async def _static(self, request: web.Request) -> web.Response:
        body, ctype = self._files[request.path]
        return web.Response(body=body, content_type=ctype, charset="utf-8", headers=_HEADERS)

    async def _no_icon(self, request: web.Request) -> web.Response:
        return web.Response(status=204, headers=_HEADERS)

    async def _stats(self, request: web.Request) -> web.Response:
        """What the server did so far (for people, tests and the benchmark)."""
        body = {
            "world": self.world,
            "gen": self.live.gen,
            "frames_built": self.frames_built,
            "viewers": [
                {"id": v.ident, "sent": v.sent, "dropped": v.dropped, "bad": v.bad_messages}
                for v in self.viewers.values()
            ],
            "received": dict(self.live.received),
            "rejected": dict(self.live.rejected),
            "last_rejection": self.live.last_rejection,
            "refused": self.refused,
        }
        return web.json_response(body, headers=_HEADERS)

    def _same_origin(self, request: web.Request) -> bool:
        origin = request.headers.get("Origin")
        if origin is None:  # not a browser page: a tool or a test client
            return True
        return urlsplit(origin).netloc == request.host

    # --------------------------------------------------------------------- WebSocket

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        if not self._same_origin(request):
            raise web.HTTPForbidden(text="WebSocket from a page of another origin\n")
        if len(self.viewers) >= self.options.max_viewers:
            raise web.HTTPServiceUnavailable(
                text=f"already {self.options.max_viewers} viewers; try again later\n"
            )
        ws = web.WebSocketResponse(max_msg_size=MAX_WS_MESSAGE_BYTES, heartbeat=20.0)
        await ws.prepare(request)
        self._next_id += 1
        viewer = Viewer(self._next_id, ws)
        self.viewers[viewer.ident] = viewer
        snap = self._last or self.live.refresh()  # the ticker's, at most a frame old
        viewer.offer_control(self._hello_of(snap))
        if self._last_frame is None:
            self._last_frame = page_frames.frame(snap)
        if self._last_frame is not None:
            viewer.offer_frame(self._last_frame)
        sender = asyncio.create_task(self._send_loop(viewer))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    self._on_text(viewer, message.data)
                elif message.type == WSMsgType.BINARY:
                    self._bad(viewer, "binary messages are not accepted; send JSON text")
                if viewer.bad_messages > MAX_BAD_MESSAGES or viewer.overflowed:
                    await ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"too many errors")
                    break
        finally:
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
            del self.viewers[viewer.ident]
        return ws

    def _bad(self, viewer: Viewer, reason: str) -> None:
        viewer.bad_messages += 1
        viewer.offer_control(page_frames.error(reason))

    def _on_text(self, viewer: Viewer, text: str) -> None:
        try:
            request = json.loads(text)
        except ValueError:
            self._bad(viewer, 'not JSON; send {"select": ROBOT_ID} or {"select": null}')
            return
        if not isinstance(request, dict) or set(request) != {"select"}:
            self._bad(viewer, 'expected exactly {"select": ROBOT_ID} or {"select": null}')
            return
        selected = request["select"]
        if selected is not None and not (isinstance(selected, str) and _ROBOT_ID.match(selected)):
            self._bad(viewer, f"select: not a robot id: {str(selected)[:64]!r}")
            return
        viewer.selected = selected
        viewer.focus_of, viewer.focus_sent_none = None, False
        if self._last is not None:
            self._offer_focus(viewer, self._last)

    async def _send_loop(self, viewer: Viewer) -> None:
        ws = viewer.ws
        while not ws.closed:
            await viewer.wake.wait()
            viewer.wake.clear()
            while (message := viewer.next_message()) is not None:
                try:
                    await asyncio.wait_for(ws.send_str(message), self.options.send_timeout_s)
                except (TimeoutError, ConnectionError, RuntimeError):  # stalled or gone
                    await ws.close(code=WSCloseCode.TRY_AGAIN_LATER, message=b"too slow")
                    return
                viewer.sent += 1

    # ------------------------------------------------------------------------- ticker

    def _offer_focus(self, viewer: Viewer, snap: Snapshot) -> None:
        if viewer.selected is None:
            return
        status = snap.statuses.get(viewer.selected)
        if status is None:
            if not viewer.focus_sent_none:
                viewer.focus = page_frames.focus(viewer.selected, None)
                viewer.focus_sent_none = True
                viewer.wake.set()
        elif status is not viewer.focus_of:
            viewer.focus = page_frames.focus(viewer.selected, status)
            viewer.focus_of, viewer.focus_sent_none = status, False
            viewer.wake.set()

    def _hello_of(self, snap: Snapshot) -> str:
        """The hello of this run and map, rebuilt at most every HELLO_MAX_AGE_S however many
        viewers join (1000 trails take about 0.1 s to encode); the frames that follow bring
        the trails up to date."""
        key, now = (snap.gen, snap.map_version), time.monotonic()
        if self._hello is None or self._hello[0] != key or now - self._hello[1] > HELLO_MAX_AGE_S:
            self._hello = (key, now, page_frames.hello(snap, self._trails(snap), self.world))
        return self._hello[2]

    def _trails(self, snap: Snapshot) -> dict[str, list[tuple[float, float]]]:
        robots = len(snap.state.robots) if snap.state is not None else 0
        return self.live.trails(page_frames.trail_cap(robots + 1))

    def tick(self) -> None:
        """One round: decode what is new and offer it to every viewer."""
        snap = self.live.refresh()
        last, self._last = self._last, snap
        viewers = list(self.viewers.values())
        if last is not None and snap.gen != last.gen:
            reset = page_frames.hello(snap, self._trails(snap), self.world, reset=True)
            for viewer in viewers:
                viewer.offer_control(reset, reset=True)
        elif last is not None and snap.map_version != last.map_version:
            message = page_frames.map_message(snap)
            for viewer in viewers:
                viewer.offer_control(message)
        if not viewers:
            self._last_frame = None  # nobody to show it to: a page that joins gets a new one
        elif last is None or snap.version != last.version or snap.gen != last.gen:
            frame = page_frames.frame(snap)
            if frame is not None:
                self.frames_built += 1
                self._last_frame = frame
                for viewer in viewers:
                    viewer.offer_frame(frame)
        for viewer in viewers:
            self._offer_focus(viewer, snap)

    async def run(self, stopped: asyncio.Event) -> None:
        """Tick at the frame rate until `stopped` is set."""
        period = 1.0 / self.options.fps
        loop = asyncio.get_running_loop()
        next_at = loop.time()
        while not stopped.is_set():
            self.tick()
            next_at = max(next_at + period, loop.time())
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stopped.wait(), next_at - loop.time())
