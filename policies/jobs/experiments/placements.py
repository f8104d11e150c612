"""Table II over placements: each figure's mean with a 95% bootstrap interval, and the conditions
compared placement by placement, so that a run that flips on a rounding difference cannot flip a
conclusion.

Both read ``summary.json``'s ``runs`` (one row per cell: letter, condition, seed and its
figures) and are pure functions of them (the bootstrap's generator is seeded), so the page
rendered from a result file is the same on every machine.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from policies.jobs.benchmark.stats import stratified_bootstrap_ci

#: Figures with an interval over placements (``completed``: the fraction completed).
INTERVAL_COLUMNS: tuple[str, ...] = ("completed", "time_s", "progress", "stops", "interventions")
#: Page headings where they are not the figure's name (as Table II's).
HEADINGS = {"completed": "completion", "interventions": "refused"}
#: Condition pairs compared placement by placement: (condition, against).
COMPARISONS: tuple[tuple[str, str], ...] = (("C3", "C1"), ("C2", "C1"), ("C3", "C2"), ("C3", "CE"))
#: Figures the comparisons are made on.
COMPARED: tuple[str, ...] = ("time_s", "stops", "interventions")
#: Bootstrap replicates and interval level.
REPS, CONFIDENCE = 2000, 0.95


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.1e}"


def _values(runs: Sequence[dict], letter: str, cond: str, col: str) -> dict[int, float]:
    """Seed -> the figure, for the runs of one letter and condition that have it."""
    out = {}
    for r in runs:
        if (r["letter"], r["condition"]) == (letter, cond) and r.get(col) is not None:
            out[int(r["seed"])] = float(r[col])
    return out


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and its 95% percentile-bootstrap interval (``REPS`` replicates, seed 0)."""
    v = np.asarray(values, dtype=float)
    lo, hi = stratified_bootstrap_ci([v], np.mean, REPS, CONFIDENCE)
    return float(v.mean()), lo, hi


def interval_table(runs: Sequence[dict]) -> list[str]:
    """Markdown lines: per letter and condition, each of ``INTERVAL_COLUMNS`` as ``mean [lo,
    hi]`` over placements (``n/a`` where no run has it), and the placements ``n``."""
    cols = [c for c in INTERVAL_COLUMNS if any(r.get(c) is not None for r in runs)]
    header = ["letter", "condition", *(HEADINGS.get(c, c) for c in cols), "n"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for letter, cond in dict.fromkeys((r["letter"], r["condition"]) for r in runs):
        row, n = [letter, cond], 0
        for col in cols:
            vals = list(_values(runs, letter, cond, col).values())
            n = max(n, len(vals))
            if not vals:
                row.append("n/a")
                continue
            m, lo, hi = mean_interval(vals)
            row.append(f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}]")
        lines.append("| " + " | ".join([*row, str(n)]) + " |")
    return lines


def compare(runs: Sequence[dict], letter: str, a: str, b: str, col: str) -> dict | None:
    """Condition ``a`` minus ``b`` on ``col``, paired by placement (the seeds both have):
    ``{"mean", "lo", "hi", "n", "verdict"}`` with the verdict ``lower`` / ``higher`` when the
    95% interval excludes 0, else ``no difference shown``; None without a common placement."""
    va, vb = _values(runs, letter, a, col), _values(runs, letter, b, col)
    seeds = sorted(set(va) & set(vb))
    if not seeds:
        return None
    d = [va[s] - vb[s] for s in seeds]
    m, lo, hi = mean_interval(d)
    verdict = "lower" if hi < 0 else "higher" if lo > 0 else "no difference shown"
    return {"mean": m, "lo": lo, "hi": hi, "n": len(seeds), "verdict": verdict}


def comparison_table(runs: Sequence[dict]) -> list[str]:
    """Markdown lines: per letter and pair of ``COMPARISONS`` (both run), the paired difference
    of each of ``COMPARED`` with its interval and verdict."""
    conds = {r["condition"] for r in runs}
    header = ["letter", "comparison", *(HEADINGS.get(c, c) for c in COMPARED), "n"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for letter in dict.fromkeys(r["letter"] for r in runs):
        for a, b in COMPARISONS:
            if a not in conds or b not in conds:
                continue
            row, n = [letter, f"{a} - {b}"], 0
            for col in COMPARED:
                c = compare(runs, letter, a, b, col)
                if c is None:
                    row.append("n/a")
                    continue
                n = max(n, c["n"])
                row.append(f"{_fmt(c['mean'])} [{_fmt(c['lo'])}, {_fmt(c['hi'])}]: {c['verdict']}")
            lines.append("| " + " | ".join([*row, str(n)]) + " |")
    return lines


__all__ = ["compare", "comparison_table", "interval_table", "mean_interval"]
