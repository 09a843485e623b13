"""The page server in-process, with a real HTTP and WebSocket client (aiohttp): a late viewer
gets the map and a frame at once, frames follow new states, a new run resets the page, a slow
viewer holds one frame, and bad requests of every kind get a clear refusal."""

from __future__ import annotations

import asyncio
import json
import socket
from collections.abc import Awaitable, Callable
from typing import Any

import aiohttp

from services.view.live import LiveRun
from services.view.web import MAX_BAD_MESSAGES, PageServer, Viewer, WebOptions
from tests.support.view_messages import map_payload, state_payload, status_payload

Check = Callable[[PageServer, str, aiohttp.ClientSession], Awaitable[None]]


def serve(check: Check, live: LiveRun | None = None, timeout: float = 20.0, **options: Any) -> None:
    async def main() -> None:
        page = PageServer(live or LiveRun(status_refresh_s=0.0), "default",
                          WebOptions(port=0, **options))  # fmt: skip
        port = await page.start()
        try:
            async with aiohttp.ClientSession() as client:
                await asyncio.wait_for(check(page, f"http://127.0.0.1:{port}", client), timeout)
        finally:
            await page.close()

    asyncio.run(main())


async def receive(ws: aiohttp.ClientWebSocketResponse, kind: str) -> dict[str, Any]:
    while True:
        message = await ws.receive(timeout=5)
        assert message.type == aiohttp.WSMsgType.TEXT, message
        data: dict[str, Any] = json.loads(message.data)
        if data["type"] == kind:
            return data


def test_late_viewer_gets_map_trails_and_frame_then_follows_and_resets() -> None:
    live = LiveRun(status_refresh_s=0.0)
    live.put_map(map_payload())
    for k in range(1, 4):
        live.put_state(state_payload(k, dx=k))
        live.refresh()
    live.put_status("r1", status_payload("r1", mode="avoidance"))

    async def check(page: PageServer, url: str, client: aiohttp.ClientSession) -> None:
        async with client.ws_connect(url + "/ws") as ws:
            hello = await receive(ws, "hello")
            assert hello["map"]["obstacles"][0]["id"] == "c0"
            assert len(hello["trails"]["r0"]) == 3 and "dpgl" in hello["palette"]["laws"]
            frame = await receive(ws, "frame")
            assert frame["tick"] == 3 and [r[0] for r in frame["robots"]] == ["r0", "r1", "r2"]
            live.put_state(state_payload(4, dx=4))
            page.tick()
            frame = await receive(ws, "frame")
            assert frame["tick"] == 4 and frame["robots"][1][6] == "avoidance"
            await ws.send_str('{"select": "r1"}')
            page.tick()
            focus = await receive(ws, "focus")
            assert focus["robot"] == "r1" and focus["status"]["blocked"] == [[0.1, 0.6]]
            live.put_state(state_payload(0))  # a new run
            page.tick()
            reset = await receive(ws, "reset")
            assert reset["gen"] == 1 and reset["trails"]["r1"] == [[1.0, 0.0]]  # old trail gone
            assert (await receive(ws, "frame"))["tick"] == 0

    serve(check, live)


