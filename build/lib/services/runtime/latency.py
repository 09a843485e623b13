"""Latency figures: percentiles of samples, as the summary and the benchmarks print them."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def latency_figures(samples: Sequence[float]) -> dict[str, float | int | None]:
    """Count, p50, p99 and max in ms of latency samples given in s."""
    if not samples:
        return {"n": 0, "p50": None, "p99": None, "max": None}
    a = np.asarray(samples, dtype=float) * 1e3
    return {
        "n": len(samples),
        "p50": round(float(np.percentile(a, 50)), 3),
        "p99": round(float(np.percentile(a, 99)), 3),
        "max": round(float(a.max()), 3),
    }
