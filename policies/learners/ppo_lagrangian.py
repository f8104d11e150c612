"""PPO-Lagrangian on stable-baselines3: PPO on the reward, constrained on an episode cost.

Why it is written here: OmniSafe (0.5.0, the latest) needs safety-gymnasium, which pins
``gymnasium==0.28.1``; this project runs Gymnasium 1.x. The method is small (Ray et al. 2019,
"Benchmarking Safe Exploration"; OmniSafe's ``PPOLag``):

- a cost critic ``V_c(s)`` (its own MLP, fitted to the discounted cost-to-go by regression after
  every rollout) gives cost advantages ``A_c`` by GAE, as the reward critic gives ``A_r``;
- the policy is updated by PPO's clipped objective on ``(A_r - lambda A_c) / (1 + lambda)``, each
  advantage first divided by its standard deviation over the rollout (the reward is normalised
  by VecNormalize, the cost is a raw count: without this the scale of ``lambda`` would depend on
  both);
- ``lambda >= 0`` follows dual ascent on the mean cost of the episodes that ended in the rollout
  (``dual_ascent``): it grows while the cost is above ``cost_limit`` and shrinks to 0 below it.

The cost is read from the step's ``info`` (``cost_key``; ``cost_intervention``: 1.0 on a step the
shield substituted; ``cost``: a contact while moving). The class is SB3's ``PPO`` otherwise
(the same rollout collection, buffers, saving and ``predict``), so ``safeshield train --algo
ppolag`` and ``policies.jobs.rl.hyperparams`` treat it as one more algorithm.
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import obs_as_tensor
from torch import nn


def dual_ascent(lam: float, episode_cost: float, cost_limit: float, lr: float) -> float:
    """One projected gradient step of the Lagrange multiplier: ``max(0, lam + lr (J_c - d))``."""
    return max(0.0, float(lam) + float(lr) * (float(episode_cost) - float(cost_limit)))


def gae(
    values: np.ndarray,
    costs: np.ndarray,
    episode_starts: np.ndarray,
    last_values: np.ndarray,
    last_dones: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and returns of a ``(n_steps, n_envs)`` rollout (SB3's
    ``RolloutBuffer.compute_returns_and_advantage``, for the cost)."""
    n = len(costs)
    adv = np.zeros_like(costs)
    last = np.zeros(costs.shape[1:], dtype=costs.dtype)
    for t in reversed(range(n)):
        if t == n - 1:
            non_terminal, next_v = 1.0 - last_dones, last_values
        else:
            non_terminal, next_v = 1.0 - episode_starts[t + 1], values[t + 1]
        delta = costs[t] + gamma * next_v * non_terminal - values[t]
        last = delta + gamma * gae_lambda * non_terminal * last
        adv[t] = last
    return adv, adv + values


class _CostRecorder(BaseCallback):
    """Reads each step's cost from ``infos`` (called by ``collect_rollouts`` once per step,
    before the step enters the buffer) and keeps the running episode costs."""

    def __init__(self, algo: PPOLagrangian, inner: BaseCallback):
        super().__init__()
        self.algo, self.inner = algo, inner

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        c = np.array([float(i.get(self.algo.cost_key, 0.0)) for i in infos], dtype=np.float32)
        self.algo._step_costs.append(c)
        self.algo._running_cost += c
        for k, d in enumerate(dones):
            if d:
                self.algo.episode_costs.append(float(self.algo._running_cost[k]))
                self.algo._rollout_episode_costs.append(float(self.algo._running_cost[k]))
                self.algo._running_cost[k] = 0.0
        return True

    # the wrapped callback keeps seeing every event of the rollout
    def on_step(self) -> bool:
        self.n_calls += 1
        self._on_step()
        self.inner.update_locals(self.locals)
        return self.inner.on_step()

    def on_rollout_start(self) -> None:
        self.inner.on_rollout_start()

    def on_rollout_end(self) -> None:
        self.inner.on_rollout_end()

    def update_locals(self, locals_: dict[str, Any]) -> None:
        self.locals = locals_


