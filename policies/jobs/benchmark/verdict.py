"""The benchmark's two readings of its own rows: the goal check (does a learner beat the PD
tracker and HSMM-MPC C1 under the shield?) and the choice of the agent to ship per task.

Both read only ``benchmark.json``'s rows and runs, so the page says what the files say.

Goal, per task, on the suite's first evaluation setting (the test pool): a learner under the
shield *beats* a reference under the shield when its success IQM (the tables' *completion*)
is at least the reference's and its 95% interval of interventions per episode (the tables'
*refused*: proposals the shield replaced) lies entirely below the reference's (the intervals
do not overlap). A learner meets the goal when it beats every reference the task has
(``pd``, and ``hsmm_c1`` where the task has demonstrations). The availability figures (time
with failures at the limit, progress, progress relative to running without the shield) are
reported beside the verdict (each check carries the learner's row), not part of it.

Shipping, per task: the learner (under the shield) ranked first on the *train* pool's
setting, by success IQM, then fewer interventions, then return; of its runs, the one ranked
first the same way on that setting. No test-pool figure enters the choice.
"""

from __future__ import annotations

from typing import Any

#: The references a learner has to beat, in the order the page names them.
REFERENCES = ("pd", "hsmm_c1")


def _row(rows: list[dict], task: str, setting: str, baseline: str, shield: bool = True):
    for r in rows:
        if (r["task"], r["setting"], r["baseline"], r["shield"]) == (
            task,
            setting,
            baseline,
            shield,
        ):
            return r
    return None


def beats(learner: dict[str, Any], ref: dict[str, Any]) -> tuple[bool, str]:
    """Whether ``learner``'s row beats ``ref``'s (module docstring), and why (one line)."""
    if learner["success"] < ref["success"]:
        return False, f"completion {learner['success']:.2f} < {ref['success']:.2f}"
    hi, lo = learner["interventions_hi"], ref["interventions_lo"]
    if not hi < lo:
        return False, (
            f"refused/ep [{learner['interventions_lo']:.1f}, {hi:.1f}] overlaps or lies "
            f"above [{lo:.1f}, {ref['interventions_hi']:.1f}]"
        )
    return True, f"completion {learner['success']:.2f} >= {ref['success']:.2f}, " + (
        f"refused/ep [{learner['interventions_lo']:.1f}, {hi:.1f}] below "
        f"[{lo:.1f}, {ref['interventions_hi']:.1f}]"
    )


def goal_check(
    rows: list[dict], learners: list[str], tasks: list[str], setting: str
) -> list[dict[str, Any]]:
    """Per task and learner: ``{"task", "learner", "met", "reasons": {ref: (beats, why)},
    "row"}`` (references the task has no row for are left out; ``row`` the learner's row, whose
    availability figures the page shows beside the verdict)."""
    out = []
    for task in tasks:
        for name in learners:
            row = _row(rows, task, setting, name)
            if row is None:
                continue
            reasons = {}
            for ref in REFERENCES:
                ref_row = _row(rows, task, setting, ref)
                if ref_row is not None:
                    reasons[ref] = beats(row, ref_row)
            met = bool(reasons) and all(ok for ok, _ in reasons.values())
            out.append({"task": task, "learner": name, "met": met, "reasons": reasons, "row": row})
    return out


def _rank_key(s: dict[str, Any]) -> tuple[float, float, float]:
    """Sort key of a row or run summary: success high, interventions low, return high."""
    return (-s["success"], s["interventions"], -s["return"])


def choose_shipped(
    rows: list[dict], runs: list[dict], learners: list[str], task: str, setting: str
) -> dict[str, Any] | None:
    """The run to ship for ``task`` (module docstring): the ``runs`` entry, or None when no
    learner ran under the shield there."""
    cands = [r for name in learners if (r := _row(rows, task, setting, name)) is not None]
    if not cands:
        return None
    best = min(cands, key=_rank_key)["baseline"]
    mine = [
        r
        for r in runs
        if r["task"] == task and r["baseline"] == best and r["shield"] and setting in r["summaries"]
    ]
    return min(mine, key=lambda r: (_rank_key(r["summaries"][setting]), r["seed"]))


__all__ = ["REFERENCES", "beats", "choose_shipped", "goal_check"]
