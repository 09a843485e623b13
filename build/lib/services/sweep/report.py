"""`pursuit sweep report`: tables and figures of a results directory.

Rows are grouped and paired as `grouping.py` says: "t / t_VPGL" is a run's capture time over
VPGL's in the same case, and "lead faster" counts the cases where DPGL with α₀ leading the goal
captured sooner than with the opposite α₀. Capture times are in s; only captured runs enter the
time quantiles.
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from services.sweep.figures import FIGURE_RATES, FIGURE_TIMES, draw_figures
from services.sweep.grouping import (
    Row,
    alpha_label,
    bins,
    case_key,
    finished_ok,
    fmt_num,
    fmt_pct,
    quantiles,
    variant,
    variant_order,
    vpgl_ratios,
)
from services.sweep.results import latest_rows
from services.sweep.sweep_file import SweepError

BEGIN = "<!-- sweep:begin -->"
END = "<!-- sweep:end -->"


@dataclass(frozen=True)
class ReportOptions:
    results: Path
    output: Path | None
    """Markdown file; None prints it"""
    figures: Path
    readme: Path | None = None
    """a Markdown file whose block between BEGIN and END gets the report"""


def write_report(options: ReportOptions) -> str:
    rows = latest_rows(options.results)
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
    for name in variant_order(rows):
        group = by_variant[name]
        ok = finished_ok(group)
        caught = [r for r in ok if r["captured"]]
        faster = [r for r in ok if r["speed_ratio"] is not None and r["speed_ratio"] > 1.0]
        p10, p50, p90 = quantiles([r["capture_time"] for r in caught])
        rel = [ratios[r["run_id"]] for r in caught if r["run_id"] in ratios]
        body.append(
            [
                name,
                str(len(group)),
                str(len(group) - len(ok)),
                fmt_pct(len(caught), len(ok)),
                fmt_pct(sum(1 for r in faster if r["captured"]), len(faster)),
                f"{fmt_num(p10)} / {fmt_num(p50)} / {fmt_num(p90)}",
                fmt_num(float(np.median(rel)), 3) if rel else "–",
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
    ok = [r for r in finished_ok(rows) if r[column] is not None]
    if not ok:
        return ""
    numeric = all(isinstance(r[column], int | float) for r in ok)
    if numeric:
        labels, which = bins([float(r[column]) for r in ok])
        key: Callable[[Row], str] = lambda r: which(float(r[column]))  # noqa: E731
    else:
        labels = sorted({str(r[column]) for r in ok})
        key = lambda r: str(r[column])  # noqa: E731
    cells: dict[tuple[str, str], list[Row]] = defaultdict(list)
    for r in ok:
        cells[(variant(r), key(r))].append(r)
    body = []
    for name in variant_order(ok):
        line = [name]
        for label in labels:
            group = cells[(name, label)]
            caught = [r["capture_time"] for r in group if r["captured"]]
            median = fmt_num(float(np.median(caught))) if caught else "–"
            line.append(f"{fmt_pct(len(caught), len(group))} · {median}" if group else "")
        body.append(line)
    return _table([f"{title} →", *labels], body)


def table_lead(rows: Sequence[Row]) -> str:
    """DPGL: α₀ leading the goal against α₀ lagging it, paired by case."""
    dpgl = [r for r in finished_ok(rows) if r["law"] == "dpgl" and r["alpha_lead"] is not None]
    if not dpgl:
        return ""
    ratios = vpgl_ratios(rows)
    pairs: dict[str, dict[str, Row]] = defaultdict(dict)
    for r in dpgl:
        key = case_key(r, ("alpha",)) + f"|{abs(r['alpha']):.9f}"
        pairs[key][r["alpha_lead"]] = r
    body = []
    for size in sorted({abs(r["alpha"]) for r in dpgl}):
        line = [alpha_label(size).lstrip("+")]
        for side in ("lead", "lag"):
            group = [r for r in dpgl if r["alpha_lead"] == side and abs(r["alpha"]) == size]
            caught = [r for r in group if r["captured"]]
            rel = [ratios[r["run_id"]] for r in caught if r["run_id"] in ratios]
            median = (
                fmt_num(float(np.median([r["capture_time"] for r in caught]))) if caught else "–"
            )
            line += [
                f"{len(group)}",
                fmt_pct(len(caught), len(group)),
                median,
                fmt_num(float(np.median(rel)), 3) if rel else "–",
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
        line.append(f"{fmt_pct(wins, len(both))} of {len(both)}")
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
    failed = [r for r in rows if r["error"] is not None]
    parts = [
        f"{h} Sweep {', '.join(sweeps)}: {len(rows)} runs",
        f"{len(failed)} failed; "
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
