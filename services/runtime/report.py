"""How `pursuit sim`, `pursuit world` and `pursuit up` tell the end of a run: the same words
and the same table (docs/INTERFACES.md §4, the summary)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def counts(values: Mapping[str, int]) -> str:
    """`{'stale': 78, 'invalid': 2}` as `invalid 2, stale 78`; `none` when empty."""
    return ", ".join(f"{k} {v}" for k, v in sorted(values.items())) or "none"


def robots_named(robots: Mapping[str, int], most: int = 6) -> str:
    """` (robots s03, s07)`: the robots of `robots`, the first `most` by name and how many
    more; empty when there are none."""
    if not robots:
        return ""
    names = sorted(robots)
    more = f" and {len(names) - most} more" if len(names) > most else ""
    return f" (robot{'s' if len(names) > 1 else ''} {', '.join(names[:most])}{more})"


def ms(value: float | None) -> str:
    """A latency figure in ms, or `-` when there were no samples."""
    return "-" if value is None else f"{value:g} ms"


def end_lines(summary: Mapping[str, Any]) -> list[str]:
    """How the run ended: why, who captured the goal and when, the run's length."""
    captured = summary["captured_by"]
    ct = summary["capture_time"]
    if captured:
        first = f"captured by {captured[0]} at {ct:.2f} s"
        if len(captured) > 1:
            first += f" (then {', '.join(captured[1:])})"
    else:
        first = "not captured"
    return [
        f"{summary['scenario']}: {summary.get('end') or 'ended'}",
        f"  {first}; {summary['ticks']} ticks, {summary['sim_time']:.2f} s simulated in "
        f"{summary['wall_time']:.2f} s wall",
    ]


def robot_table(summary: Mapping[str, Any]) -> list[str]:
    """One header line and one line per robot of a docs/INTERFACES.md §4 summary: law,
    deviation α₀ (rad), capture time (s), range to the goal at the start and at the end (m; at
    capture for a captured robot), the smallest clearance to an obstacle (m) and the number of
    collisions.

    The path length is in the summary, not here: robots that never slow down all travel
    speed x time, the same figure for every one of them."""
    lines = [
        f"  {'robot':<10} {'law':<5} {'alpha':>8} {'t_capture':>10} {'r_start':>8} "
        f"{'r_final':>8} {'clearance':>9} {'coll':>4}"
    ]
    for r in summary["robots"]:
        t = "-" if r["capture_time"] is None else f"{r['capture_time']:.2f}"
        c = "-" if r["min_clearance"] is None else f"{r['min_clearance']:.2f}"
        start = r.get("start_range")
        s = "-" if start is None else f"{start:.2f}"
        lines.append(
            f"  {r['id']:<10} {r['law']:<5} {r['alpha']:>8.4f} {t:>10} {s:>8} "
            f"{r['final_range']:>8.2f} {c:>9} {r['collisions']:>4}"
        )
    return lines


def network_line(network: Mapping[str, Any]) -> str:
    """The world's network figures in one line."""
    latency = network["loop_latency_ms"]
    refused = network.get("agents_refused") or []
    lost = counts(network["agents_lost"]) + robots_named(network.get("agents_lost_by_robot", {}))
    return (
        f"  network: {network['commands_accepted']} commands taken, rejected "
        f"{counts(network['commands_rejected'])}; agents lost {lost}"
        f"; second agents refused {len(refused) or 'none'}; obs->cmd p50 {ms(latency['p50'])}, "
        f"p99 {ms(latency['p99'])}"
    )


def run_report(summary: Mapping[str, Any]) -> list[str]:
    """Every line a command prints at the end of a run."""
    lines = end_lines(summary) + robot_table(summary)
    if "network" in summary:
        lines.append(network_line(summary["network"]))
    return lines
