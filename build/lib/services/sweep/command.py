"""`pursuit sweep run|report`: many headless runs on local processes or a Dask cluster, one
Parquet row per run, and the tables and figures of a results directory (docs/SWEEPS.md)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from services.runtime.signals import exit_status, stop_on_signals


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (got {value})")
    return value


def local_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def configure(parser: argparse.ArgumentParser) -> None:
    verbs = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    run = verbs.add_parser("run", help="run a sweep file's cases", description="run a sweep")
    run.add_argument("sweep", type=Path, help="sweep YAML file")
    run.add_argument("--out", type=Path, required=True, help="results directory")
    where = run.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive,
        default=local_cores(),
        help="local worker processes (default: every core, %(default)s here)",
    )
    where.add_argument(
        "--cluster", metavar="tcp://HOST:PORT", help="run on this Dask scheduler's workers"
    )
    where.add_argument(
        "--local-cluster",
        type=_positive,
        metavar="N",
        help="start a Dask cluster of N workers on 127.0.0.1 for this sweep",
    )
    run.add_argument("--resume", action="store_true", help="skip the runs already in --out")
    run.add_argument(
        "--retry-failed",
        action="store_true",
        help="with --resume: run again the runs whose row holds an error (the new row wins)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary line")

    report = verbs.add_parser(
        "report", help="tables and figures of a results directory", description="sweep report"
    )
    report.add_argument("results", type=Path, help="results directory of `pursuit sweep run`")
    report.add_argument("-o", "--output", type=Path, help="Markdown report (default: stdout)")
    report.add_argument(
        "--figures", type=Path, help="directory for the PNGs (default: beside the report)"
    )
    report.add_argument(
        "--readme",
        type=Path,
        help="also put the report between the sweep markers of this Markdown file",
    )


def run(args: argparse.Namespace) -> int:
    if args.verb == "report":
        from services.sweep.report import ReportOptions, write_report

        figures = args.figures or (args.output.parent if args.output else args.results / "report")
        write_report(ReportOptions(args.results, args.output, figures, args.readme))
        return 0
    from services.sweep.runner import RunOptions, run_sweep

    options = RunOptions(
        sweep=args.sweep,
        out=args.out,
        workers=args.workers,
        cluster=args.cluster,
        local_cluster=args.local_cluster,
        resume=args.resume or args.retry_failed,
        retry_failed=args.retry_failed,
        progress=not args.quiet,
    )
    with stop_on_signals() as stopped:
        outcome = run_sweep(options, stopped.is_set)
    if not args.quiet or not outcome.complete:
        rate = outcome.finished / outcome.wall_time if outcome.wall_time > 0 else 0.0
        print(
            f"pursuit sweep: {outcome.finished} runs in {outcome.wall_time:.1f} s "
            f"({rate:.2f} runs/s), {outcome.failed} failed, {outcome.skipped} skipped; "
            f"{outcome.skipped + outcome.finished}/{outcome.cases} in {args.out}",
            file=sys.stderr,
        )
    if not outcome.complete:
        print(
            f"pursuit sweep: interrupted; the finished runs are kept, "
            f"`pursuit sweep run {args.sweep} --out {args.out} --resume` goes on",
            file=sys.stderr,
        )
        return exit_status(stopped, 130)
    return 0
