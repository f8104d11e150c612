"""Gymnasium's and SB3's env checkers on every v1 id (shielded ids with the shield), the
headless render check, and the ``human`` render mode failing cleanly without a display."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

from safeshield_env import (
    DRAW_LETTER_SHIELDED_V1_ID,
    DRAW_LETTER_V1_ID,
    REACH_SHIELDED_V1_ID,
    REACH_V1_ID,
    V1_IDS,
    V2_IDS,
)
from safeshield_env.errors import SafeShieldError
from safeshield_env.shield import ShieldWrapper


def _headless_render_check(env_id: str, **kw) -> None:
    """Gymnasium's render check for ``rgb_array`` (the ``human`` mode needs a display: where
    there is none it must fail with our error, not a crash)."""
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = gym.make(env_id, render_mode="rgb_array", **kw)
    env.reset(seed=0)
    env_render_passive_checker(env)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.close()


CHECK_CASES = [(i, {}) for i in V1_IDS + V2_IDS] + [
    (REACH_V1_ID, {"goal_observation": True}),
    (REACH_SHIELDED_V1_ID, {"goal_observation": True}),
]
#: ``make test-fast`` checks a drawing id with its shield and the goal observation (~2 s each
#: with Gymnasium's checker); ``make test`` every case.
FAST_CHECKS = {(DRAW_LETTER_SHIELDED_V1_ID, ()), (REACH_V1_ID, (("goal_observation", True),))}
CHECK_PARAMS = [
    pytest.param(
        i, kw, id=f"{i}-{kw}",
        marks=() if (i, tuple(kw.items())) in FAST_CHECKS else pytest.mark.slow,
    )
    for i, kw in CHECK_CASES
]  # fmt: skip


@pytest.mark.parametrize(("env_id", "kw"), CHECK_PARAMS)
def test_gymnasium_check_env_on_v1(env_id, kw):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, **kw)
    # Shielded ids are checked with the shield (the outermost wrapper: that is the env);
    # unshielded ones raw, as the checker recommends. The render check would open the
    # "human" mode (PyBullet's GUI): headless, it is skipped and rgb_array checked below.
    target = env if isinstance(env, ShieldWrapper) else env.unwrapped
    gui = bool(os.environ.get("DISPLAY"))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(target, skip_render_check=not gui)
    env.close()
    if not gui:
        _headless_render_check(env_id, **kw)


@pytest.mark.parametrize(("env_id", "kw"), CHECK_CASES, ids=lambda c: str(c))
def test_sb3_check_env_on_v1(env_id, kw):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id, **kw)
    target = env if isinstance(env, ShieldWrapper) else env.unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(target, warn=True)
    msgs = [str(w.message) for w in caught if "stable_baselines3" in (w.filename or "")]
    assert not msgs, msgs
    env.close()


def test_human_render_mode_fails_cleanly_without_a_display(monkeypatch):
    if os.environ.get("DISPLAY"):
        pytest.skip("a display is present")
    with pytest.raises(SafeShieldError):
        gym.make(DRAW_LETTER_V1_ID, render_mode="human", human_motion=None)
