"""PPO-Lagrangian (policies/learners/ppo_lagrangian.py): the dual update, the cost advantages, and
the constraint acting on a toy env where the reward pays for what the cost forbids."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

from policies.learners.ppo_lagrangian import PPOLagrangian, dual_ascent, gae

EPISODE = 20


class PushEnv(gym.Env):
    """Reward ``a``; cost 1.0 whenever ``a > 0``: unconstrained, the agent pushes on every step
    (episode cost 20); under a budget of 2 it has to hold back."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        a = float(np.clip(action[0], -1, 1))
        self.t += 1
        info = {"cost_intervention": float(a > 0)}
        return np.zeros(1, np.float32), a, False, self.t >= EPISODE, info


def test_dual_ascent_raises_lambda_above_the_budget_and_projects_to_zero():
    assert dual_ascent(0.0, 10.0, 2.0, 0.1) == pytest.approx(0.8)
    assert dual_ascent(0.8, 0.0, 2.0, 0.1) == pytest.approx(0.6)
    assert dual_ascent(0.1, 0.0, 2.0, 0.1) == 0.0


def test_gae_matches_discounted_costs_with_a_zero_critic():
    costs = np.array([[1.0], [0.0], [1.0]], np.float32)
    starts = np.zeros_like(costs)
    adv, ret = gae(np.zeros_like(costs), costs, starts, np.zeros(1), np.ones(1), 0.5, 1.0)
    # last step ends the episode: returns 1 + 0.5 * 0 + 0.25 * 1, 0 + 0.5 * 1, 1
    np.testing.assert_allclose(ret[:, 0], [1.25, 0.5, 1.0])
    np.testing.assert_allclose(adv, ret)


def _episode_cost(model) -> float:
    env = PushEnv()
    costs = []
    for s in range(5):
        obs, _ = env.reset(seed=s)
        c, done = 0.0, False
        while not done:
            a, _ = model.predict(obs, deterministic=False)
            obs, _, term, trunc, info = env.step(a)
            c += info["cost_intervention"]
            done = term or trunc
        costs.append(c)
    return float(np.mean(costs))


@pytest.mark.slow  # trains PPO and PPO-Lagrangian (~20 s): left out of `make test-fast`
def test_lambda_rises_and_the_cost_falls_below_plain_ppo():
    kw = dict(n_steps=200, batch_size=100, n_epochs=4, learning_rate=3e-3, seed=0, device="cpu")
    lag = PPOLagrangian("MlpPolicy", PushEnv(), cost_limit=2.0, lagrangian_lr=0.2, **kw)
    lag.learn(200)  # one rollout: the initial policy pushes on about half the steps
    assert np.mean(lag.episode_costs) > 2.0
    assert lag.lagrange_multiplier > 0.0
    lag.learn(3000, reset_num_timesteps=False)
    plain = PPO("MlpPolicy", PushEnv(), **kw).learn(3200)
    c_plain, c_lag = _episode_cost(plain), _episode_cost(lag)
    assert c_plain > 15.0  # unconstrained: pushes on nearly every step
    assert c_lag < 0.5 * c_plain


def test_save_and_load_keep_the_cost_critic_and_lambda(tmp_path):
    m = PPOLagrangian("MlpPolicy", PushEnv(), n_steps=64, batch_size=32, n_epochs=1, seed=0)
    m.learn(128)
    m.lagrange_multiplier = 0.7
    m.save(tmp_path / "m.zip")
    back = PPOLagrangian.load(tmp_path / "m.zip", env=PushEnv())
    assert back.lagrange_multiplier == 0.7
    for a, b in zip(m.policy.cost_net.parameters(), back.policy.cost_net.parameters(), strict=True):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())
