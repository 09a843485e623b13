"""The figures of `pursuit sweep report`: capture-time distributions (relative to VPGL in the
same case when the sweep pairs them) and capture time against α₀; capture rate against the
speed ratio, and collisions per run (or, without obstacles, capture time against the ratio)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from services.sweep.grouping import (
    Row,
    bins,
    finished_ok,
    quantiles,
    variant,
    variant_order,
    vpgl_ratios,
)

FIGURE_TIMES = "sweep-capture-time.png"
FIGURE_RATES = "sweep-capture-rate.png"


def draw_figures(rows: Sequence[Row], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ok = finished_ok(rows)
    ratios = vpgl_ratios(ok)
    order = variant_order(ok)

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    paired = bool(ratios)
    for name in order:
        values = sorted(
            ratios[r["run_id"]] if paired else r["capture_time"]
            for r in ok
            if variant(r) == name and r["captured"] and (not paired or r["run_id"] in ratios)
        )
        if values:
            left.step(values, np.arange(1, len(values) + 1) / len(values), where="post", label=name)
    left.set_xscale("log")
    if paired:
        ticks = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, 8.0]
        left.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(ticks))
        left.xaxis.set_major_formatter(matplotlib.ticker.FixedFormatter([f"{t:g}" for t in ticks]))
        left.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    left.set_xlabel("capture time / VPGL's in the same case" if paired else "capture time (s)")
    left.set_ylabel("share of captured runs")
    left.set_title("capture-time distribution")
    left.grid(alpha=0.3)
    left.legend(fontsize=7)
    for side, marker in (("lead", "o"), ("lag", "s")):
        alphas = sorted({abs(r["alpha"]) for r in ok if r["alpha_lead"] == side})
        xs, med, lo, hi = [], [], [], []
        for a in alphas:
            values = [
                ratios[r["run_id"]] if paired else r["capture_time"]
                for r in ok
                if r["alpha_lead"] == side
                and abs(r["alpha"]) == a
                and r["captured"]
                and (not paired or r["run_id"] in ratios)
            ]
            if values:
                q25, q50, q75 = quantiles(values, (0.25, 0.5, 0.75))
                xs.append(a if side == "lead" else -a)
                med.append(q50)
                lo.append(q50 - q25)
                hi.append(q75 - q50)
        if xs:
            right.errorbar(xs, med, yerr=[lo, hi], marker=marker, ls="-", capsize=3, label=side)
    if paired:
        right.axhline(1.0, color="grey", lw=0.8, label="VPGL")
    right.set_xlabel("α₀ (rad), positive: leading the goal")
    right.set_ylabel("median (IQR) " + ("t / t_VPGL" if paired else "capture time (s)"))
    right.set_title("DPGL capture time against α₀")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / FIGURE_TIMES, dpi=110)
    plt.close(fig)

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    with_ratio = [r for r in ok if r["speed_ratio"] is not None]
    labels, which = bins([float(r["speed_ratio"]) for r in with_ratio]) if with_ratio else ([], str)
    width = 0.8 / max(1, len(order))
    lowest = 100.0
    medians: dict[str, list[float]] = {}
    for k, name in enumerate(order):
        rates, times = [], []
        for label in labels:
            group = [
                r for r in with_ratio if variant(r) == name and which(r["speed_ratio"]) == label
            ]
            caught = [r["capture_time"] for r in group if r["captured"]]
            rates.append(100.0 * len(caught) / len(group) if group else math.nan)
            times.append(float(np.median(caught)) if caught else math.nan)
        lowest = min([lowest, *[x for x in rates if math.isfinite(x)]])
        medians[name] = times
        positions = np.arange(len(labels)) + (k - (len(order) - 1) / 2) * width
        left.bar(positions, rates, width=width, label=name)
    left.set_xticks(range(len(labels)), labels)
    left.set_ylim(max(0.0, lowest - 5.0), 100.5)
    left.set_xlabel("v_R / v_G")
    left.set_ylabel("captured (%)")
    left.set_title("capture rate")
    left.grid(alpha=0.3, axis="y")
    left.legend(fontsize=7, loc="lower right")
    if any(r["n_obstacles"] for r in ok):
        collisions = [sum(r["collisions"] or 0 for r in ok if variant(r) == name) for name in order]
        runs = [sum(1 for r in ok if variant(r) == name) for name in order]
        right.bar(range(len(order)), [c / max(1, n) for c, n in zip(collisions, runs, strict=True)])
        right.set_xticks(range(len(order)), order, rotation=30, ha="right", fontsize=8)
        right.set_ylabel("collisions per run")
        right.set_title(f"collisions ({sum(collisions)} in {sum(runs)} runs)")
        right.grid(alpha=0.3, axis="y")
    else:  # no obstacles, so no collisions to show: the capture time instead
        for name in order:
            right.plot(labels, medians[name], marker="o", label=name)
        right.set_xlabel("v_R / v_G")
        right.set_ylabel("median capture time (s)")
        right.set_title("capture time (no obstacles: no collisions)")
        right.grid(alpha=0.3)
        right.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / FIGURE_RATES, dpi=110)
    plt.close(fig)
