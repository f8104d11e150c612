"""The drawing task (``safeshield_env.task.draw_letter``): v1's success needs the drawing, so going
to the end point and waiting fails it."""

from __future__ import annotations

import gymnasium as gym
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_V1_ID,
)
from tests.episodes import episode, pd


@pytest.mark.parametrize("letter", ["S", "C"])
def test_drawing_test_fails_the_end_point_and_wait_policy(letter):
    """v0's success (end at rest) is met by going to the end point and waiting; v1's needs the
    drawing. The PD tracker passes both."""
    results = {}
    for env_id in (safeshield_env.ENV_ID, DRAW_LETTER_V1_ID):
        env = gym.make(env_id, letter=letter, human_motion=None)
        end = env.unwrapped.ref[-1, :3]
        for name, policy in (("pd", pd), ("endpoint", lambda o, e=end: pd(o, e))):
            _, infos, _, term, _ = episode(env, policy)
            results[env_id, name] = (infos[-1]["is_success"], infos[-1]["drawing_error"])
        env.close()
    assert results[safeshield_env.ENV_ID, "endpoint"][0]  # the hole v1 closes
    assert not results[DRAW_LETTER_V1_ID, "endpoint"][0]
    assert results[DRAW_LETTER_V1_ID, "endpoint"][1] > 0.04
    assert results[DRAW_LETTER_V1_ID, "pd"][0] and results[DRAW_LETTER_V1_ID, "pd"][1] < 0.01
