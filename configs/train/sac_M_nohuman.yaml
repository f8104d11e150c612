# SAC on SafeShield/DrawLetter-v1, letter M, no human, no shield (the
# reference run without them of sac_M_shield.yaml, which stays on v0 for pretrained:sac_M):
#   safeshield train --algo sac --config sac_M_nohuman --seed S
# Differs from sac.yaml where the measurements on this 2-core machine asked for it: a smaller
# net and batch (steps per second), few uniform-random warm-up steps (they fling the arm to the
# workspace bounds), a small initial entropy coefficient (the dt-scaled tracking reward is
# ~1e-3 per step: SAC's default alpha 1.0 would drown it for ~10k steps) and a success bonus
# (the task is the same; see configs/env RewardConfig.success_bonus).
#
# Hyperparameters in rl-baselines3-zoo's format, keyed by env id: this file is also rl_zoo3's
# --conf-file (see configs/train/ppo.yaml); the env:, shield:, train: sections are safeshield's.
base: sac
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 50000
  buffer_size: 100000             # the whole run: nothing is forgotten
  learning_starts: 1000
  batch_size: 128
  ent_coef: auto_0.001
  policy_kwargs: "dict(net_arch=[128, 128])"
SafeShield/DrawLetterShielded-v0: *hyperparams
env:
  human_motion: null              # no human: the task alone
  reward: {success_bonus: 1.0}
shield:
  enabled: false
train:
  eval_freq: 5000
  eval_episodes: 2
  keep_checkpoints: 1             # replay buffers are large
