"""Table II over placements (``policies.jobs.experiments.placements``): intervals that contain
their mean, paired comparisons whose verdict needs the interval to exclude 0, and a page that one
flipped run cannot turn around."""

from __future__ import annotations

import numpy as np

from policies.jobs.experiments.placements import (
    compare,
    comparison_table,
    interval_table,
    mean_interval,
)


def _runs(times: dict[str, list[float]], letter: str = "M") -> list[dict]:
    return [
        {
            "letter": letter,
            "condition": cond,
            "seed": s,
            "time_s": t,
            "stops": 0,
            "interventions": 0,
            "completed": True,
        }
        for cond, ts in times.items()
        for s, t in enumerate(ts)
    ]


def test_interval_contains_the_mean_and_is_deterministic():
    v = np.random.default_rng(3).normal(5.0, 1.0, 10)
    m, lo, hi = mean_interval(v)
    assert lo < m < hi and m == float(v.mean())
    assert mean_interval(v) == (m, lo, hi)
    assert mean_interval([2.0] * 10) == (2.0, 2.0, 2.0)


def test_paired_verdicts():
    base = [4.0, 4.5, 5.0, 6.0, 4.2, 4.8, 5.5, 4.1, 4.9, 5.2]
    runs = _runs({"C1": base, "C3": [t - 0.3 for t in base], "C2": base[::-1]})
    assert compare(runs, "M", "C3", "C1", "time_s")["verdict"] == "lower"
    assert compare(runs, "M", "C1", "C3", "time_s")["verdict"] == "higher"
    # the same values in another order: the paired difference straddles 0
    assert compare(runs, "M", "C2", "C1", "time_s")["verdict"] == "no difference shown"
    assert compare(runs, "M", "C3", "C0", "time_s") is None  # no C0 runs


def test_one_flipped_run_does_not_flip_the_conclusion():
    """C2 slower than C1 by ~2 s on 10 placements; one placement's C2 run flips to C1's time
    (a rounding difference): the verdict stays."""
    c1 = [4.0, 4.5, 5.0, 6.0, 4.2, 4.8, 5.5, 4.1, 4.9, 5.2]
    c2 = [t + 2.0 + 0.1 * i for i, t in enumerate(c1)]
    flipped = [c1[0], *c2[1:]]
    for times in (c2, flipped):
        runs = _runs({"C1": c1, "C2": times})
        assert compare(runs, "M", "C2", "C1", "time_s")["verdict"] == "higher"


def test_tables_name_every_row():
    runs = _runs({"C1": [4.0, 5.0], "C3": [3.5, 4.5]}) + _runs({"C1": [3.0], "C3": [3.0]}, "S")
    lines = interval_table(runs)
    assert lines[0].startswith("| letter | condition | completion | time_s")
    assert len(lines) == 2 + 4
    comp = comparison_table(runs)
    assert [line.split(" | ")[1] for line in comp[2:]] == ["C3 - C1", "C3 - C1"]
    assert "lower" in comp[2] and "no difference shown" in comp[3]
