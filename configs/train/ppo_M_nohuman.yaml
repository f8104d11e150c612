# PPO on SafeShield/DrawLetter-v0, letter M, no human, no shield (the
# reference run without them of ppo_M_shield.yaml):
#   safeshield train --algo ppo --config ppo_M_nohuman --seed S
# The hyperparameters of ppo.yaml; only the budget (n_timesteps), the env (no human), the shield
# (off) and the evaluation cadence (every 10 PPO updates) differ.
#
# The hyperparameters are in rl-baselines3-zoo's format, keyed by env id, so this file is also
# rl_zoo3's --conf-file (it reads only the block of its --env and ignores the other sections):
#   python -m rl_zoo3.train --algo ppo --env SafeShield/DrawLetter-v0 \
#       --gym-packages safeshield_env --conf-file configs/train/ppo.yaml
# `safeshield train` uses the SafeShield/DrawLetterShielded-v0 block when the shield is on (here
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
