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
from safeshield_env.rollout import EpisodeStats, Step, run_episodes

#: Per-run figures (means over the run's evaluation episodes), in table order.
METRICS: tuple[str, ...] = (
    "success",
    "tracking_error",
    "interventions",
    "stops",
    "contacts_while_moving",
    "contact_episodes",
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
    """One evaluation episode's figures; ``completion_time_s`` only on success."""
    d = e.as_dict()
    d["time_s"] = e.steps * dt
    d["completion_time_s"] = e.steps * dt if e.success else None
    d["contact_episode"] = e.contacts_while_moving > 0
    return d


def run_summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Means of a run's episodes (``METRICS``); completion time over successful ones only
    (None without any)."""

    def mean(vals: list[float]) -> float | None:
        vals = [v for v in vals if v is not None and math.isfinite(v)]
        return sum(vals) / len(vals) if vals else None

    return {
        "episodes": len(episodes),
        "success": mean([float(e["success"]) for e in episodes]),
        "tracking_error": mean([e["tracking_error"] for e in episodes]),
        "interventions": mean([float(e["interventions"]) for e in episodes]),
        "stops": mean([float(e["stops"]) for e in episodes]),
        "contacts_while_moving": mean([float(e["contacts_while_moving"]) for e in episodes]),
        "contact_episodes": mean([float(e["contact_episode"]) for e in episodes]),
        "completion_time_s": mean([e["completion_time_s"] for e in episodes]),
        "return": mean([e["return"] for e in episodes]),
    }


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
    if b.kind == "hsmm_mpc":
        from policies.hsmm_mpc import HSMMMPCPolicy

        rp = str(b.options.get("replanning", "none"))
        return (lambda env: HSMMMPCPolicy.from_env(env, replanning=rp)), None
    policy, info = _train(suite, cell, out)
    return (lambda env: policy), info


def run_cell(suite: Suite, cell: Cell, out: str | Path) -> dict[str, Any]:
    """Train (learners, resuming from a checkpoint if there is one) and evaluate one cell."""
    out = Path(out)
    t0, cpu0 = time.perf_counter(), time.process_time()
    make_policy, training = policy_factory(suite, cell, out)
    evals = {}
    for scenario, pool in suite.eval_settings:
        env = make_env(
            {"config": suite.shield} if cell.shield else None,
            **task_env_kwargs(suite, cell),
            scenario=scenario,
            scenario_pool=pool,
        )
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


__all__ = ["METRICS", "json_safe", "run_cell", "run_summary", "setting_key"]