def test_bad_input_gets_a_clear_refusal_and_the_server_goes_on() -> None:
    async def check(page: PageServer, url: str, client: aiohttp.ClientSession) -> None:
        async with client.ws_connect(url + "/ws") as ws:
            await receive(ws, "hello")
            bad = ["not json", "[1]", '{"select": 5}', '{"select": "a/b"}', '{"x": 1}']
            for text in bad:
                await ws.send_str(text)
            await ws.send_bytes(b"\x00\xff")
            errors = [(await receive(ws, "error"))["error"] for _ in range(len(bad) + 1)]
            assert errors[0].startswith("not JSON") and "not a robot id: 'a/b'" in errors[3]
            assert errors[-1].startswith("binary messages")
        async with client.ws_connect(url + "/ws") as ws:
            await ws.send_str("x" * 100_000)  # over the message limit: closed with 1009
            while (message := await ws.receive(timeout=5)).type == aiohttp.WSMsgType.TEXT:
                pass  # the hello that was on its way
            assert message.type == aiohttp.WSMsgType.CLOSE and ws.close_code == 1009
        async with client.ws_connect(url + "/ws") as ws:
            for _ in range(MAX_BAD_MESSAGES + 2):
                await ws.send_str("?")
            while (message := await ws.receive(timeout=5)).type == aiohttp.WSMsgType.TEXT:
                pass
            assert ws.close_code == 1008
        statuses = {}
        for name, request in {
            "unknown": client.get(url + "/etc/passwd"),
            "post": client.post(url + "/", data=b"x" * 100_000),
            "long line": client.get(url + "/" + "a" * 20_000),
            "big header": client.get(url + "/", headers={"X-Big": "b" * 20_000}),
            "other origin": client.get(url + "/ws", headers={"Origin": "http://elsewhere.test"}),
        }.items():
            async with request as response:
                statuses[name] = response.status
        assert statuses == {"unknown": 404, "post": 405, "long line": 400, "big header": 400,
                            "other origin": 403}  # fmt: skip
        async with client.get(url + "/") as response:  # still serving
            assert response.status == 200 and "pursuit view" in await response.text()
            assert "default-src 'self'" in response.headers["Content-Security-Policy"]
        async with client.get(url + "/stats.json") as response:
            stats = await response.json()
        assert stats["refused"]["404"] == 1 and stats["refused"]["400"] == 2

    serve(check)


def test_too_many_viewers_are_turned_away() -> None:
    async def check(page: PageServer, url: str, client: aiohttp.ClientSession) -> None:
        async with client.ws_connect(url + "/ws"):
            try:
                async with client.ws_connect(url + "/ws"):
                    raise AssertionError("a second viewer was let in")
            except aiohttp.WSServerHandshakeError as exc:
                assert exc.status == 503

    serve(check, max_viewers=1)


def test_a_page_that_never_reads_skips_frames_and_the_others_go_on() -> None:
    """A raw socket completes the WebSocket handshake and then reads nothing: its frames are
    skipped (counted) once the socket buffers are full, while a reading page gets every
    round's newest frame."""
    live = LiveRun(status_refresh_s=0.0)

    async def check(page: PageServer, url: str, client: aiohttp.ClientSession) -> None:
        host, port = url.removeprefix("http://").split(":")
        raw = socket.socket()
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # fills up sooner
        raw.connect((host, int(port)))
        reader, writer = await asyncio.open_connection(sock=raw)
        writer.write(
            b"GET /ws HTTP/1.1\r\nHost: " + host.encode() + b"\r\nUpgrade: websocket\r\n"
            b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            b"Sec-WebSocket-Version: 13\r\n\r\n"
        )
        assert b" 101 " in await reader.readuntil(b"\r\n\r\n")
        async with client.ws_connect(url + "/ws") as ws:
            await receive(ws, "hello")
            slow = min(page.viewers.values(), key=lambda v: v.ident)
            rounds = 0
            while slow.dropped < 5 and rounds < 400:  # frames of 2000 robots, 110 kB each
                rounds += 1
                live.put_state(state_payload(rounds, robots=2000, dx=0.01 * rounds))
                page.tick()
                frame = await receive(ws, "frame")
                assert frame["tick"] == rounds  # the reading page is never behind
            assert slow.dropped >= 5 and slow.sent < rounds, (rounds, slow.sent)
            assert slow.frame is not None and slow.next_message() is not None  # one held
        writer.close()

    serve(check, live, timeout=60.0)


def test_a_slow_viewer_holds_only_the_newest_frame() -> None:
    viewer = Viewer(1, None)  # type: ignore[arg-type]
    for k in range(100):
        viewer.offer_frame(f"frame {k}")
    assert viewer.dropped == 99 and viewer.next_message() == "frame 99"
    assert viewer.next_message() is None
    viewer.offer_control("hello")
    viewer.offer_frame("frame 100")
    assert viewer.next_message() == "hello"  # control messages first
    viewer.offer_control("reset", reset=True)  # a new run: the old frame goes
    assert viewer.next_message() == "reset" and viewer.next_message() is None
