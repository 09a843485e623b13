"""How a sweep's rows are grouped and paired, for its tables and figures.

Variants are the (law, α₀) pairs. Two rows are the same case but for their guidance when every
other parameter of their case is equal (the same random draw, speed ratio, goal motion, seed):
that pairs a run with VPGL's run of the same case, or DPGL's +α₀ with its −α₀.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

Row = dict[str, Any]

MAX_EXACT_BINS = 6
"""Up to this many distinct values are their own bins; more go into 4 equal-width bins."""


def alpha_label(alpha: float | None) -> str:
    """α₀ as a signed fraction of π when it is one (π/2 … π/60), else in rad."""
    if alpha is None:
        return "mixed"
    if alpha == 0.0:
        return "0"
    for k in range(2, 61):
        if abs(abs(alpha) - math.pi / k) < 1e-6:
            return f"{'+' if alpha > 0 else '−'}π/{k}"
    return f"{alpha:+.3f}"


def variant(row: Row) -> str:
    law = str(row["law"])
    return law if law != "dpgl" else f"dpgl {alpha_label(row['alpha'])}"


def variant_order(rows: Iterable[Row]) -> list[str]:
    law_rank = {"vpgl": 0, "pn": 1, "dpgl": 2}
    keys = {(law_rank.get(str(r["law"]), 3), r["alpha"] or 0.0, variant(r)) for r in rows}
    return [k[2] for k in sorted(keys)]


def case_key(row: Row, drop: Sequence[str]) -> str:
    params = {k: v for k, v in json.loads(row["params"]).items() if k not in drop}
    return json.dumps([row["draw"], params], sort_keys=True)


def vpgl_ratios(rows: Sequence[Row]) -> dict[str, float]:
    """run_id -> capture time / VPGL's capture time in the same case (both captured)."""
    vpgl = {
        case_key(r, ("law", "alpha")): r["capture_time"]
        for r in rows
        if r["law"] == "vpgl" and r["captured"]
    }
    out = {}
    for r in rows:
        ref = vpgl.get(case_key(r, ("law", "alpha")))
        if r["captured"] and ref:
            out[r["run_id"]] = r["capture_time"] / ref
    return out


def quantiles(values: Sequence[float], qs: Sequence[float] = (0.1, 0.5, 0.9)) -> list[float]:
    return [float(np.quantile(values, q)) for q in qs] if values else [math.nan] * len(qs)


def fmt_num(x: float, digits: int = 1) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def fmt_pct(part: int, whole: int) -> str:
    return "–" if whole == 0 else f"{100.0 * part / whole:.1f} %"


def finished_ok(rows: Iterable[Row]) -> list[Row]:
    return [r for r in rows if r["error"] is None]


def bins(values: Sequence[float]) -> tuple[list[str], Callable[[float], str]]:
    """Labels and a binning function: the values themselves when few, else 4 equal bins."""
    distinct = sorted(set(values))
    if len(distinct) <= MAX_EXACT_BINS:
        return [f"{v:g}" for v in distinct], lambda v: f"{v:g}"
    lo, hi = distinct[0], distinct[-1]
    edges = np.linspace(lo, hi, 5)
    labels = [f"{edges[k]:.2f}–{edges[k + 1]:.2f}" for k in range(4)]

    def which(v: float) -> str:
        return labels[min(3, int(np.searchsorted(edges, v, side="right")) - 1)]

    return labels, which
