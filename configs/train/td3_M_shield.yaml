# TD3 on SafeShield/DrawLetterShielded-v1, letter M, the default scenario (the co-worker, jittered
# at every reset) under the default shield:
#   safeshield train --algo td3 --config td3_M_shield --seed S
# td3_M_nohuman.yaml's hyperparameters; the env, shield and evaluation of sac_M_shield.yaml
# (jittered human, the executed action in the replay buffer, 5 evaluation episodes).
#
# Hyperparameters in rl-baselines3-zoo's format, keyed by env id: this file is also rl_zoo3's
# --conf-file (see configs/train/ppo.yaml); the env:, shield:, train: sections are safeshield's.
base: td3
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 50000
  buffer_size: 100000             # the whole run: nothing is forgotten
  learning_starts: 1000
  batch_size: 128
  policy_kwargs: "dict(net_arch=[128, 128])"
SafeShield/DrawLetterShielded-v0: *hyperparams
env:
  reward: {success_bonus: 1.0}
  human_jitter:                   # a new placement at every reset (training and evaluation),
    offset_xy: 0.05               # m, as the experiments' seeds (configs/experiments/default.yaml)
    time_offset: 2.0              # s later in the clip at most
shield:
  # false: learn from the proposed action (the shield is part of the dynamics);
  # true: store the action the shield executed in the replay buffer (as sac_M_shield.yaml: learning
  # from the proposed action stalled SAC here, see its shield: section).
  store_executed_action: true
train:
  eval_freq: 5000
  eval_episodes: 5                # a different human placement each
  keep_checkpoints: 1             # replay buffers are large
