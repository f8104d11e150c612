"""``SafetyGymnasiumStep`` (``safeshield_env.envs.safety``): the Safety-Gymnasium 6-tuple, its cost
the sum of the chosen info keys."""

from __future__ import annotations

import gymnasium as gym
import pytest

from safeshield_env import (
    DRAW_LETTER_V1_ID,
)
from safeshield_env.envs.make import make_env
from safeshield_env.envs.safety import SafetyGymnasiumStep
from safeshield_env.errors import ConfigError
from tests.episodes import into_person, pd


def test_safety_gymnasium_six_tuple(tmp_path):
    human, _ = into_person(tmp_path)
    env = SafetyGymnasiumStep(
        make_env(True, env_id=DRAW_LETTER_V1_ID, human_motion=human),
        cost_keys=("cost", "cost_intervention"),
    )
    obs, info = env.reset(seed=0)
    costs = []
    for _ in range(200):
        out = env.step(pd(obs))
        assert len(out) == 6
        obs, reward, cost, term, trunc, info = out
        assert isinstance(cost, float) and isinstance(reward, float)
        assert cost == info["cost"] + info["cost_intervention"]
        costs.append(cost)
        if term or trunc:
            break
    assert sum(costs) > 0
    env.close()
    plain = SafetyGymnasiumStep(gym.make(DRAW_LETTER_V1_ID, human_motion=human))
    obs, _ = plain.reset(seed=0)
    contact = 0.0
    for _ in range(200):
        obs, _, cost, _, _, info = plain.step(pd(obs))
        assert cost == info["cost"]
        contact += cost
    assert contact > 0
    plain.close()
    with pytest.raises(ConfigError, match="cost_keys"):
        SafetyGymnasiumStep(gym.make(DRAW_LETTER_V1_ID, human_motion=None), cost_keys="reward")
