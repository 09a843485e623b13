"""`pursuit sweep report`: tables and figures of a results directory.

Variants are the (law, α₀) pairs. Comparisons are paired where the sweep allows it: two rows are
the same case but for their guidance when every other parameter of their case is equal (the
same random draw, speed ratio, goal motion, seed), so "t / t_VPGL" is a run's capture time over
VPGL's in that same case, and "lead faster" counts the cases where DPGL with α₀ leading the goal
captured sooner than with the opposite α₀. Capture times are in s; only captured runs enter the
time quantiles.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from services.sweep.results import read_rows
from services.sweep.sweep_file import SweepError

Row = dict[str, Any]

BEGIN = "<!-- sweep:begin -->"
END = "<!-- sweep:end -->"
FIGURE_TIMES = "sweep-capture-time.png"
FIGURE_RATES = "sweep-capture-rate.png"
MAX_EXACT_BINS = 6


@dataclass(frozen=True)
class ReportOptions:
    results: Path
    output: Path | None
    """Markdown file; None prints it"""
    figures: Path
    readme: Path | None = None
    """a Markdown file whose block between BEGIN and END gets the report"""


def write_report(options: ReportOptions) -> str:
    rows = read_rows(options.results)
    if not rows:
        raise SweepError(str(options.results), "", "no results (run `pursuit sweep run` first)")
    options.figures.mkdir(parents=True, exist_ok=True)
    draw_figures(rows, options.figures)
    base = options.output.parent if options.output is not None else Path.cwd()
    text = render(rows, _relative(options.figures, base))
    if options.output is None:
        print(text)
    else:
        options.output.parent.mkdir(parents=True, exist_ok=True)
        options.output.write_text(text)
    if options.readme is not None:
        where = options.readme.parent
        full = _relative(options.output, where) if options.output is not None else None
        block = render(rows, _relative(options.figures, where), heading_level=3, full=full)
        replace_block(options.readme, block)
    return text


def _relative(target: Path, start: Path) -> str:
    return Path(os.path.relpath(target.resolve(), start.resolve())).as_posix()


def replace_block(path: Path, block: str) -> None:
    """Put `block` between the BEGIN and END markers of `path` (both must be there once)."""
    text = path.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise SweepError(str(path), "", f"needs one {BEGIN} line and one {END} line after it")
    head, rest = text.split(BEGIN)
    _, tail = rest.split(END)
    path.write_text(f"{head}{BEGIN}\n{block.strip()}\n{END}{tail}")


# -- grouping ---------------------------------------------------------------------------------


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


def _variant_order(rows: Iterable[Row]) -> list[str]:
    law_rank = {"vpgl": 0, "pn": 1, "dpgl": 2}
    keys = {(law_rank.get(str(r["law"]), 3), r["alpha"] or 0.0, variant(r)) for r in rows}
    return [k[2] for k in sorted(keys)]


def _case_key(row: Row, drop: Sequence[str]) -> str:
    params = {k: v for k, v in json.loads(row["params"]).items() if k not in drop}
    return json.dumps([row["draw"], params], sort_keys=True)


def vpgl_ratios(rows: Sequence[Row]) -> dict[str, float]:
    """run_id -> capture time / VPGL's capture time in the same case (both captured)."""
    vpgl = {
        _case_key(r, ("law", "alpha")): r["capture_time"]
        for r in rows
        if r["law"] == "vpgl" and r["captured"]
    }
    out = {}
    for r in rows:
        ref = vpgl.get(_case_key(r, ("law", "alpha")))
        if r["captured"] and ref:
            out[r["run_id"]] = r["capture_time"] / ref
    return out


def _quantiles(values: Sequence[float], qs: Sequence[float] = (0.1, 0.5, 0.9)) -> list[float]:
    return [float(np.quantile(values, q)) for q in qs] if values else [math.nan] * len(qs)


def _num(x: float, digits: int = 1) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _pct(part: int, whole: int) -> str:
    return "–" if whole == 0 else f"{100.0 * part / whole:.1f} %"


def _ok(rows: Iterable[Row]) -> list[Row]:
    return [r for r in rows if r["error"] is None]


def _bins(values: Sequence[float]) -> tuple[list[str], Callable[[float], str]]:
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


# -- tables -----------------------------------------------------------------------------------