class PPOLagrangian(PPO):
    """PPO with a Lagrangian constraint on the expected episode cost (see the module docstring).

    Parameters
    ----------
    policy, env, **kwargs
        As ``stable_baselines3.PPO``.
    cost_limit : float
        Budget ``d`` of the episode cost (e.g. interventions per episode).
    lagrangian_lr : float
        Step of the dual ascent on ``lambda`` per rollout (per unit of cost above the budget).
    lagrangian_init : float
        ``lambda`` at the start.
    cost_key : str
        ``info`` key of the per-step cost.
    cost_vf_lr : float
        Adam step of the cost critic.
    cost_vf_epochs : int
        Passes of the cost critic's regression over each rollout.
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        cost_limit: float = 0.0,
        lagrangian_lr: float = 0.05,
        lagrangian_init: float = 0.0,
        cost_key: str = "cost_intervention",
        cost_vf_lr: float = 1e-3,
        cost_vf_epochs: int = 10,
        **kwargs: Any,
    ):
        self.cost_limit = float(cost_limit)
        self.lagrangian_lr = float(lagrangian_lr)
        self.lagrange_multiplier = float(lagrangian_init)
        self.cost_key = str(cost_key)
        self.cost_vf_lr = float(cost_vf_lr)
        self.cost_vf_epochs = int(cost_vf_epochs)
        #: Costs of the last 100 finished training episodes.
        self.episode_costs: deque[float] = deque(maxlen=100)
        super().__init__(policy, env, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        dim = int(np.prod(self.observation_space.shape))
        # part of the policy, so that save/load carry it with the actor and the reward critic
        self.policy.cost_net = nn.Sequential(
            nn.Flatten(),
            nn.Linear(dim, 64),
            nn.Tanh(),
            nn.Linear(64, 64),
            nn.Tanh(),
            nn.Linear(64, 1),
        ).to(self.device)
        self.cost_optimizer = torch.optim.Adam(self.policy.cost_net.parameters(), self.cost_vf_lr)
        self._step_costs: list[np.ndarray] = []
        self._rollout_episode_costs: list[float] = []
        self._running_cost = np.zeros(self.n_envs, dtype=np.float32)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "cost_optimizer", "_step_costs"]

    def _cost_values(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            x = obs_as_tensor(obs.reshape(-1, *self.observation_space.shape), self.device)
            return self.policy.cost_net(x.float()).cpu().numpy().reshape(obs.shape[:-1])

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps) -> bool:
        self._step_costs = []
        self._rollout_episode_costs = []
        ok = super().collect_rollouts(
            env, _CostRecorder(self, callback), rollout_buffer, n_rollout_steps
        )
        if ok:
            self._cost_advantages(rollout_buffer)
        return ok

    def _cost_advantages(self, buf) -> None:
        costs = np.stack(self._step_costs).astype(np.float32)  # (n_steps, n_envs)
        obs = buf.observations
        values = self._cost_values(obs)
        last = self._cost_values(np.asarray(self._last_obs)[None])[0]
        adv_c, ret_c = gae(
            values,
            costs,
            buf.episode_starts,
            last,
            np.asarray(self._last_episode_starts, dtype=np.float32),
            self.gamma,
            self.gae_lambda,
        )
        self._fit_cost_critic(obs, ret_c)
        if self._rollout_episode_costs:
            self.lagrange_multiplier = dual_ascent(
                self.lagrange_multiplier,
                float(np.mean(self._rollout_episode_costs)),
                self.cost_limit,
                self.lagrangian_lr,
            )
        lam = self.lagrange_multiplier
        a_r = buf.advantages / (buf.advantages.std() + 1e-8)
        a_c = adv_c / (adv_c.std() + 1e-8)
        buf.advantages = ((a_r - lam * a_c) / (1.0 + lam)).astype(np.float32)
        self.logger.record("lagrangian/lambda", lam)
        self.logger.record("lagrangian/rollout_cost", float(costs.sum(0).mean()))
        if self._rollout_episode_costs:
            self.logger.record(
                "lagrangian/episode_cost", float(np.mean(self._rollout_episode_costs))
            )

    def _fit_cost_critic(self, obs: np.ndarray, returns: np.ndarray) -> None:
        x = obs_as_tensor(obs.reshape(-1, *self.observation_space.shape), self.device).float()
        y = torch.as_tensor(returns.reshape(-1), device=self.device).float()
        n = len(y)
        gen = torch.Generator().manual_seed(int(self.num_timesteps))
        for _ in range(self.cost_vf_epochs):
            for idx in torch.randperm(n, generator=gen).split(self.batch_size):
                loss = nn.functional.mse_loss(self.policy.cost_net(x[idx]).squeeze(-1), y[idx])
                self.cost_optimizer.zero_grad()
                loss.backward()
                self.cost_optimizer.step()


# policies.jobs.rl.hyperparams checks config keys against the signature: show PPO's arguments too.
_own = [
    p
    for n, p in inspect.signature(PPOLagrangian.__init__).parameters.items()
    if p.kind is not p.VAR_KEYWORD
]
_ppo = [
    p
    for n, p in inspect.signature(PPO.__init__).parameters.items()
    if n not in {q.name for q in _own}
]
PPOLagrangian.__init__.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
    [*_own[:3], *[p for p in _ppo if p.kind is p.POSITIONAL_OR_KEYWORD], *_own[3:]]
)

__all__ = ["PPOLagrangian", "dual_ascent", "gae"]
