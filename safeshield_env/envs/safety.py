"""Safety-Gymnasium's step API: ``step`` returns ``(obs, reward, cost, terminated, truncated,
info)``, the cost beside the reward instead of inside ``info``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.errors import ConfigError

#: The cost keys every step's ``info`` has: contact while moving, and the shield's substitution.
COST_KEYS = ("cost", "cost_intervention")


class SafetyGymnasiumStep(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Return the cost as the third element of ``step`` (Safety-Gymnasium's 6-tuple).

    ``reset`` is unchanged (``obs, info``). Use it outermost: Gymnasium's own wrappers and
    checkers expect the 5-tuple.

    Parameters
    ----------
    env : gymnasium.Env
        A SafeShield env (any id, shielded or not).
    cost_keys : str or sequence of str
        The ``info`` keys summed into the cost: ``"cost"`` (default: ground-truth contact while
        moving), ``"cost_intervention"`` (1.0 on a step the shield substituted), or both.
    """

    def __init__(self, env: gym.Env, cost_keys: str | Sequence[str] = "cost"):
        keys = (cost_keys,) if isinstance(cost_keys, str) else tuple(cost_keys)
        unknown = [k for k in keys if k not in COST_KEYS]
        if not keys or unknown:
            raise ConfigError(f"cost_keys: expected some of {COST_KEYS}, got {cost_keys!r}")
        gym.utils.RecordConstructorArgs.__init__(self, cost_keys=keys)
        gym.Wrapper.__init__(self, env)
        self.cost_keys = keys

    def step(self, action: Any) -> tuple[Any, float, float, bool, bool, dict]:  # type: ignore[override]
        """``(obs, reward, cost, terminated, truncated, info)``; ``info`` keeps the keys."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        cost = float(np.sum([info[k] for k in self.cost_keys]))
        return obs, reward, cost, terminated, truncated, info
