"""Entry point of ``SafeShield/DrawLetterShielded-v0``: the env inside :class:`ShieldWrapper`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.shield.wrapper import ShieldWrapper


def make_shielded(shield: dict[str, Any] | None = None, **env_kwargs: Any) -> gym.Env:
    """``DrawLetterEnv(**env_kwargs)`` wrapped in ``ShieldWrapper(**shield)``.

    ``shield`` takes the wrapper's keyword arguments (``config``, ``model``, ``ee_radius``,
    ``intervention_penalty``); everything else goes to the env.
    """
    return ShieldWrapper(DrawLetterEnv(**env_kwargs), **(shield or {}))
