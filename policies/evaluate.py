"""``safeshield evaluate``: run a trained model or a named policy for N episodes, with or without
the shield, and report per-episode and summary figures.

Every policy goes through :func:`safeshield_env.rollout.run_episodes` (one loop for all), so the
figures of an SB3 agent, the HSMM-MPC policy and the trivial ``zero``/``random`` policies are
computed the same way. With ``--json`` the summary is one JSON object on the last line of stdout.

Heavy imports (torch, stable-baselines3) happen only when a ``--model`` is evaluated, so the
``safeshield`` command starts quickly.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env import ENV_ID
from safeshield_env.atomic import atomic_open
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


def build_env(
    env_kwargs: Mapping[str, Any] | None = None,
    shield: bool = True,
    shield_options: Mapping[str, Any] | None = None,
) -> gym.Env:
    """``gym.make("SafeShield/DrawLetter-v0", **env_kwargs)``, inside the shield if ``shield``.

    Parameters
    ----------
    env_kwargs : mapping, optional
        Env overrides (``letter``, ``human_motion``, ``config``, ...).
    shield : bool
        Wrap in :class:`safeshield_env.shield.ShieldWrapper`.
    shield_options : mapping, optional
        Keyword arguments of ``ShieldWrapper`` (``config``, ``model``, ``intervention_penalty``).

    Returns
    -------
    gymnasium.Env
    """
    env = gym.make(ENV_ID, **dict(env_kwargs or {}))
    if not shield:
        return env
    try:
        from safeshield_env.shield import ShieldWrapper
    except ImportError as exc:
        env.close()
        raise SafeShieldError(
            f"the shield is not available ({exc}); run with --no-shield"
        ) from None
    return ShieldWrapper(env, **dict(shield_options or {}))


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^3`` from its own seeded generator."""

    def __init__(self, seed: int = 0, dim: int = 3):
        self.rng = np.random.default_rng(seed)
        self.dim = dim

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, self.dim).astype(np.float32)


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """No acceleration: the EE keeps its (initially zero) velocity."""
    return np.zeros(3, dtype=np.float32)


def _hsmm_mpc(env: gym.Env) -> Any:
    # Imported here: the module is another engineer's and may not exist yet.
    try:
        from policies.hsmm_mpc import HSMMMPCPolicy
    except ImportError as exc:
        raise SafeShieldError(
            f"--policy hsmm-mpc needs policies.hsmm_mpc.HSMMMPCPolicy, which is not available "
            f"({exc})"
        ) from None
    # the model of the env's letter, fitted on its demonstrations (cached after the first fit)
    return HSMMMPCPolicy.from_env(env)


def named_policy(name: str, env: gym.Env, seed: int = 0) -> Callable | Any:
    """The policy called ``name`` (one of :data:`POLICIES`) for ``env``."""
    if name == "zero":
        return zero_policy
    if name == "random":
        return RandomPolicy(seed, int(np.prod(env.action_space.shape)))
    if name == "hsmm-mpc":
        return _hsmm_mpc(env)
    raise SafeShieldError(f"--policy: unknown policy {name!r}; choose one of {list(POLICIES)}")


@dataclass
class Evaluation:
    """Result of :func:`evaluate`.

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
        :func:`safeshield_env.rollout.summarize` plus ``policy`` and ``shield``.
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
    shield: bool | None = None,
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
        One of :data:`POLICIES` (exactly one of ``model`` and ``policy``).
    shield : bool, optional
        Run inside the shield; default: as the model was trained, else True.
    episodes, seed : int
        Episode ``i`` resets with ``seed + i``.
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
        from policies.rl import load_trained  # torch/SB3 only when a model is evaluated

        trained = load_trained(model)
        agent = trained.policy
        kwargs.update(trained.env_kwargs)
        shield_options = dict(trained.shield_options)
        if trained.shield is not None:
            trained_shield = trained.shield
        label = f"model:{model}"
    else:
        label = str(policy)
    kwargs.update(env_kwargs or {})
    use_shield = trained_shield if shield is None else bool(shield)
    env = build_env(kwargs, use_shield, shield_options)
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


def register(sub) -> None:
    """Add ``safeshield evaluate`` to the CLI's subparsers."""
    e = sub.add_parser(
        "evaluate", help="evaluate a trained model or a named policy, with or without the shield"
    )
    which = e.add_mutually_exclusive_group(required=True)
    which.add_argument("--model", help="SB3 model .zip (VecNormalize stats loaded from beside it)")
    which.add_argument("--policy", choices=POLICIES, help="a named policy")
    sh = e.add_mutually_exclusive_group()
    sh.add_argument(
        "--shield",
        dest="shield",
        action="store_true",
        default=None,
        help="run inside the shield (default: as trained; on for --policy)",
    )
    sh.add_argument("--no-shield", dest="shield", action="store_false")
    e.add_argument("--episodes", type=int, default=5, help="number of episodes (default 5)")
    e.add_argument("--seed", type=int, default=0, help="episode i resets with seed + i")
    e.add_argument("--letter", choices=["S", "M", "C"])
    e.add_argument("--human", help="motion spec (deepmimic:<clip>, a .csv/.bvh/.npz) or 'none'")
    e.add_argument("--stochastic", action="store_true", help="sample actions of an SB3 model")
    e.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    e.add_argument("--out", help="also write per-episode figures and summary to this JSON file")
    e.set_defaults(func=_main)


def _main(args) -> int:
    kwargs: dict[str, Any] = {}
    if args.letter:
        kwargs["letter"] = args.letter
    if args.human:
        kwargs["human_motion"] = None if args.human == "none" else args.human
    ev = evaluate(
        model=args.model,
        policy=args.policy,
        shield=args.shield,
        episodes=args.episodes,
        seed=args.seed,
        env_kwargs=kwargs,
        deterministic=not args.stochastic,
    )
    print(format_table(ev))
    if args.out:
        with atomic_open(args.out) as f:
            json.dump(ev.as_dict(), f, indent=2)
        print(f"wrote {args.out}")
    if args.json:
        print(json.dumps(ev.summary, sort_keys=True))
    return 0
