"""Check a committed results page against its result file and against a fresh run.

A results page under ``docs/results/<name>/`` is ``safeshield reproduce``'s ``report.md``
(``index.md``) shipped beside the ``summary.json`` it was rendered from. Two checks keep it from
going stale silently:

- ``page_problems``: the page is exactly
  [`render_report`][policies.jobs.experiments.reproduce.render_report] of its ``summary.json``
  (nobody edited it, and it was not copied from another run than its file); fast, a test
  (``tests/jobs_fast/test_results_page.py``).
- ``compare_runs``: the committed file against a fresh ``reproduce`` of the same experiment
  (``make check-results``): the settings and every Table II cell, compared as the page prints
  them (3 significant figures). Table III (computation times) and the date are the writing
  machine's and are not compared.

``python -m policies.jobs.experiments.results_check COMMITTED_DIR [FRESH_DIR]`` runs the first
check, and the second with ``FRESH_DIR``; it prints each difference and exits 1 if there is one.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from policies.jobs.experiments.reproduce import (
    SUMMARY_NAME,
    TABLE2_COLUMNS,
    format_value,
    render_report,
)

#: The committed page's file name in its docs folder (``report.md`` copied).
PAGE_NAME = "index.md"
#: Settings of ``summary.json``'s ``experiment`` that must match between the two runs.
SETTINGS = ("letters", "conditions", "human_motion", "scenario", "shield", "seeds", "time_limit")


def load_summary(folder: str | Path) -> dict:
    """``<folder>/summary.json``."""
    return json.loads((Path(folder) / SUMMARY_NAME).read_text())


def page_problems(folder: str | Path, page: str = PAGE_NAME) -> list[str]:
    """What is wrong with ``<folder>/<page>``: not what its ``summary.json`` renders to (the
    first differing line), or a figure it links to missing. Empty: the page is its file's."""
    folder = Path(folder)
    text = (folder / page).read_text()
    want = render_report(load_summary(folder))
    problems = []
    if text != want:
        got_lines, want_lines = text.splitlines(), want.splitlines()
        for i, (a, b) in enumerate(zip(got_lines, want_lines, strict=False)):
            if a != b:
                problems.append(
                    f"{folder / page}:{i + 1}: is not what {SUMMARY_NAME} renders to:\n"
                    f"  page: {a}\n  file: {b}"
                )
                break
        else:
            problems.append(
                f"{folder / page}: {len(got_lines)} lines, {SUMMARY_NAME} renders {len(want_lines)}"
            )
    for name in load_summary(folder).get("figures", []):
        if not (folder / name).is_file():
            problems.append(f"{folder / name}: linked from {page}, missing")
    return problems


def _has(rows: list[dict], column: str) -> bool:
    """Whether any of ``rows`` has ``column`` (files of an earlier version lack newer ones)."""
    return any(column in r for r in rows)


def compare_runs(committed: str | Path, fresh: str | Path) -> list[str]:
    """Differences between two runs' ``summary.json`` (the committed one first): settings, then
    Table II cells as the page prints them, one line per row that differs
    (``M C2: stops 2 -> 32, ...``). Columns the committed file lacks (written by an earlier
    version) are named once, as one difference, and not compared row by row."""
    a, b = load_summary(committed), load_summary(fresh)
    out = [
        f"{key}: {a['experiment'].get(key)!r} -> {b['experiment'].get(key)!r}"
        for key in SETTINGS
        if a["experiment"].get(key) != b["experiment"].get(key)
    ]
    rows_a = {(r["letter"], r["condition"]): r for r in a["table2"]}
    rows_b = {(r["letter"], r["condition"]): r for r in b["table2"]}
    cols = [c for c in TABLE2_COLUMNS if c not in ("letter", "condition")]
    # columns a file written by an earlier version lacks: named once, not in every row
    absent = [c for c in cols if _has(b["table2"], c) and not _has(a["table2"], c)]
    if absent:
        out.append(
            f"{', '.join(absent)}: not in the committed file (written before these columns; "
            "`make results-docs` writes them)"
        )
    cols = [c for c in cols if c not in absent]
    for key in dict.fromkeys([*rows_a, *rows_b]):
        ra, rb = rows_a.get(key), rows_b.get(key)
        if ra is None or rb is None:
            out.append(f"{' '.join(key)}: {'only in the fresh run' if ra is None else 'missing'}")
            continue
        diff = [
            f"{c} {format_value(ra.get(c))} -> {format_value(rb.get(c))}"
            for c in cols
            if format_value(ra.get(c)) != format_value(rb.get(c))
        ]
        if diff:
            out.append(f"{' '.join(key)}: " + ", ".join(diff))
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m policies.jobs.experiments.results_check COMMITTED_DIR [FRESH_DIR]``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (1, 2):
        print(
            "usage: python -m policies.jobs.experiments.results_check COMMITTED_DIR [FRESH_DIR]",
            file=sys.stderr,
        )
        return 2
    problems = page_problems(args[0])
    if len(args) == 2:
        diff = compare_runs(args[0], args[1])
        if diff:
            problems.append(
                f"{args[0]} differs from the fresh run in {args[1]} (Table II as printed):"
            )
            problems += [f"  {d}" for d in diff]
    for p in problems:
        print(p)
    if not problems:
        print(
            f"{args[0]}: the page is its {SUMMARY_NAME}"
            + (", as a fresh run" if len(args) == 2 else "")
        )
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
