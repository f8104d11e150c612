"""The benchmark's availability figures (``policies.jobs.benchmark.cells`` / ``report``):
completion time with failures at the limit, the path rate relative to running without the
shield (1.0 for an unshielded run against itself), and a table that prints "–" for what cell
files of an earlier version lack."""

from __future__ import annotations

import pytest
import yaml

from policies.jobs.benchmark.cells import (
    episode_record,
    reference_of,
    relative_progress,
    run_summary,
)
from policies.jobs.benchmark.report import aggregate, markdown
from policies.jobs.benchmark.suite import load_suite
from safeshield_env.rollout import EpisodeStats, completion_time
from tests.jobs_fast.test_benchmark_suite import TINY

TEST, BESIDE = "reaching/test", "beside/test"
DT, LIMIT = 1 / 60, 600
STAMP = {"commit": "abc", "machine": "m", "platform": "p", "cpus": 2, "date": "today"}


@pytest.fixture
def suite(tmp_path):
    f = tmp_path / "tiny.yaml"
    f.write_text(yaml.safe_dump(TINY))
    return load_suite(f)


def episode(success: bool, steps: int, progress: float) -> dict:
    e = EpisodeStats(
        episode=0, seed=0, steps=steps, return_=-1.0, success=success,
        contacts_while_moving=0, interventions=3, stops=1, tracking_error=0.01,
        progress=progress, time_s=completion_time(success, steps, DT, LIMIT),
    )  # fmt: skip
    return episode_record(e, DT)


def cell(baseline, shield, seed, episodes, task="M"):
    summary = run_summary(episodes)
    return {
        "task": task, "baseline": baseline, "shield": shield, "seed": seed,
        "name": f"{task}__{baseline}__{'shield' if shield else 'noshield'}__s{seed}",
        "kind": baseline, "training": None,
        "evals": {s: {"summary": dict(summary), "episodes": episodes} for s in (TEST, BESIDE)},
    }  # fmt: skip


def test_time_counts_a_failure_at_the_limit_and_completion_time_only_successes():
    eps = [episode(True, 300, 1.0), episode(False, 120, 0.4)]  # the failure ended early
    assert eps[1]["time_s"] == LIMIT * DT and eps[1]["duration_s"] == pytest.approx(2.0)
    s = run_summary(eps)
    assert s["time_s"] == pytest.approx((5.0 + 10.0) / 2)
    assert s["completion_time_s"] == pytest.approx(5.0)
    assert s["progress"] == pytest.approx(0.7) and s["success"] == 0.5
    assert s["path_rate"] == pytest.approx((1.0 / 5.0 + 0.4 / 10.0) / 2)


def test_relative_progress_is_against_the_unshielded_run_of_the_same_seed(suite):
    free = [episode(True, 300, 1.0)]  # 0.2 /s
    slow = [episode(True, 600, 1.0)]  # 0.1 /s
    cells = [
        cell("pd", False, 0, free),
        cell("pd", True, 0, slow),
        cell("pd", False, 1, slow),  # seed 1: its own reference
        cell("zero", True, 0, [episode(False, 600, 0.0)]),
        cell("ppo_lag", True, 0, slow),
        cell("ppo_lag", True, 1, free),
    ]
    assert reference_of(suite, "pd") == "pd" and reference_of(suite, "zero") == "pd"
    rel = {
        (c["baseline"], c["shield"], c["seed"]): c["evals"][TEST]["summary"]["rel_progress"]
        for c in relative_progress(suite, cells)
    }
    assert rel[("pd", False, 0)] == 1.0 and rel[("pd", False, 1)] == 1.0  # against itself
    assert rel[("pd", True, 0)] == pytest.approx(0.5)
    assert rel[("zero", True, 0)] == 0.0
    assert rel[("ppo_lag", True, 0)] == pytest.approx(0.5)  # no unshielded ppo_lag: pd's
    assert rel[("ppo_lag", True, 1)] == pytest.approx(2.0)
    assert "rel_progress" not in cells[0]["evals"][TEST]["summary"]  # the input is not changed
    # without the reference's run (not run yet): None, in the row too
    (alone,) = relative_progress(suite, [cell("pd", True, 0, slow)])
    assert alone["evals"][TEST]["summary"]["rel_progress"] is None
    rows = aggregate(suite, cells)
    by = {(r["setting"], r["baseline"], r["shield"]): r for r in rows}
    assert by[(TEST, "pd", False)]["rel_progress"] == 1.0


def test_a_suite_without_an_unshielded_pd_has_no_relative_progress(tmp_path):
    spec = dict(TINY, baselines={"pd": {"kind": "pd"}, "zero": {"kind": "zero"}})
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(spec))
    s = load_suite(f)
    assert reference_of(s, "zero") is None
    (c,) = relative_progress(s, [cell("pd", True, 0, [episode(True, 300, 1.0)])])
    assert c["evals"][TEST]["summary"]["rel_progress"] is None


def test_the_table_prints_a_dash_for_what_an_old_cell_lacks(suite):
    old = cell("pd", True, 0, [episode(True, 300, 1.0)])
    for ev in old["evals"].values():  # as an earlier version wrote it
        for key in ("time_s", "progress", "path_rate"):
            del ev["summary"][key]
    new = cell("pd", False, 0, [episode(True, 300, 1.0)])
    rows = aggregate(suite, [old, new])
    text = markdown(suite, rows, [old, new], STAMP)
    lines = text.splitlines()
    head = next(line for line in lines if line.startswith("| task | baseline"))
    heads = [h.strip() for h in head.strip("|").split("|")]
    assert heads[4:11] == [
        "completion", "time (s)", "progress", "rel. progress", "stops/ep", "refused/ep",
        "contact steps/ep",
    ]  # fmt: skip
    row_of = {}
    for line in lines:
        vals = [v.strip() for v in line.strip("|").split("|")]
        if len(vals) == len(heads) and vals[0] == "M" and line.startswith("| M |"):
            row_of.setdefault(vals[2], dict(zip(heads, vals, strict=True)))
    on, off = row_of["on"], row_of["off"]
    assert on["time (s)"] == on["progress"] == on["rel. progress"] == "–"
    assert on["completion"].startswith("1.00") and on["refused/ep"].startswith("3.0")
    assert off["time (s)"].startswith("5.00") and off["rel. progress"].startswith("1.00")
