"""One assembly (``safeshield_env.envs.make``): ``gym.make`` of a shielded id and ``make_env`` build
the same wrapper chain, the spec rebuilds it, and the two regressions of that assembly."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_SHIELDED_V1_ID,
    DRAW_LETTER_V1_ID,
    REACH_SHIELDED_V1_ID,
    REACH_V1_ID,
)
from safeshield_env.envs.make import make_env
from safeshield_env.errors import ConfigError
from safeshield_env.shield import ShieldWrapper
from tests.episodes import wrapper_chain


@pytest.mark.parametrize("env_id", [safeshield_env.ENV_ID, DRAW_LETTER_V1_ID, REACH_V1_ID])
def test_gym_make_and_make_env_assemble_the_shielded_env_alike(env_id):
    shielded_id = safeshield_env.SHIELDED_IDS[env_id]
    a = gym.make(shielded_id, human_motion=None)
    b = make_env(True, env_id=env_id, human_motion=None)
    assert isinstance(a, ShieldWrapper) and isinstance(b, ShieldWrapper)
    assert wrapper_chain(a) == wrapper_chain(b)
    assert a.spec.id == b.spec.id == shielded_id
    a.close()
    b.close()


@pytest.mark.parametrize("how", ["gym.make", "make_env"])
def test_truncation_reports_the_shield_episode(how):
    """Regression: gym.make put the shield inside TimeLimit, so on truncation only make_env
    reported info["shield"]["episode"]."""
    kw = {"human_motion": None, "max_episode_steps": 5}
    if how == "gym.make":
        env = gym.make(safeshield_env.SHIELDED_ENV_ID, **kw)
    else:
        env = make_env(True, **kw)
    env.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
    assert trunc and not term
    episode = {"steps": 5, "interventions": 0, "stops": 0, "outside_model_measurements": 0}
    assert info["shield"]["episode"] == episode
    env.close()


def test_shielded_id_refuses_shield_false():
    with pytest.raises(ConfigError, match="shield"):
        gym.make(DRAW_LETTER_SHIELDED_V1_ID, shield=False, human_motion=None)
    with pytest.raises(ConfigError, match="env_id"):
        make_env(True, env_id="SafeShield/Nope-v1")


def test_the_spec_rebuilds_the_same_assembly():
    env = gym.make(REACH_SHIELDED_V1_ID, human_motion=None, shield={"intervention_penalty": 2.0})
    again = gym.make(env.spec)
    assert isinstance(again, ShieldWrapper) and again.intervention_penalty == 2.0
    assert wrapper_chain(again) == wrapper_chain(env)
    env.close()
    again.close()
