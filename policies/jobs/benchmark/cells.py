"""One benchmark cell: build (or train) the baseline's policy, then evaluate it in every
evaluation setting of the suite. The cell's result is a JSON-ready dict; the learner's run folder
(checkpoints, logs) is ``<out>/runs/<cell>/``."""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from policies.jobs.benchmark.suite import Baseline, Cell, Suite
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.atomic import atomic_open
from safeshield_env.envs.make import make_env
from safeshield_env.rollout import EpisodeStats, Step, path_rate, run_episodes

#: Per-run figures (means over the run's evaluation episodes), headline first, in table order:
#: ``success`` (tables: completion), ``time_s`` (completion time, failures at the limit),
#: ``progress`` (the task's ``info["progress"]`` at the end), ``rel_progress`` (the path rate
#: relative to running without the shield, set by the report:
#: [`relative_progress`][policies.jobs.benchmark.cells.relative_progress]), ``stops``,
#: ``interventions`` (tables: refused, the proposals the shield replaced),
#: ``contacts_while_moving``, then the rest; ``path_rate`` is the mean of ``progress / time_s``.
METRICS: tuple[str, ...] = (
    "success",
    "time_s",
    "progress",
    "rel_progress",
    "stops",
    "interventions",
    "contacts_while_moving",
    "contact_episodes",
    "tracking_error",
    "completion_time_s",
    "return",
)


def json_safe(x: Any) -> Any:
    """``x`` with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def setting_key(scenario: str, pool: str) -> str:
    """``<scenario>/<pool>``: the name of an evaluation setting."""
    return f"{scenario}/{pool}"


def _record_error(step: Step, errors: list[list[float]]) -> None:
    """Per step, the distance from the task's reference: DrawLetter's ``tracking_error`` (to
    the demonstration mean), Reach's ``distance`` (of the commanded EE to the target)."""
    if step.t == 0:
        errors.append([])
        return
    err = step.info.get("tracking_error", step.info.get("distance"))
    if err is not None and math.isfinite(err):
        errors[-1].append(float(err))


def episode_record(e: EpisodeStats, dt: float) -> dict[str, Any]:
    """One evaluation episode's figures: ``time_s`` the completion time with a failure at the
    episode limit ([`EpisodeStats`][safeshield_env.rollout.EpisodeStats]), ``duration_s`` the
    time played, ``completion_time_s`` only on success, ``path_rate`` ``progress / time_s``
    (1/s). Cell files of earlier versions have ``time_s`` as the time played and no
    ``progress``."""
    d = e.as_dict()
    d["duration_s"] = e.steps * dt
    d["completion_time_s"] = e.steps * dt if e.success else None
    d["contact_episode"] = e.contacts_while_moving > 0
    d["path_rate"] = path_rate(e.progress, e.time_s)
    return d


