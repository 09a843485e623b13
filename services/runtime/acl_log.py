"""zenoh's access-control refusals, counted: an operator sees an attack instead of nothing.

A router with `access_control` drops what a login may not do without telling anyone: the
sender gets no error, the receiver never sees it. zenoh reports each decision only in its log,
at trace level, under the target `ACL_TARGET` ("... is unauthorized to Put (ingress) on KEY";
allowed messages are logged there too, as "... is authorized to ..."). When zenoh first sees a
key expression it works out, and logs, the decision for every kind of message on it ("caching
permissions for `KEY`" and the nine decisions after it): those are not refusals of anything
sent, and are not counted. `DenialWatch` turns that log on for this target only, reads it from
a pipe on a thread of its own and counts the refusals per kind of message, so the process can
report them (the world: `access_denied` Events, rate-limited, and `access_denied` in its
summary).

zenoh-python writes its log to file descriptor 1. The watch points descriptor 1 at a file in
memory of its own (`memfd_create`; a temporary file where there is none) and Python's
`sys.stdout` at a copy of the original, so the process's own output is unchanged; the log
lines that are not access decisions (zenoh's warnings and errors) are passed on to stderr.

Costs (docs/ROBUSTNESS.md, "Refusals"): zenoh formats one log line per message it routes, the
allowed ones included (its access-control decisions are all at trace level, under one target:
no filter keeps only the refusals), and writes each with a system call of its own: a write to
a file in memory costs it less than one into a pipe (a refused put cost the router 4.3 to 4.9
us in all with this watch, 5.1 to 7.1 us through a pipe, and 0.6 to 0.8 us without the log).
The reader takes what has gathered at most every `READ_PAUSE_S` (one read and one hold of
the interpreter lock per pause, not one per line), frees the bytes it has read (`punch_hole`:
the file's memory stays the size of one pause's lines), and counts the refusals a kind at a
time (`_refusals`: a few passes of C over a read) rather than a regular expression over every
line; lines are split one by one only around a caching line.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import io
import json
import os
import re
import sys
import tempfile
import threading
import time
from collections import Counter
from types import TracebackType
from typing import TextIO

import zenoh

from services.runtime.rate_limit import RateLimitedCounter, Report

ACL_TARGET = "zenoh::net::routing::interceptor::access_control"
DENIED = b"is unauthorized to "
ALLOWED = b"is authorized to "
READ_BYTES = 1 << 20
READ_PAUSE_S = 0.01
"""wall s the reader lets lines gather between two reads"""
DECIDED = b"authorized to "
"""in every decision line, allowed or not (one count for both)"""
_ANSI = re.compile(rb"\x1b\[[0-9;]*m")
_DECISION = re.compile(rb"is unauthorized to (.+?) \((ingress|egress)\) on (\S+)")
CACHING = b"caching permissions for `"
_CACHING = re.compile(rb"ACL \((ingress|egress)\): caching permissions for `([^`]*)`")
CACHE_LINES = 12
"""decision lines zenoh logs after `CACHING` for one key expression (9 message kinds)"""


_FALLOC_FL_KEEP_SIZE, _FALLOC_FL_PUNCH_HOLE = 0x01, 0x02
_libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
_fallocate = getattr(_libc, "fallocate", None)
if _fallocate is not None:
    _fallocate.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]


def punch_hole(fd: int, offset: int, length: int) -> bool:
    """Free the bytes [offset, offset + length) of file `fd` (they read as zeros after; the
    file keeps its size): True if the system did."""
    if _fallocate is None or length <= 0:
        return False
    return _fallocate(fd, _FALLOC_FL_PUNCH_HOLE | _FALLOC_FL_KEEP_SIZE, offset, length) == 0


def _log_file() -> int:
    """A descriptor of an empty file in memory (or on disk, where there is no memfd)."""
    memfd_create = getattr(os, "memfd_create", None)
    if memfd_create is not None:
        with contextlib.suppress(OSError):
            return int(memfd_create("pursuit-acl-log", os.MFD_CLOEXEC))
    with tempfile.TemporaryFile() as f:  # unlinked already; the duplicate keeps it open
        return os.dup(f.fileno())


def has_access_control(config: zenoh.Config) -> bool:
    return json.loads(config.get_json("access_control/enabled")) is True


def behind_access_control(config: zenoh.Config) -> bool:
    """Whether a process of `config` works under an access list: its own (the router) or its
    router's (it logs in with a user name: the secure profile's clients)."""
    if has_access_control(config):
        return True
    try:
        return json.loads(config.get_json("transport/auth/usrpwd/user")) is not None
    except zenoh.ZError:  # no such entry in this zenoh's config
        return False


def log_filter(existing: str | None) -> str:
    """A RUST_LOG value with the access-control decisions at trace level: `existing` (the
    user's own, if any; zenoh's errors otherwise) plus this target."""
    base = existing or "error"
    return f"{base},{ACL_TARGET}=trace"


def _refusals(lines: bytes) -> tuple[Counter[str], dict[str, str]]:
    """The refusals in `lines` per kind of message ("Put (ingress)"), and the key of the last
    of each. One kind at a time: the first refusal left names it, `bytes.count` counts its
    lines, the last one gives its key, and `bytes.replace` takes them out of what is left to
    look at. A flood is one kind or a few, so a read of thousands of lines costs a few passes
    of C over its bytes, not a step of Python per line."""
    kinds: Counter[str] = Counter()
    last: dict[str, str] = {}
    at = lines.find(DENIED)
    while at >= 0:
        end = lines.find(b"\n", at)
        end = len(lines) if end < 0 else end
        match = _DECISION.match(_ANSI.sub(b"", lines[at:end]))
        if match is None:
            kinds["unparsed"] += 1
            last["unparsed"] = ""
            lines = lines[:at] + lines[at + len(DENIED) :]
            at = lines.find(DENIED, at)
            continue
        what, flow, _ = match.groups()
        kind = f"{what.decode(errors='replace')} ({flow.decode()})"
        marker = DENIED + what + b" (" + flow + b") on "
        kinds[kind] += lines.count(marker)
        final = lines.rfind(marker) + len(marker)
        final_end = lines.find(b"\n", final)
        key = lines[final : len(lines) if final_end < 0 else final_end]
        last[kind] = _ANSI.sub(b"", key).strip().decode(errors="replace")
        lines = lines.replace(marker, b"")
        at = lines.find(DENIED)
    return kinds, last


class DenialWatch:
    """Counts access-control refusals logged by this process's zenoh router. Start it (a
    `with` block) before the session opens; zenoh's log can be set up once per process."""

    def __init__(self, report_interval_s: float = 1.0) -> None:
        self.denied = 0
        self._counter = RateLimitedCounter(report_interval_s)
        self._due: list[Report] = []
        self._caching: tuple[bytes, bytes] = (b"", b"")
        """(b"(flow)", key) whose permissions zenoh is caching"""
        self._caching_left = 0
        self._lock = threading.Lock()
        self._reader: threading.Thread | None = None
        self._log_fd = -1
        self._closing = threading.Event()
        self._saved_stdout = -1
        self._old_sys_stdout: TextIO = sys.stdout
        self._stdout: io.TextIOWrapper | None = None

    def __enter__(self) -> DenialWatch:
        self._log_fd = _log_file()
        sys.stdout.flush()
        self._saved_stdout = os.dup(1)
        os.dup2(self._log_fd, 1)
        self._old_sys_stdout = sys.stdout
        self._stdout = io.TextIOWrapper(
            os.fdopen(os.dup(self._saved_stdout), "wb", buffering=0),
            encoding="utf-8",
            line_buffering=True,
        )
        sys.stdout = self._stdout
        os.environ["RUST_LOG"] = log_filter(os.environ.get("RUST_LOG"))
        zenoh.try_init_log_from_env()
        self._reader = threading.Thread(target=self._read, name="acl-log", daemon=True)
        self._reader.start()
        return self

    def by_kind(self) -> dict[str, int]:
        """Refusals so far per (message kind, flow), e.g. 'Put (ingress)'."""
        with self._lock:
            return dict(self._counter.totals)

    def reports(self, now: float, *, flush: bool = False) -> list[str]:
        """Lines to report at wall time `now` (s): at most one per kind per interval."""
        with self._lock:
            due, self._due = self._due, []
            due += self._counter.due(now, flush=flush)
        return [
            f"{r.since_last} refused: {r.reason} (total {r.total}); last on {r.detail}" for r in due
        ]

    def _read(self) -> None:
        """Read the log file from where the last read ended (zenoh's writes advance the
        descriptor's own offset; `pread` leaves it alone) and free what was read, until the
        watch closes; then once more, to its end."""
        offset = freed = 0
        rest = b""
        while True:
            closing = self._closing.is_set()
            try:
                chunk = os.pread(self._log_fd, READ_BYTES, offset)
            except OSError:
                return
            if chunk:
                offset += len(chunk)
                data = rest + chunk
                cut = data.rfind(b"\n") + 1
                lines, rest = data[:cut], data[cut:]
                self._take(lines)
                if punch_hole(self._log_fd, freed, offset - freed):
                    freed = offset
                if len(chunk) == READ_BYTES:
                    continue  # more is waiting
            if closing:
                return
            self._closing.wait(READ_PAUSE_S)

    def _take(self, lines: bytes) -> None:
        if CACHING in lines or self._caching_left:
            lines = self._without_cache_decisions(_ANSI.sub(b"", lines))
        kinds, last = _refusals(lines)
        denied = kinds.total()
        if denied:
            now = time.monotonic()
            with self._lock:
                self.denied += denied
                for kind, n in kinds.items():
                    report = self._counter.count(None, kind, last[kind], now, n)
                    if report is not None:
                        self._due.append(report)
        if lines.count(DECIDED) < lines.count(b"\n"):
            # Something else: zenoh's warnings and errors belong on stderr.
            other = [
                line
                for line in lines.splitlines(keepends=True)
                if DENIED not in line and ALLOWED not in line
            ]
            os.write(2, b"".join(other))

    def _without_cache_decisions(self, lines: bytes) -> bytes:
        """`lines` without the decisions zenoh logs while caching a key expression's
        permissions: after its `caching permissions` line, of the same flow and key, at most
        `CACHE_LINES` (the state carries over from one read to the next)."""
        out = []
        for line in lines.splitlines(keepends=True):
            started = _CACHING.search(line) if CACHING in line else None
            if started is not None:
                flow, key = started.groups()
                self._caching = (b"(" + flow + b")", key)
                self._caching_left = CACHE_LINES
                continue
            if self._caching_left and b"Using cached result" not in line:
                flow, key = self._caching
                decision = DENIED in line or ALLOWED in line
                if decision and flow in line and line.rstrip().endswith(key):
                    self._caching_left -= 1
                    continue
            out.append(line)
        return b"".join(out)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # zenoh's logger keeps writing to descriptor 1 until the process ends: point it back at
        # the original stdout, then let the reader take the rest of the file and end.
        sys.stdout.flush()
        os.dup2(self._saved_stdout, 1)
        os.close(self._saved_stdout)
        self._closing.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        os.close(self._log_fd)
        sys.stdout = self._old_sys_stdout
        if self._stdout is not None:
            self._stdout.close()