def _table(head: Sequence[str], body: Iterable[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines)


def table_variants(rows: Sequence[Row]) -> str:
    ratios = vpgl_ratios(rows)
    body = []
    by_variant = defaultdict(list)
    for r in rows:
        by_variant[variant(r)].append(r)
    for name in _variant_order(rows):
        group = by_variant[name]
        ok = _ok(group)
        caught = [r for r in ok if r["captured"]]
        faster = [r for r in ok if r["speed_ratio"] is not None and r["speed_ratio"] > 1.0]
        p10, p50, p90 = _quantiles([r["capture_time"] for r in caught])
        rel = [ratios[r["run_id"]] for r in caught if r["run_id"] in ratios]
        body.append(
            [
                name,
                str(len(group)),
                str(len(group) - len(ok)),
                _pct(len(caught), len(ok)),
                _pct(sum(1 for r in faster if r["captured"]), len(faster)),
                f"{_num(p10)} / {_num(p50)} / {_num(p90)}",
                _num(float(np.median(rel)), 3) if rel else "–",
                str(sum(r["collisions"] or 0 for r in ok)),
            ]
        )
    head = [
        "law, α₀",
        "runs",
        "failed",
        "captured",
        "captured, v_R > v_G",
        "capture time p10 / p50 / p90 (s)",
        "median t / t_VPGL",
        "collisions",
    ]
    return _table(head, body)


def table_by(rows: Sequence[Row], column: str, title: str) -> str:
    """Capture rate and median capture time per variant (rows) and `column` value (columns)."""
    ok = [r for r in _ok(rows) if r[column] is not None]
    if not ok:
        return ""
    numeric = all(isinstance(r[column], int | float) for r in ok)
    if numeric:
        labels, which = _bins([float(r[column]) for r in ok])
        key: Callable[[Row], str] = lambda r: which(float(r[column]))  # noqa: E731
    else:
        labels = sorted({str(r[column]) for r in ok})
        key = lambda r: str(r[column])  # noqa: E731
    cells: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for r in ok:
        cells[(variant(r), key(r))].append(r)
    body = []
    for name in _variant_order(ok):
        line = [name]
        for label in labels:
            group = cells[(name, label)]
            caught = [r["capture_time"] for r in group if r["captured"]]
            median = _num(float(np.median(caught))) if caught else "–"
            line.append(f"{_pct(len(caught), len(group))} · {median}" if group else "")
        body.append(line)
    return _table([f"{title} →", *labels], body)


def table_lead(rows: Sequence[Row]) -> str:
    """DPGL: α₀ leading the goal against α₀ lagging it, paired by case."""
    dpgl = [r for r in _ok(rows) if r["law"] == "dpgl" and r["alpha_lead"] is not None]
    if not dpgl:
        return ""
    ratios = vpgl_ratios(rows)
    pairs: dict[str, dict[str, Row]] = defaultdict(dict)
    for r in dpgl:
        key = _case_key(r, ("alpha",)) + f"|{abs(r['alpha']):.9f}"
        pairs[key][r["alpha_lead"]] = r
    body = []
    for size in sorted({abs(r["alpha"]) for r in dpgl}):
        line = [alpha_label(size).lstrip("+")]
        for side in ("lead", "lag"):
            group = [r for r in dpgl if r["alpha_lead"] == side and abs(r["alpha"]) == size]
            caught = [r for r in group if r["captured"]]
            rel = [ratios[r["run_id"]] for r in caught if r["run_id"] in ratios]
            median = _num(float(np.median([r["capture_time"] for r in caught]))) if caught else "–"
            line += [
                f"{len(group)}",
                _pct(len(caught), len(group)),
                median,
                _num(float(np.median(rel)), 3) if rel else "–",
            ]
        both = [
            p for k, p in pairs.items() if k.endswith(f"|{size:.9f}") and "lead" in p and "lag" in p
        ]
        wins = sum(
            1
            for p in both
            if p["lead"]["captured"]
            and (not p["lag"]["captured"] or p["lead"]["capture_time"] < p["lag"]["capture_time"])
        )
        line.append(f"{_pct(wins, len(both))} of {len(both)}")
        body.append(line)
    head = [
        "size of α₀",
        "lead runs",
        "lead captured",
        "lead median t (s)",
        "lead t / t_VPGL",
        "lag runs",
        "lag captured",
        "lag median t (s)",
        "lag t / t_VPGL",
        "lead faster (paired)",
    ]
    return _table(head, body)


def render(
    rows: Sequence[Row], figures: str, heading_level: int = 2, full: str | None = None
) -> str:
    """The report as Markdown; `figures` is the figures' directory relative to the report.
    With `full` (the path of the whole report) only the first two tables and the figures,
    then a link to it."""
    h = "#" * heading_level
    sweeps = sorted({str(r["sweep"]) for r in rows})
    ids = Counter(r["run_id"] for r in rows)
    failed = [r for r in rows if r["error"] is not None]
    parts = [
        f"{h} Sweep {', '.join(sweeps)}: {len(rows)} runs",
        f"{len(failed)} failed, {sum(n - 1 for n in ids.values())} duplicate rows; "
        f"{sum(r['wall_time'] or 0.0 for r in rows):.0f} s of run wall time in all. "
        "Capture times in s over the captured runs; a cell is *captured share · median "
        "capture time*.",
        f"{h}# Per law and α₀",
        table_variants(rows),
    ]
    lead = table_lead(rows)
    if lead:
        parts += [
            f"{h}# The sign of α₀ against the goal's heading (DPGL)",
            "*Lead*: α₀ turns the robot towards the side the goal moves to (the sign of "
            "sin(θ_G − λ₀)); *lead faster*: share of the paired cases (same case, opposite "
            "α₀) where leading captured sooner.",
            lead,
        ]
    if full is not None:
        parts.append(f"By speed ratio and by goal motion: [the whole report]({full}).")
    for column, title in (("speed_ratio", "v_R / v_G"), ("goal_motion", "goal motion")):
        if full is not None:
            break
        table = table_by(rows, column, title)
        if table:
            parts += [f"{h}# By {title}", table]
    if failed:
        kinds = Counter(str(r["error"]).split(":")[0] for r in failed)
        parts += [f"{h}# Failures", ", ".join(f"{k}: {n}" for k, n in kinds.most_common())]
    parts.append(
        f"![capture times]({figures}/{FIGURE_TIMES})\n![capture rates]({figures}/{FIGURE_RATES})"
    )
    return "\n\n".join(parts) + "\n"


# -- figures ----------------------------------------------------------------------------------


def draw_figures(rows: Sequence[Row], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    ok = _ok(rows)
    ratios = vpgl_ratios(ok)
    order = _variant_order(ok)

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
                q25, q50, q75 = _quantiles(values, (0.25, 0.5, 0.75))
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
    labels, which = (
        _bins([float(r["speed_ratio"]) for r in with_ratio]) if with_ratio else ([], str)
    )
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
