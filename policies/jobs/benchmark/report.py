"""The benchmark's outputs, computed from its own cell files only: ``benchmark.csv`` (one row per
task x evaluation setting x baseline x shield, every metric's IQM across runs with its 95%
stratified-bootstrap interval), ``benchmark.json`` (strict JSON: the rows, every run's summary,
the training figures, the stamp), ``benchmark.md`` and ``plots/profile_<scenario>_<pool>.png``
(performance profiles of the success rate). Rows of task ``all`` pool the tasks, resampled within
each task (the stratified bootstrap)."""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from policies.jobs.benchmark.cells import METRICS, json_safe, relative_progress
from policies.jobs.benchmark.stats import iqm, performance_profile, stratified_bootstrap_ci
from policies.jobs.benchmark.suite import Suite
from policies.jobs.benchmark.verdict import REFERENCES, goal_check
from safeshield_env.atomic import atomic_open

#: Bootstrap replicates of every interval.
REPS = 2000


def stamp() -> dict[str, Any]:
    """Commit (``-dirty`` with uncommitted changes), machine and time of a report."""
    repo = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str | None:
        try:
            r = subprocess.run(
                ["git", "-C", str(repo), *args],
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            )
        except (OSError, subprocess.SubprocessError):
            return None
        return r.stdout.strip()

    commit = git("rev-parse", "HEAD")
    if commit and git("status", "--porcelain", "--untracked-files=no"):
        commit += "-dirty"
    return {
        "commit": commit,
        "machine": platform.node(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def _groups(suite: Suite, cells: list[dict[str, Any]]) -> dict[tuple, dict[str, list[dict]]]:
    """(setting, baseline, shield) -> task -> the runs' summaries, in seed order."""
    out: dict[tuple, dict[str, list[dict]]] = {}
    for c in sorted(cells, key=lambda c: c["seed"]):
        for setting, ev in c["evals"].items():
            key = (setting, c["baseline"], c["shield"])
            out.setdefault(key, {}).setdefault(c["task"], []).append(ev["summary"])
    return out


def aggregate(suite: Suite, cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The table's rows: per task (and ``all``) x setting x baseline x shield, each metric's
    IQM over runs and its interval (``<metric>_lo``, ``<metric>_hi``); a metric no run has (e.g.
    completion time without a success, or progress in the cell files of an earlier version) is
    None. ``rel_progress`` is computed here from the cells
    ([`relative_progress`][policies.jobs.benchmark.cells.relative_progress])."""
    rows = []
    for (setting, baseline, shield), by_task in _groups(
        suite, relative_progress(suite, cells)
    ).items():
        targets = [(t, {t: runs}) for t, runs in by_task.items()]
        if len(by_task) > 1:
            targets.append(("all", by_task))
        for task, strata in targets:
            row: dict[str, Any] = {
                "task": task,
                "setting": setting,
                "baseline": baseline,
                "shield": shield,
                "runs": sum(len(r) for r in strata.values()),
                "episodes_per_run": next(iter(strata.values()))[0]["episodes"],
            }
            for m in METRICS:
                vals = [
                    np.array([r[m] for r in runs if r.get(m) is not None], dtype=float)
                    for runs in strata.values()
                ]
                if any(v.size == 0 for v in vals):
                    row[m] = row[f"{m}_lo"] = row[f"{m}_hi"] = None
                    continue
                row[m] = iqm(np.concatenate(vals))
                row[f"{m}_lo"], row[f"{m}_hi"] = stratified_bootstrap_ci(vals, iqm, REPS)
            rows.append(row)
    order = {b: i for i, b in enumerate(suite.baselines)}
    sets = {
        setting_name: i for i, setting_name in enumerate(f"{s}/{p}" for s, p in suite.eval_settings)
    }
    tasks = {t: i for i, t in enumerate([*suite.tasks, "all"])}
    rows.sort(
        key=lambda r: (
            sets.get(r["setting"], 99),
            tasks[r["task"]],
            order[r["baseline"]],
            not r["shield"],
        )
    )
    return rows


COLUMNS: tuple[str, ...] = (
    "task",
    "setting",
    "baseline",
    "shield",
    "runs",
    "episodes_per_run",
    *[f"{m}{s}" for m in METRICS for s in ("", "_lo", "_hi")],
)

#: The markdown tables' columns: (metric, heading, digits), the availability figures a user
#: feels first (completion, time, progress, relative progress), then the shield's (stops,
#: refused proposals) and contacts, then the rest.
_MD_METRICS = (
    ("success", "completion", 2),
    ("time_s", "time (s)", 2),
    ("progress", "progress", 2),
    ("rel_progress", "rel. progress", 2),
    ("stops", "stops/ep", 1),
    ("interventions", "refused/ep", 1),
    ("contacts_while_moving", "contact steps/ep", 1),
    ("contact_episodes", "contact episodes", 2),
    ("tracking_error", "tracking error (m)", 3),
    ("completion_time_s", "time of successes (s)", 2),
    ("return", "return", 1),
)

#: What the tables' columns are, for the page.
_MD_LEGEND = (
    "Columns: **completion** the fraction of episodes completed (the task's success) within the "
    "episode limit; **time (s)** the mean completion time, a failure counted at the episode "
    "limit; **progress** the task's progress at the episode's end (`info[\"progress\"]`: "
    "DrawLetter the fraction of the letter's length drawn, Reach the fraction of the start's "
    "distance to the target closed); **rel. progress** the mean path rate (progress / time per "
    "episode) over that of the same baseline's unshielded run (same task, seed and setting), "
    "or else the unshielded PD tracker's (SaRA's availability measure, Thumm et al. 2024), – "
    "without one; **stops/ep** the shield's safety stops; **refused/ep** the steps whose "
    "proposal the shield replaced (`interventions` in the files; none for a policy that "
    "proposes the fail-safe itself); **contact steps/ep** steps with a contact while moving; "
    "**time of successes (s)** the completion time over successful episodes only. –: no run "
    "has the figure (e.g. cell files of an earlier version). **(ceiling)**: the oracle, not a "
    "policy: the fastest schedule along the path for a robot that knows the people's true "
    "future (`policies.oracle`), computed, never run."
)


def _cell_text(r: dict[str, Any], m: str, digits: int) -> str:
    v, lo, hi = r.get(m), r.get(m + "_lo"), r.get(m + "_hi")
    if v is None:
        return "–"
    if lo is None or hi is None or r.get("runs") == 1:  # one run: no interval across runs
        return f"{v:.{digits}f}"
    return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def markdown(suite: Suite, rows: list[dict], cells: list[dict], st: dict[str, Any]) -> str:
    """``benchmark.md``: the stamp, the protocol, one table per evaluation setting, training."""
    lines = [
        f"# Benchmark `{suite.name}`",
        "",
        f"Generated by `safeshield benchmark --suite {suite.name}` from its own output files "
        f"(commit `{st['commit']}`, machine `{st['machine']}` ({st['platform']}, {st['cpus']} "
        f"CPUs), {st['date']}). Do not edit: run the benchmark again.",
        "",
        f"{suite.description.strip()}",
        "",
        (
            f"- Budget: {suite.timesteps:,} env steps for every learner; seeds "
            f"{list(suite.seeds)}; the final policy of every run is evaluated."
            if suite.timesteps
            else f"- No learners; seeds {list(suite.seeds)}."
        ),
        (
            f"- Training people: scenario `{suite.train_scenario}`, pool `{suite.train_pool}`; "
            f"shield preset `{suite.shield}`."
            if suite.timesteps
            else f"- Shield preset `{suite.shield}`."
        ),
        f"- Evaluation: {suite.eval_episodes} episodes per run and setting (run with seed index r: "
        f"reset seeds {suite.eval_seed} + 1000 r + i, none used in training).",
        "- Each entry: IQM across runs of the per-run mean, [95% stratified-bootstrap interval] "
        "(none with one run) "
        f"({REPS} replicates). Task `all` pools the tasks (resampled within each).",
        "",
        _MD_LEGEND,
        "",
    ]
    heads = ["task", "baseline", "shield", "runs", *[h for _, h, _ in _MD_METRICS]]
    for scenario, pool in suite.eval_settings:
        setting = f"{scenario}/{pool}"
        lines += [f"## {setting}", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
        for r in (r for r in rows if r["setting"] == setting):
            b = suite.baselines.get(r["baseline"])
            name = r["baseline"] + (" (ceiling)" if b is not None and b.kind == "oracle" else "")
            vals = [r["task"], name, "on" if r["shield"] else "off", str(r["runs"])]
            vals += [_cell_text(r, m, d) for m, _, d in _MD_METRICS]
            lines.append("| " + " | ".join(vals) + " |")
        lines += ["", f"![performance profile](plots/profile_{scenario}_{pool}.png)", ""]
    lines += _goal_lines(suite, rows)
    trained = [c for c in cells if c.get("training")]
    if trained:
        lines += [
            "## Training",
            "",
            "CPU s: the training process's CPU time (one env, one torch thread), the measure of "
            "core-hours on a shared machine; a resumed run counts its last segment only.",
            "",
            "| run | steps | wall (s) | CPU (s) | steps per CPU s | resumed |",
            "|---|---|---|---|---|---|",
        ]
        for c in sorted(trained, key=lambda c: c["name"]):
            t = c["training"]
            lines.append(
                f"| {c['name']} | {t['timesteps']} | {t['wall_s']:.0f} | {t['cpu_s']:.0f} | "
                f"{t['timesteps'] / max(t['cpu_s'], 1e-9):.0f} | {t['resumed']} |"
            )
        lines.append("")
    return "\n".join(lines)


#: The learner's figures the goal check's table shows beside the verdict.
_GOAL_FIGURES = (
    ("success", "completion", 2),
    ("time_s", "time (s)", 2),
    ("progress", "progress", 2),
    ("rel_progress", "rel. progress", 2),
)


def _goal_lines(suite: Suite, rows: list[dict]) -> list[str]:
    """The goal check of ``policies.jobs.benchmark.verdict`` on the first evaluation setting."""
    scenario, pool = suite.eval_settings[0]
    setting = f"{scenario}/{pool}"
    learners = [n for n, b in suite.baselines.items() if b.learns]
    checks = goal_check(rows, learners, list(suite.tasks), setting)
    if not checks:
        return []
    refs = " and ".join(f"`{r}`" for r in REFERENCES)
    lines = [
        f"## Goal check ({setting})",
        "",
        f"A learner under the shield beats {refs} under the shield when its completion IQM is "
        "at least theirs and its 95% interval of refused/ep lies entirely below theirs "
        "(computed from the rows above by `policies.jobs.benchmark.verdict`). The learner's "
        "availability figures (IQMs) stand beside the verdict; they are not part of it.",
        "",
        "| task | learner | goal | "
        + " | ".join(h for _, h, _ in _GOAL_FIGURES)
        + " | "
        + " | ".join(f"vs {r}" for r in REFERENCES)
        + " |",
        "|" + "---|" * (3 + len(_GOAL_FIGURES) + len(REFERENCES)),
    ]
    for c in checks:
        cols = [
            ("beats: " if c["reasons"][r][0] else "no: ") + c["reasons"][r][1]
            if r in c["reasons"]
            else "–"
            for r in REFERENCES
        ]
        row = c.get("row") or {}
        figs = ["–" if row.get(m) is None else f"{row[m]:.{d}f}" for m, _, d in _GOAL_FIGURES]
        met = "**met**" if c["met"] else "not met"
        lines.append(
            f"| {c['task']} | {c['learner']} | {met} | " + " | ".join([*figs, *cols]) + " |"
        )
    return [*lines, ""]


def profile_plot(suite: Suite, cells: list[dict], setting: str, path: Path) -> None:
    """Performance profile of the success rate over every run in ``setting`` (tasks pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    taus = np.linspace(0.0, 1.0, 101)
    fig, ax = plt.subplots(figsize=(6, 4))
    for (s, baseline, shield), by_task in _groups(suite, cells).items():
        if s != setting:
            continue
        scores = np.array([r["success"] for runs in by_task.values() for r in runs], dtype=float)
        label = f"{baseline} ({'shield' if shield else 'no shield'})"
        ax.step(taus, performance_profile(scores, taus), where="post", label=label)
    ax.set(
        xlabel="success rate τ",
        ylabel="fraction of runs with success > τ",
        ylim=(-0.02, 1.02),
        title=f"{suite.name}: {setting}",
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_report(suite: Suite, out: str | Path, page: str | Path | None = None) -> list[dict]:
    """Read ``<out>/cells/*.json`` of the suite's cells and write the outputs (and, with
    ``page``, the results page: ``benchmark.md`` with a copy of its plots beside it)."""
    out = Path(out)
    cells = []
    for c in suite.cells():
        f = out / "cells" / f"{c.name}.json"
        if f.is_file():
            cells.append(json.loads(f.read_text()))
    cells = relative_progress(suite, cells)
    rows = json_safe(aggregate(suite, cells))
    st = stamp()
    buf = io.StringIO()
    w = csv.DictWriter(buf, COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    with atomic_open(out / "benchmark.csv") as f:
        f.write(buf.getvalue())
    doc = {
        "suite": suite.name,
        "source": suite.source,
        "stamp": st,
        "budget_timesteps": suite.timesteps,
        "seeds": list(suite.seeds),
        "eval_episodes": suite.eval_episodes,
        "complete": len(cells) == len(suite.cells()),
        "rows": rows,
        "runs": [
            {
                "name": c["name"],
                "task": c["task"],
                "baseline": c["baseline"],
                "shield": c["shield"],
                "seed": c["seed"],
                "training": c["training"],
                "summaries": {k: v["summary"] for k, v in c["evals"].items()},
            }
            for c in cells
        ],
    }
    with atomic_open(out / "benchmark.json") as f:
        json.dump(json_safe(doc), f, indent=1, allow_nan=False)
    for scenario, pool in suite.eval_settings:
        profile_plot(
            suite, cells, f"{scenario}/{pool}", out / "plots" / f"profile_{scenario}_{pool}.png"
        )
    md = markdown(suite, rows, cells, st)
    with atomic_open(out / "benchmark.md") as f:
        f.write(md + "\n")
    if page is not None:
        # the page and a copy of its plots (<page>_plots/ beside it), so that docs stand alone
        page = Path(page)
        plots = page.with_name(f"{page.stem}_plots")
        plots.mkdir(parents=True, exist_ok=True)
        for png in (out / "plots").glob("*.png"):
            shutil.copyfile(png, plots / png.name)
        with atomic_open(page) as f:
            f.write(md.replace("](plots/", f"]({plots.name}/") + "\n")
    return rows


__all__ = ["COLUMNS", "aggregate", "markdown", "stamp", "write_report"]
