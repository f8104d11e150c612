"""The training envs: one env per worker (the env, the shield if configured, the per-episode
figures for Monitor, Monitor itself) and the VecEnv around them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from policies.rl.config import ShieldSettings, TrainConfig
from safeshield_env.envs.make import make_env
from safeshield_env.errors import SafeShieldError

#: Per-episode figures Monitor writes to its CSV (from the final step's info).
EPISODE_KEYS: tuple[str, ...] = ("is_success", "contacts_while_moving", "interventions", "stops")


class EpisodeFigures(gym.Wrapper):
    """Copies the shield's counters into flat info keys (``interventions``, ``stops``; 0
    without a shield) so that Monitor can write them with the other :data:`EPISODE_KEYS`."""

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        sh = info.get("shield") or {}
        info["interventions"] = int(sh.get("interventions", 0))
        info["stops"] = int(sh.get("stops", 0))
        info.setdefault("is_success", False)
        info.setdefault("contacts_while_moving", 0)
        return obs, r, term, trunc, info


def training_env_fn(
    env_kwargs: Mapping[str, Any] | None = None,
    shield: ShieldSettings | None = None,
    rank: int = 0,
    monitor_dir: str | Path | None = None,
    append_monitor: bool = False,
) -> Callable[[], gym.Env]:
    """A picklable factory of one training env: :func:`~safeshield_env.envs.make.make_env`
    (inside the shield if ``shield.enabled``), :class:`EpisodeFigures`, and SB3's Monitor (CSV
    ``monitor_dir/<rank>.monitor.csv``).

    Seeding is left to the VecEnv (``venv.seed(s)`` resets env ``i`` with ``s + i``).
    """
    kwargs = dict(env_kwargs or {})
    shield_arg = shield.shield_arg() if shield is not None else None

    def _init() -> gym.Env:
        env = EpisodeFigures(make_env(shield_arg, **kwargs))
        filename = None
        if monitor_dir is not None:
            Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(Path(monitor_dir) / str(rank))
        return Monitor(
            env, filename, info_keywords=EPISODE_KEYS, override_existing=not append_monitor
        )

    return _init


def make_vec_env(
    cfg: TrainConfig,
    monitor_dir: str | Path | None = None,
    vecnormalize_path: str | Path | None = None,
    append_monitor: bool = False,
) -> VecEnv:
    """The training VecEnv of ``cfg``: SubprocVecEnv (DummyVecEnv for one env or
    ``train.vec_env: dummy``) and VecNormalize if configured, with its statistics loaded from
    ``vecnormalize_path`` when given (resume)."""
    n = cfg.n_envs
    fns = [training_env_fn(cfg.env, cfg.shield, i, monitor_dir, append_monitor) for i in range(n)]
    kind = cfg.train.vec_env
    if kind == "subproc" or (kind == "auto" and n > 1):
        venv: VecEnv = SubprocVecEnv(fns)
    else:
        venv = DummyVecEnv(fns)
    norm = cfg.normalize_kwargs
    if norm is None:
        if vecnormalize_path is not None:
            raise SafeShieldError(
                f"{vecnormalize_path}: VecNormalize stats given for a run without normalize"
            )
        return venv
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, **norm)
