"""``safeshield evaluate``'s engine: run a trained model or a named policy for N episodes, with or
without the shield, and report per-episode and summary figures.

Every policy goes through [`safeshield_env.rollout.run_episodes`][] (one loop for all), so the
figures of an SB3 agent, the HSMM-MPC policy and the trivial ``zero``/``random`` policies are
computed the same way.

Heavy imports (torch, stable-baselines3) happen only when a model is evaluated, and the HSMM
stack only for ``hsmm-mpc``, so evaluating a trivial policy starts quickly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from policies.scripted import RandomPolicy, zero_policy
from safeshield_env.envs.make import make_env
from safeshield_env.errors import SafeShieldError
from safeshield_env.rollout import EpisodeStats, run_episodes, summarize

#: Named policies of ``--policy``.
POLICIES: tuple[str, ...] = ("hsmm-mpc", "zero", "random")

#: Keys of the JSON summary line that every consumer may rely on.
SUMMARY_KEYS: tuple[str, ...] = (
    "episodes",
    "return_mean",
    "success_rate",
    "contacts_while_moving",
    "interventions_mean",
    "stops_mean",
)


def named_policy(name: str, env: gym.Env, seed: int = 0) -> Callable | Any:
    """The policy called ``name`` (one of ``POLICIES``) for ``env``."""
    if name == "zero":
        return zero_policy
    if name == "random":
        return RandomPolicy(seed, int(np.prod(env.action_space.shape)))
    if name == "hsmm-mpc":
        from policies.hsmm_mpc import HSMMMPCPolicy  # the HSMM stack only when asked for

        # the model of the env's letter, fitted on its demonstrations (cached after the first fit)
        return HSMMMPCPolicy.from_env(env)
    raise SafeShieldError(f"--policy: unknown policy {name!r}; choose one of {list(POLICIES)}")


@dataclass
class Evaluation:
    """Result of [`evaluate`][policies.jobs.rl.evaluate.evaluate].

    Attributes
    ----------
    policy : str
        ``"model:<path>"`` or the policy name.
    shield : bool
        Whether the env ran inside the shield.
    env_kwargs : dict
        Env overrides used.
    episodes : list of EpisodeStats
        Per-episode figures.
    summary : dict
        [`safeshield_env.rollout.summarize`][] plus ``policy`` and ``shield``.
    """

    policy: str
    shield: bool
    env_kwargs: dict[str, Any]
    episodes: list[EpisodeStats] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (``episodes`` as dicts)."""
        return {
            "policy": self.policy,
            "shield": self.shield,
            "env_kwargs": self.env_kwargs,
            "episodes": [e.as_dict() for e in self.episodes],
            "summary": self.summary,
        }


def evaluate(
    model: str | Path | None = None,
    policy: str | None = None,
    shield: bool | str | None = None,
    episodes: int = 5,
    seed: int = 0,
    env_kwargs: Mapping[str, Any] | None = None,
    deterministic: bool = True,
) -> Evaluation:
    """Evaluate a trained model or a named policy.

    Parameters
    ----------
    model : path, optional
        An SB3 ``.zip`` (from ``safeshield train`` or rl_zoo3). Its VecNormalize statistics are
        loaded from beside it, and its run's env kwargs and shield setting are the defaults.
    policy : str, optional
        One of ``POLICIES`` (exactly one of ``model`` and ``policy``).
    shield : bool or str, optional
        Run inside the shield; a string: inside the shield with that preset (name under
        ``configs/shield`` or YAML path); default: as the model was trained, else True.
    episodes, seed : int
        Episode ``i`` resets with ``seed + i``; ``seed`` also seeds the sampling of a
        stochastic SB3 model (torch's generator), so ``deterministic=False`` is reproducible.
    env_kwargs : mapping, optional
        Env overrides; they win over the run's saved env settings.
    deterministic : bool
        Deterministic actions of an SB3 model.

    Returns
    -------
    Evaluation
    """
    if (model is None) == (policy is None):
        raise SafeShieldError("give exactly one of --model PATH and --policy NAME")
    kwargs: dict[str, Any] = {}
    shield_options: dict[str, Any] = {}
    trained_shield = True
    agent = None
    if model is not None:
        from policies.jobs.rl import require_rl

        require_rl("evaluate --model")
        from stable_baselines3.common.utils import set_random_seed

        from policies.jobs.rl.checkpoints import load_trained  # torch/SB3 only for a model

        trained = load_trained(model)
        agent = trained.policy
        set_random_seed(seed)  # the policy samples from torch's global generator
        kwargs.update(trained.env_kwargs)
        shield_options = dict(trained.shield_options)
        if trained.shield is not None:
            trained_shield = trained.shield
        label = f"model:{model}"
    else:
        label = str(policy)
    kwargs.update(env_kwargs or {})
    if isinstance(shield, str):
        shield_options["config"] = shield
    use_shield = trained_shield if shield is None else bool(shield)
    env = make_env(shield_options if use_shield else None, **kwargs)
    try:
        if agent is None:
            agent = named_policy(str(policy), env, seed)
        stats = run_episodes(env, agent, episodes=episodes, seed=seed, deterministic=deterministic)
    finally:
        env.close()
    summary: dict[str, Any] = dict(summarize(stats))
    summary.update(policy=label, shield=use_shield)
    return Evaluation(label, use_shield, kwargs, stats, summary)


_COLUMNS = (
    ("episode", "ep", "{:d}"),
    ("seed", "seed", "{:d}"),
    ("steps", "steps", "{:d}"),
    ("return_", "return", "{:.3f}"),
    ("success", "success", "{}"),
    ("interventions", "interventions", "{:d}"),
    ("stops", "stops", "{:d}"),
    ("contacts_while_moving", "contacts_moving", "{:d}"),
    ("tracking_error", "track_err_m", "{:.4f}"),
)


def format_table(ev: Evaluation) -> str:
    """Per-episode table followed by the summary, as plain text."""
    rows = [[fmt.format(getattr(e, attr)) for attr, _, fmt in _COLUMNS] for e in ev.episodes]
    heads = [h for _, h, _ in _COLUMNS]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
    line = "  ".join(h.rjust(w) for h, w in zip(heads, widths, strict=True))
    env = ", ".join(f"{k}={v}" for k, v in ev.env_kwargs.items()) or "defaults"
    head = f"policy {ev.policy}, shield {'on' if ev.shield else 'off'}, env {env}"
    out = [head, line, "-" * len(line)]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    s = ev.summary
    out.append("-" * len(line))
    out.append(
        f"episodes {s['episodes']}  return {s['return_mean']:.3f} +- {s['return_std']:.3f}  "
        f"success {s['success_rate']:.2f}  interventions/ep {s['interventions_mean']:.2f}  "
        f"stops/ep {s['stops_mean']:.2f}  contacts while moving {s['contacts_while_moving']}  "
        f"tracking error {s['tracking_error_mean']:.4f} m"
    )
    return "\n".join(out)
