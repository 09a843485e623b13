"""What the benchmarks read of a process from /proc: CPU seconds and resident memory.

Resident memory (RSS) counts every page a process maps, the shared libraries' too: ten
processes of one interpreter with numpy, numba and zenoh each count the same ~120 MiB of
library text. Their sum overstates what the processes take together; the proportional set
size (PSS: each shared page divided among the processes that map it) adds up.

Each returns None once the process is gone (its /proc entry with it)."""

from __future__ import annotations

import os
import re
from pathlib import Path


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of process `pid` (all its threads), s."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_kib(pid: int) -> int | None:
    """Resident memory (VmRSS) of process `pid` now, KiB."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    match = re.search(r"^VmRSS:\s+(\d+) kB", text, re.M)
    return int(match.group(1)) if match else None


def peak_rss_mb(pid: int) -> float | None:
    """Peak resident memory (VmHWM) of process `pid`, MiB."""
    return _kib_field(f"/proc/{pid}/status", "VmHWM:")


def pss_mb(pid: int) -> float | None:
    """Proportional set size of process `pid` now (its private pages, and its share of each
    page it shares with other processes), MiB; summed over processes, the memory they take."""
    return _kib_field(f"/proc/{pid}/smaps_rollup", "Pss:")


def _kib_field(path: str, name: str) -> float | None:
    """The `name` line's kB figure of a /proc file, MiB; None once the process is gone."""
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith(name):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
