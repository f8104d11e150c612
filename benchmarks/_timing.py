"""Shared helpers for the benchmark scripts: summary statistics and the JSON last line."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np


def summary_us(samples_ns: Sequence[int]) -> dict[str, float]:
    """median / mean / p99 / max / min of per-call times, in microseconds, with ``n``."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    return {
        "median_us": float(np.median(a)),
        "mean_us": float(a.mean()),
        "std_us": float(a.std()),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(a.max()),
        "min_us": float(a.min()),
        "n": int(a.size),
    }


def emit(result: dict) -> None:
    """Print the result as one strict JSON object (NaN as null) on the last line of stdout."""
    from safeshield_env import jsonio

    sys.stdout.flush()
    print(jsonio.dumps(result, sort_keys=True))