def run_summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Means of a run's episodes (``METRICS`` but ``rel_progress``, which needs another run:
    [`relative_progress`][policies.jobs.benchmark.cells.relative_progress]); completion time
    over successful ones only (None without any); a figure no episode has (episodes of an
    earlier version: ``progress``) is None."""

    def mean(vals: list[float | None]) -> float | None:
        vals = [v for v in vals if v is not None and math.isfinite(v)]
        return sum(vals) / len(vals) if vals else None

    return {
        "episodes": len(episodes),
        "success": mean([float(e["success"]) for e in episodes]),
        # an earlier version's time_s is the time played (it has no duration_s): not used
        "time_s": mean([e.get("time_s") if "duration_s" in e else None for e in episodes]),
        "progress": mean([e.get("progress") for e in episodes]),
        "path_rate": mean([e.get("path_rate") for e in episodes]),
        "tracking_error": mean([e["tracking_error"] for e in episodes]),
        "interventions": mean([float(e["interventions"]) for e in episodes]),
        "stops": mean([float(e["stops"]) for e in episodes]),
        "contacts_while_moving": mean([float(e["contacts_while_moving"]) for e in episodes]),
        "contact_episodes": mean([float(e["contact_episode"]) for e in episodes]),
        "completion_time_s": mean([e["completion_time_s"] for e in episodes]),
        "return": mean([e["return"] for e in episodes]),
    }


def reference_of(suite: Suite, baseline: str) -> str | None:
    """The baseline whose unshielded runs ``baseline``'s relative progress is measured against:
    itself when the suite runs it without the shield too (the oracle never: it is not a run),
    else the first ``pd`` baseline the suite runs without the shield; None with neither."""
    b = suite.baselines[baseline]
    if False in b.shields and b.kind != "oracle":
        return baseline
    return next(
        (n for n, b in suite.baselines.items() if b.kind == "pd" and False in b.shields), None
    )


def relative_progress(suite: Suite, cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The cells with ``rel_progress`` in every evaluation summary: the run's mean path rate
    (``progress / time_s`` per episode) over that of the unshielded run of the
    [`reference_of`][policies.jobs.benchmark.cells.reference_of] baseline with the same task,
    seed and setting (the same evaluation episodes), SaRA's availability measure (Thumm et
    al. 2024). None where that run is missing (not run yet, or no reference in the suite), or
    either rate is (cells of an earlier version) or the reference's is 0. An unshielded run
    against itself: 1.0.

    Parameters
    ----------
    suite : Suite
        The suite (its baselines name the references).
    cells : list of dict
        Cell results as [`run_cell`][policies.jobs.benchmark.cells.run_cell] writes them.

    Returns
    -------
    list of dict
        The cells, copied (the input is not changed), each evaluation summary with
        ``rel_progress`` (float or None).
    """
    rates = {
        (c["task"], c["baseline"], c["shield"], c["seed"], setting): ev["summary"].get("path_rate")
        for c in cells
        for setting, ev in c["evals"].items()
    }
    out = []
    for c in cells:
        ref = reference_of(suite, c["baseline"]) if c["baseline"] in suite.baselines else None
        evals = {}
        for setting, ev in c["evals"].items():
            mine = ev["summary"].get("path_rate")
            theirs = None if ref is None else rates.get((c["task"], ref, False, c["seed"], setting))
            rel = None if mine is None or not theirs else mine / theirs
            evals[setting] = {**ev, "summary": {**ev["summary"], "rel_progress": rel}}
        out.append({**c, "evals": evals})
    return out


def task_env_kwargs(suite: Suite, cell: Cell) -> dict[str, Any]:
    """``make_env`` keyword arguments of the cell's task (no people yet)."""
    task = suite.tasks[cell.task]
    return {"env_id": task.env_id, **task.env}


def train_config_file(suite: Suite, b: Baseline, out: Path) -> Path:
    """The learner's train config for this suite, ``<out>/train_configs/<baseline>.yaml``: its
    ``config`` as ``base:`` with the suite's shield preset, no periodic evaluation (the final
    model is what is reported), the suite's checkpoint interval and the baseline's overrides."""
    from policies.jobs.rl.config import read_train_yaml
    from safeshield_env.config import config_path

    base = config_path("train", str(b.options["config"])).resolve()
    hyper = dict(b.options.get("hyperparams") or {})
    data: dict[str, Any] = {
        "base": str(base),
        "shield": {"config": suite.shield},
        "train": {
            "eval_freq": 0,
            "checkpoint_freq": suite.checkpoint_every,
            **(b.options.get("train") or {}),
        },
    }
    if hyper:
        data[ENV_ID] = hyper
        if SHIELDED_ENV_ID in read_train_yaml(base):
            data[SHIELDED_ENV_ID] = hyper
    f = out / "train_configs" / f"{b.name}.yaml"
    f.parent.mkdir(parents=True, exist_ok=True)
    text = f"# written by safeshield benchmark (suite {suite.name})\n" + yaml.safe_dump(data)
    if not f.is_file() or f.read_text() != text:
        with atomic_open(f) as fh:
            fh.write(text)
    return f


def _train(suite: Suite, cell: Cell, out: Path) -> tuple[Any, dict[str, Any]]:
    from policies.jobs.rl.checkpoints import load_trained
    from policies.jobs.rl.sweep import train_or_continue

    b = suite.baselines[cell.baseline]
    people = {"scenario": suite.train_scenario, "scenario_pool": suite.train_pool}
    overrides = {**task_env_kwargs(suite, cell), **(people if suite.train_scenario else {})}
    cpu0 = time.process_time()
    res, resumed = train_or_continue(
        str(b.options["algo"]),
        train_config_file(suite, b, out),
        out / "runs" / cell.name,
        shield=cell.shield,
        timesteps=suite.timesteps,
        seed=cell.seed,
        env_overrides=overrides,
    )
    tr = res.training
    info = {
        "timesteps": res.num_timesteps,
        "wall_s": tr.get("wall_time_s"),
        "steps_per_s": res.num_timesteps / max(float(tr.get("wall_time_s") or 0.0), 1e-9),
        "episodes": tr.get("episodes"),
        "contacts_while_moving": tr.get("contacts_while_moving"),
        "resumed": resumed,
        # CPU seconds of this segment (one process, one env): core-hours on a shared machine
        "cpu_s": time.process_time() - cpu0,
        "model": str(res.model_path),
    }
    return load_trained(res.model_path).policy, info


