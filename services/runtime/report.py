"""The summary table that `pursuit sim`, `pursuit world` and `pursuit up` print."""

from __future__ import annotations

from typing import Any


def robot_table(summary: dict[str, Any]) -> list[str]:
    """One header line and one line per robot of a docs/INTERFACES.md §4 summary."""
    lines = [
        f"  {'robot':<10} {'law':<5} {'alpha':>8} {'t_capture':>10} {'path':>9} "
        f"{'clearance':>9} {'coll':>4} {'r_final':>8}"
    ]
    for r in summary["robots"]:
        t = "-" if r["capture_time"] is None else f"{r['capture_time']:.2f}"
        c = "-" if r["min_clearance"] is None else f"{r['min_clearance']:.2f}"
        lines.append(
            f"  {r['id']:<10} {r['law']:<5} {r['alpha']:>8.4f} {t:>10} {r['path_length']:>9.2f} "
            f"{c:>9} {r['collisions']:>4} {r['final_range']:>8.2f}"
        )
    return lines
