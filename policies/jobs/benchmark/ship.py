"""Ship the benchmark's chosen agent per task
(``policies.jobs.benchmark.verdict.choose_shipped``) as ``pretrained:<baseline>_<task>_v1``:
its final model, VecNormalize statistics and run config copied into the package's shipped
agents, the config headed by where the agent comes from and its benchmark figures, and
``<name>_benchmark.json`` beside it (that run's summaries)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from policies.jobs.benchmark.suite import Suite
from policies.jobs.benchmark.verdict import choose_shipped
from policies.pretrained import PRETRAINED_DIR
from safeshield_env.atomic import atomic_open
from safeshield_env.errors import SafeShieldError


def _header(suite: Suite, name: str, run: dict, doc: dict, setting: str) -> str:
    t = run["training"] or {}
    lines = [
        f"# policies/pretrained/{name}.zip: safeshield benchmark --suite {suite.name}, run "
        f"{run['name']} (seed {run['seed']}, {t.get('timesteps', suite.timesteps):,} env steps, "
        f"final policy), commit {doc['stamp']['commit']}.",
        f"# Chosen on {setting} (the training pool's people, reset seeds disjoint from "
        "training): the learner with the best success IQM, then fewest interventions/ep, then "
        "return; of its runs, the best the same way. No test-pool figure entered the choice.",
    ]
    for s, summ in run["summaries"].items():
        lines.append(
            f"# {s}: success {summ['success']:.2f}, interventions/ep {summ['interventions']:.1f}, "
            f"stops/ep {summ['stops']:.1f}, contacts while moving/ep "
            f"{summ['contacts_while_moving']:.1f}, return {summ['return']:.1f} "
            f"({summ['episodes']} episodes)"
        )
    return "\n".join(lines) + "\n"


def ship(suite: Suite, out: str | Path, dest: str | Path = PRETRAINED_DIR) -> list[Path]:
    """Copy the chosen agent of every task from the benchmark folder ``out`` into ``dest``;
    returns the model files written.

    Raises
    ------
    SafeShieldError
        ``out`` has no ``benchmark.json``, the suite has no train-pool setting to choose on,
        or a chosen run's files are missing.
    """
    out, dest = Path(out), Path(dest)
    f = out / "benchmark.json"
    if not f.is_file():
        raise SafeShieldError(f"--ship: {f} not found (run the benchmark first)")
    doc = json.loads(f.read_text())
    setting = next((f"{s}/{p}" for s, p in suite.eval_settings if p == "train"), None)
    if setting is None:
        raise SafeShieldError(f"--ship: suite {suite.name!r} evaluates on no train pool")
    learners = [n for n, b in suite.baselines.items() if b.learns]
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for task in suite.tasks:
        run = choose_shipped(doc["rows"], doc["runs"], learners, task, setting)
        if run is None:
            continue
        src = out / "runs" / run["name"]
        name = f"{run['baseline']}_{task}_v1"
        files = {
            src / "final_model.zip": dest / f"{name}.zip",
            src / "final_model_vecnormalize.pkl": dest / f"{name}_vecnormalize.pkl",
        }
        for a in [*files, src / "config.yaml"]:
            if not a.is_file():
                raise SafeShieldError(f"--ship: {a} is missing (run {run['name']})")
        for a, b in files.items():
            shutil.copyfile(a, b)
        # the run's own header comment gives way to the provenance one
        lines = (src / "config.yaml").read_text().splitlines(keepends=True)
        config = "".join(
            lines[next((i for i, ln in enumerate(lines) if not ln.startswith("#")), len(lines)) :]
        )
        with atomic_open(dest / f"{name}_config.yaml") as fh:
            fh.write(_header(suite, name, run, doc, setting) + config)
        with atomic_open(dest / f"{name}_benchmark.json") as fh:
            json.dump({"suite": suite.name, "stamp": doc["stamp"], "run": run}, fh, indent=1)
        written.append(dest / f"{name}.zip")
    return written


__all__ = ["ship"]
