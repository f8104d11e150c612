"""The docs' results pages cannot go stale silently: each is what ``safeshield reproduce``'s report
generator renders from the result file shipped beside it (``summary.json``), the check that
``make check-results`` runs against a fresh run names every cell that differs, and a cell that is
not chaotic regenerates as committed."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import pytest

from policies.jobs.experiments.reproduce import (
    CONDITION_LEGEND,
    STD_COLUMNS,
    SUMMARY_NAME,
    TABLE2_HEADINGS,
    render_report,
)
from policies.jobs.experiments.results_check import PAGE_NAME, compare_runs, main, page_problems

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results"
#: The pages `make results-docs` writes (the Makefile's RESULTS_PAGES).
PAGES = ("default", "seeds")


def _row(letter: str, cond: str, n: int = 1, **values) -> dict:
    row = {
        "letter": letter,
        "condition": cond,
        "n": n,
        "stops": 0.0,
        "interventions": 0.0,
        "contacts_while_moving": 0,
        "time_s": 3.0,
        "shape_dev_mean_m": 0.0,
        "shape_dev_max_m": 0.0,
        "min_distance_m": None,
        "completed": 1.0,
        "termination": "final_state_at_rest",
    }
    row.update({c: 0.0 for c in STD_COLUMNS})
    row.update(values)
    return row


def _summary(n: int = 1) -> dict:
    return {
        "experiment": {
            "letters": ["M"],
            "conditions": ["C0", "C1", "C2", "C3"],
            "human_motion": "embedded:cmu_62_07",
            "scenario": None,
            "shield": "default",
            "seeds": list(range(n)),
            "time_limit": 12.0,
            "cells": 4 * n,
            "written": "2026-01-01",
            "version": "0",
        },
        "table2": [_row("M", c, n) for c in ("C0", "C1", "C2", "C3")],
        "table3": [],
        "figures": [],
    }


@pytest.mark.parametrize("name", PAGES)
def test_committed_page_is_its_result_file(name):
    folder = RESULTS / name
    assert (folder / SUMMARY_NAME).is_file(), f"{folder} ships no {SUMMARY_NAME}"
    assert page_problems(folder) == []


def test_every_reproduce_page_ships_its_result_file():
    for page in RESULTS.glob(f"*/{PAGE_NAME}"):
        if page.read_text().startswith("<!-- written by `safeshield reproduce`"):
            assert (page.parent / SUMMARY_NAME).is_file(), page


def test_an_edited_page_is_caught(tmp_path):
    folder = tmp_path / "default"
    shutil.copytree(RESULTS / "default", folder)
    page = folder / PAGE_NAME
    page.write_text(page.read_text().replace("| M | C2 |", "| M | C2 | 1 |", 1))
    (problem,) = page_problems(folder)
    assert "is not what summary.json renders to" in problem and "| M | C2 |" in problem


def test_one_seed_has_no_std_columns_and_the_conditions_are_defined():
    text = render_report(_summary(1))
    for col in STD_COLUMNS:
        assert col not in text and TABLE2_HEADINGS.get(col, col) not in text
    assert "n = 1" in text
    for cond in ("C0", "C1", "C2", "C3"):
        assert f"- **{cond}**: {CONDITION_LEGEND[cond]}" in text
    assert "C3nc" not in text  # only the conditions the experiment ran
    several = render_report(_summary(3))
    assert all(TABLE2_HEADINGS.get(col, col) in several for col in STD_COLUMNS)
    assert "mean over 3 placements" in several


def test_a_fresh_run_that_differs_is_named_cell_by_cell(tmp_path, capsys):
    committed, fresh = tmp_path / "committed", tmp_path / "fresh"
    a = _summary()
    b = copy.deepcopy(a)
    b["table2"][2].update(stops=32.0, interventions=320.0, time_s=11.47)
    b["table2"][3]["time_s"] = 3.0001  # below the page's precision: not a difference
    b["table3"] = [{"step": "verification", "median": 99.0}]  # times: the machine's, not compared
    b["experiment"]["written"] = "2027-01-01"
    for folder, data in ((committed, a), (fresh, b)):
        folder.mkdir()
        (folder / SUMMARY_NAME).write_text(json.dumps(data))
        (folder / PAGE_NAME).write_text(render_report(data))
    assert compare_runs(committed, committed) == []
    assert compare_runs(committed, fresh) == [
        "M C2: time_s 3 -> 11.5, stops 0 -> 32, interventions 0 -> 320"
    ]
    assert main([str(committed), str(fresh)]) == 1
    assert "M C2: time_s 3 -> 11.5, stops 0 -> 32" in capsys.readouterr().out
    assert main([str(committed), str(committed)]) == 0
    b["experiment"]["seeds"] = [0, 1]
    (fresh / SUMMARY_NAME).write_text(json.dumps(b))
    assert compare_runs(committed, fresh)[0] == "seeds: [0] -> [0, 1]"


@pytest.mark.slow
def test_a_cell_that_is_not_chaotic_regenerates_as_committed():
    """M under C3 (ours) beside the embedded co-worker, placement 0: a fresh run here prints
    the committed page's row (C0 is run too: the shape deviation is measured from it)."""
    from policies.jobs.experiments.reproduce import format_value, load_experiment, run_cell, table2

    cfg = load_experiment("default")
    cells = [run_cell(cfg, "M", cond, 0) for cond in ("C0", "C3")]
    fresh = {r["condition"]: r for r in table2(cells)}
    committed = json.loads((RESULTS / "default" / SUMMARY_NAME).read_text())["table2"]
    for row in committed:
        if row["letter"] == "M" and row["condition"] in fresh:
            got = fresh[row["condition"]]
            cols = [c for c in row if c not in STD_COLUMNS]
            assert {c: format_value(got[c]) for c in cols} == {
                c: format_value(row[c]) for c in cols
            }