def policy_factory(suite: Suite, cell: Cell, out: Path) -> tuple[Callable, dict | None]:
    """``make(env) -> policy`` for the cell's baseline (a learner is trained first) and the
    training figures (None for the non-learners)."""
    b = suite.baselines[cell.baseline]
    if b.kind == "zero":
        from policies.scripted import zero_policy

        return (lambda env: zero_policy), None
    if b.kind == "pd":
        from policies.scripted import TrackingController

        return (lambda env: TrackingController(env.unwrapped.robot_config.a_max)), None
    if b.kind == "timed":
        from policies.timing import TimedTracker

        detours = tuple(float(d) for d in b.options.get("detours") or ())
        return (lambda env: TimedTracker(env, detours=detours)), None
    if b.kind == "hsmm_mpc":
        from policies.hsmm_mpc import HSMMMPCPolicy

        rp = str(b.options.get("replanning", "none"))
        return (lambda env: HSMMMPCPolicy.from_env(env, replanning=rp)), None
    policy, info = _train(suite, cell, out)
    return (lambda env: policy), info


def oracle_records(suite: Suite, cell: Cell, env: Any) -> list[dict[str, Any]]:
    """The ceiling's episodes of one evaluation setting ([`policies.oracle`][]: computed from
    the people's true future, not run): the same figures as a run's episodes, ``stops`` the
    times it comes to rest before the end, no contact (by construction), no return."""
    from policies.oracle import oracle_episode

    b = suite.baselines[cell.baseline]
    margin, cap = float(b.options.get("margin", 0.0)), str(b.options.get("speed_cap", "robot"))
    dt, first = env.unwrapped.dt, suite.episode_seed(cell.seed)
    records = []
    for i in range(suite.eval_episodes):
        r = oracle_episode(env, first + i, margin, cap)
        steps = int(round(r.time_s / dt))
        records.append(
            {
                "episode": i,
                "seed": first + i,
                "steps": steps,
                "return": None,
                "success": bool(r.complete),
                "contacts_while_moving": 0,
                "interventions": 0,
                "stops": r.waits,
                "tracking_error": None,
                "progress": float(r.progress),
                "time_s": float(r.time_s),
                "duration_s": steps * dt,
                "completion_time_s": float(r.time_s) if r.complete else None,
                "contact_episode": False,
                "path_rate": path_rate(float(r.progress), float(r.time_s)),
            }
        )
    return records


def run_cell(suite: Suite, cell: Cell, out: str | Path) -> dict[str, Any]:
    """Train (learners, resuming from a checkpoint if there is one) and evaluate one cell; the
    oracle's cells are computed (``oracle_records``)."""
    out = Path(out)
    t0, cpu0 = time.perf_counter(), time.process_time()
    oracle = suite.baselines[cell.baseline].kind == "oracle"
    make_policy, training = (None, None) if oracle else policy_factory(suite, cell, out)
    evals = {}
    for scenario, pool in suite.eval_settings:
        env = make_env(
            {"config": suite.shield} if cell.shield else None,
            **task_env_kwargs(suite, cell),
            scenario=scenario,
            scenario_pool=pool,
        )
        if oracle:
            try:
                eps = oracle_records(suite, cell, env)
            finally:
                env.close()
            evals[setting_key(scenario, pool)] = {"summary": run_summary(eps), "episodes": eps}
            continue
        errors: list[list[float]] = []
        try:
            stats = run_episodes(
                env,
                make_policy(env),
                episodes=suite.eval_episodes,
                seed=suite.episode_seed(cell.seed),
                on_step=functools.partial(_record_error, errors=errors),
            )
            dt = env.unwrapped.dt
        finally:
            env.close()
        eps = [episode_record(e, dt) for e in stats]
        for e, errs in zip(eps, errors, strict=True):
            e["tracking_error"] = float(np.mean(errs)) if errs else None
        evals[setting_key(scenario, pool)] = {"summary": run_summary(eps), "episodes": eps}
    return json_safe(
        {
            **asdict(cell),
            "name": cell.name,
            "kind": suite.baselines[cell.baseline].kind,
            "training": training,
            "evals": evals,
            "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - cpu0,
        }
    )


__all__ = [
    "METRICS",
    "json_safe",
    "oracle_records",
    "reference_of",
    "relative_progress",
    "run_cell",
    "run_summary",
    "setting_key",
]
