"""The replay buffer that stores the shield's executed action (``shield.store_executed_action``):
off-policy training where the critic learns the value of what really happened."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer


def executed_buffer_actions(
    buffer_action: np.ndarray, infos: Sequence[Mapping[str, Any]], space: gym.spaces.Box
) -> np.ndarray:
    """Replace each env's buffer action by the shield's executed action where it intervened.

    The executed action (in the action space's units, as the env received it) is rescaled to
    [-1, 1] exactly as SB3 scales its buffer actions (``policy.scale_action``) and clipped.
    """
    out = np.array(buffer_action, dtype=np.float32, copy=True)
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    for i, info in enumerate(infos):
        sh = info.get("shield") if isinstance(info, Mapping) else None
        if not sh or not sh.get("intervened"):
            continue
        a = np.asarray(sh["executed_action"], dtype=np.float64).reshape(out.shape[1:])
        out[i] = np.clip(2.0 * (a - low) / (high - low) - 1.0, -1.0, 1.0)
    return out


class ExecutedActionReplayBuffer(ReplayBuffer):
    """ReplayBuffer that stores the shield's executed action instead of the proposed one on the
    steps where the shield intervened (``shield.store_executed_action: true``)."""

    #: Stored transitions whose action was replaced (for tests and diagnostics).
    substituted: int = 0

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        """As ``ReplayBuffer.add``, with the executed action where the shield intervened."""
        new = executed_buffer_actions(
            np.asarray(action).reshape(self.n_envs, -1), infos, self.action_space
        )
        self.substituted += int(np.any(new != np.asarray(action).reshape(new.shape), axis=1).sum())
        super().add(obs, next_obs, new, reward, done, infos)