def test_readme_hero_table_is_the_seeds_page_s_file():
    """The README's table on M is :func:`spread_table` of docs/results/seeds/summary.json."""
    from policies.jobs.experiments.reproduce import spread_table

    runs = json.loads((RESULTS / "seeds" / SUMMARY_NAME).read_text())["runs"]
    readme = (RESULTS.parents[1] / "README.md").read_text()
    assert "\n".join(spread_table(runs, ["M"])) in readme


def _cell(cond: str, seed: int, time_s: float, progress: float | None, completed: bool = True):
    c = {
        "letter": "M", "condition": cond, "seed": seed, "stops": 0, "interventions": 0,
        "contacts_while_moving": 0, "completed": completed, "termination": "final_state_at_rest",
        "time_s": time_s, "min_distance_m": None if cond == "C0" else 0.2,
        "ee": [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]],
    }  # fmt: skip
    if progress is not None:
        c["progress"] = progress
    return c


def test_progress_relative_to_c0_and_the_columns_it_needs():
    """Table II's relative progress: the path rate over C0's at the same placement (C0: 1.0),
    left out where the experiment has no C0; a file of an earlier version prints –."""
    from policies.jobs.experiments.reproduce import table2, table2_columns

    cells = [
        _cell("C0", 0, 4.0, 1.0),
        _cell("C0", 1, 2.0, 1.0),
        _cell("C1", 0, 8.0, 1.0),  # half C0's rate
        _cell("C1", 1, 12.0, 0.6, completed=False),  # at the limit, 0.6 drawn: 0.1 of C0's
    ]
    rows = {r["condition"]: r for r in table2(cells)}
    assert rows["C0"]["rel_progress"] == 1.0 and rows["C0"]["progress"] == 1.0
    assert rows["C1"]["rel_progress"] == pytest.approx((0.5 + 0.1) / 2)
    assert rows["C1"]["progress"] == pytest.approx(0.8) and rows["C1"]["completed"] == 0.5
    assert "rel_progress" in table2_columns(list(rows.values()))
    without_c0 = table2([c for c in cells if c["condition"] != "C0"])
    assert "rel_progress" not in table2_columns(without_c0)
    # an earlier version's cells: no progress, nothing to divide
    old = table2([_cell("C0", 0, 4.0, None), _cell("C1", 0, 8.0, None)])
    assert all(r["rel_progress"] != r["rel_progress"] for r in old)  # NaN: printed n/a
    # an earlier version's summary.json: the columns are absent, printed –
    text = render_report(_summary(1))
    line = next(t for t in text.splitlines() if t.startswith("| M | C1 |"))
    head = next(t for t in text.splitlines() if t.startswith("| letter | condition |"))
    cols = dict(zip(head.strip("|").split("|"), line.strip("|").split("|"), strict=True))
    cols = {k.strip(): v.strip() for k, v in cols.items()}
    assert cols["progress"] == cols["rel_progress"] == "–"
    assert cols["completion"] == "1" and cols["refused"] == "0"


def test_a_fresh_run_with_new_columns_names_them_once(tmp_path):
    committed, fresh = tmp_path / "committed", tmp_path / "fresh"
    a = _summary()
    b = copy.deepcopy(a)
    for r in b["table2"]:
        r.update(progress=1.0, rel_progress=1.0)
    for folder, data in ((committed, a), (fresh, b)):
        folder.mkdir()
        (folder / SUMMARY_NAME).write_text(json.dumps(data))
        (folder / PAGE_NAME).write_text(render_report(data))
    (diff,) = compare_runs(committed, fresh)
    assert diff.startswith("progress, rel_progress: not in the committed file")
