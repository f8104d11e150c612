"""The learners' env wrappers: one training env per worker (the env, the shield if asked for, the
per-episode figures for Monitor, Monitor itself). The VecEnv of a train config around them is
``policies.jobs.rl.train.make_vec_env``."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor

from safeshield_env.envs.make import make_env

#: Per-episode figures Monitor writes to its CSV (from the final step's info).
EPISODE_KEYS: tuple[str, ...] = ("is_success", "contacts_while_moving", "interventions", "stops")


class EpisodeFigures(gym.Wrapper):
    """Copies the shield's counters into flat info keys (``interventions``, ``stops``; 0
    without a shield) so that Monitor can write them with the other ``EPISODE_KEYS``."""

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
    shield: bool | Mapping[str, Any] | None = None,
    rank: int = 0,
    monitor_dir: str | Path | None = None,
    append_monitor: bool = False,
) -> Callable[[], gym.Env]:
    """A picklable factory of one training env: [`make_env`][safeshield_env.envs.make.make_env]
    (inside the shield if ``shield`` asks for it: make_env's ``shield`` argument, e.g. a train
    config's ``ShieldSettings.shield_arg()``), ``EpisodeFigures``, and SB3's Monitor (CSV
    ``monitor_dir/<rank>.monitor.csv``).

    Seeding is left to the VecEnv (``venv.seed(s)`` resets env ``i`` with ``s + i``).
    """
    kwargs = dict(env_kwargs or {})

    def _init() -> gym.Env:
        env = EpisodeFigures(make_env(shield, **kwargs))
        filename = None
        if monitor_dir is not None:
            Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(Path(monitor_dir) / str(rank))
        return Monitor(
            env, filename, info_keywords=EPISODE_KEYS, override_existing=not append_monitor
        )

    return _init
