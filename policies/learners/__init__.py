"""What the RL learners are built from (agent parts, no jobs):

- ``policies.learners.ppo_lagrangian``: PPO-Lagrangian, PPO constrained on an episode cost;
- ``policies.learners.buffers``: the replay buffer that stores the shield's executed action;
- ``policies.learners.envs``: the training env wrappers (per-episode figures, Monitor).

They need the ``rl`` extra (torch, stable-baselines3); this package imports nothing itself.
Training and evaluating them are jobs: ``policies.jobs.rl``.
"""
