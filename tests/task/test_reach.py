"""The reach task (``safeshield_env.task.reach``, ``SafeShield/Reach-v1``): targets drawn from
``np_random`` in the workspace, success at the target and at rest, the goal-dict observation with a
vectorised ``compute_reward``, and HER training on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_V1_ID,
    REACH_SHIELDED_V1_ID,
    REACH_V1_ID,
)
from safeshield_env.errors import ConfigError
from tests.episodes import episode, pd


def test_reach_targets_are_drawn_from_np_random_inside_the_workspace():
    env = gym.make(REACH_V1_ID, human_motion=None)
    base = env.unwrapped
    lo, hi = base.arm.workspace
    goals = []
    for seed in range(20):
        env.reset(seed=seed)
        g = base.task.goal()
        assert np.all(g[:3] >= lo) and np.all(g[:3] <= hi) and np.all(g[3:] == 0)
        assert np.linalg.norm(g[:3] - base.task.start) >= base.cfg.task.reach.min_distance
        goals.append(g)
    env.reset(seed=3)
    np.testing.assert_array_equal(base.task.goal(), goals[3])
    assert len({tuple(g) for g in goals}) == 20
    env.close()


def test_reach_success_needs_the_target_and_rest():
    env = gym.make(REACH_V1_ID, human_motion=None)
    obs, _ = env.reset(seed=1)
    target = env.unwrapped.task.goal()[:3]
    _, infos, rewards, term, _ = episode(env, lambda o: pd(o, target), seed=1)
    x, v = env.unwrapped.plan_state()
    assert term and infos[-1]["is_success"]
    assert np.linalg.norm(x - target) < 0.02 and np.linalg.norm(v) < 0.01
    # reward rises as the EE closes in (dense, per second)
    assert rewards[-1] > rewards[0]
    env.close()


def test_goal_dict_observation_and_vectorised_compute_reward():
    env = gym.make(REACH_V1_ID, human_motion=None, goal_observation=True)
    obs, _ = env.reset(seed=2)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    base = env.unwrapped
    rows = []
    for _ in range(20):
        obs, r, _, _, info = env.step(env.action_space.sample())
        again = base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert r == again  # exactly: computed from the observed (float32) goals
        rows.append((obs["achieved_goal"], obs["desired_goal"], info, r))
    ach, des, infos, rs = zip(*rows)
    batch = base.compute_reward(np.array(ach), np.array(des), list(infos))
    assert batch.shape == (20,)
    np.testing.assert_allclose(batch, rs, atol=1e-6)
    env.close()


def test_goal_observation_needs_a_goal_task():
    with pytest.raises(ConfigError, match="goal_observation"):
        gym.make(DRAW_LETTER_V1_ID, human_motion=None, goal_observation=True)
    with pytest.raises(ConfigError, match="task"):
        gym.make(safeshield_env.ENV_ID, task="reach")


@pytest.mark.slow  # trains SAC with HER: 30-45 s per id, left out of `make test-fast`
@pytest.mark.parametrize("env_id", [REACH_V1_ID, REACH_SHIELDED_V1_ID])
def test_her_trains_on_the_goal_observation(env_id):
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make(env_id, human_motion=None, goal_observation=True, max_episode_time=1.0)
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=100,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(300)
    buf = model.replay_buffer
    assert buf.size() > 0
    # HER's relabelled rewards are the env's own reward function of the relabelled goals
    sample = buf.sample(64)
    ach = sample.next_observations["achieved_goal"].numpy()
    des = sample.observations["desired_goal"].numpy()
    r = env.unwrapped.compute_reward(ach, des, [{}] * len(ach))
    np.testing.assert_allclose(sample.rewards.numpy().ravel(), r, rtol=1e-5, atol=1e-6)
    env.close()


def test_reach_progress_is_the_fraction_of_the_distance_closed():
    """``info["progress"]``: 0 at reset, ``1 - d / d0`` of the commanded EE after, near 1 on
    success (within the tolerance of the target)."""
    env = gym.make(REACH_V1_ID, human_motion=None)
    env.reset(seed=1)
    task = env.unwrapped.task
    target = task.goal()[:3]
    d0 = float(np.linalg.norm(task.start - target))
    _, infos, _, term, _ = episode(env, lambda o: pd(o, target), seed=1)
    assert infos[0]["progress"] == 0.0 and term and infos[-1]["is_success"]
    for info in infos[1:]:
        assert info["progress"] == pytest.approx(1.0 - min(info["distance"] / d0, 1.0))
    assert infos[-1]["progress"] > 1.0 - 0.02 / d0
    env.close()
