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


@pytest.mark.parametrize("letter", ["S", "M", "C"])
def test_progress_is_0_at_reset_and_1_once_the_pd_tracker_has_drawn_the_letter(letter):
    """``info["progress"]``: 0 at reset, never falling, 1 exactly when the PD tracker
    completes the letter alone; going to the end point and waiting draws a part only."""
    env = gym.make(DRAW_LETTER_V1_ID, letter=letter, human_motion=None)
    _, infos, _, term, _ = episode(env, pd)
    progress = [i["progress"] for i in infos]
    assert progress[0] == 0.0 and term and infos[-1]["is_success"]
    assert progress[-1] == 1.0
    assert all(0.0 <= p <= 1.0 for p in progress)
    assert all(b >= a for a, b in zip(progress, progress[1:], strict=False))  # never falls
    end = env.unwrapped.ref[-1, :3]
    _, infos, _, _, _ = episode(env, lambda o: pd(o, end))
    assert infos[0]["progress"] == 0.0 and infos[-1]["progress"] < 0.6
    env.close()


def test_progress_counts_the_segments_drawn_within_the_tolerance():
    """The drawn length over the reference's: a segment counts when both its ends are within
    ``PROGRESS_TOLERANCE`` of a drawn point."""
    import numpy as np

    from safeshield_env.task.draw_letter import PROGRESS_TOLERANCE

    env = gym.make(DRAW_LETTER_V1_ID, letter="M", human_motion=None)
    env.reset(seed=0)
    task = env.unwrapped.task
    n = len(task.ref)
    seg = np.linalg.norm(np.diff(task.ref[:, :3], axis=0), axis=1)
    task._nearest = np.full(n, np.inf)
    task._nearest[: n // 2] = PROGRESS_TOLERANCE  # the first half drawn, at the tolerance
    assert task.progress() == pytest.approx(seg[: n // 2 - 1].sum() / seg.sum())
    task._nearest[:] = PROGRESS_TOLERANCE * 1.01
    assert task.progress() == 0.0
    env.close()
