# PPO on SafeShield/DrawLetter-v1, letter M, no human, no shield (the
# reference run without them of ppo_M_shield.yaml, which stays on v0 to reproduce the shipped
# pretrained:ppo_M; this one trains on ppo.yaml's env.env_id, v1):
#   safeshield train --algo ppo --config ppo_M_nohuman --seed S
# The hyperparameters of ppo.yaml; only the budget (n_timesteps), the env (no human), the shield
# (off) and the evaluation cadence (every 10 PPO updates) differ.
#
# The hyperparameters are in rl-baselines3-zoo's format under the v0 key (see ppo.yaml for
# rl_zoo3 on v1: policies.jobs.rl.zoo_conf). `safeshield train` uses the SafeShield/DrawLetterShielded-v0 block when the shield is on (here
# the same block, a YAML alias) and adds the env:, shield: and train: sections below.
base: ppo
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 81920              # 40 PPO updates of 2048 steps
SafeShield/DrawLetterShielded-v0: *hyperparams
env:
  human_motion: null              # no human: the task alone
shield:
  enabled: false
train:
  eval_freq: 20480                # env steps, all envs together: every 10 PPO updates
  eval_episodes: 2
