# TD3 on SafeShield/DrawLetter-v1, letter M, no human, no shield (the
# reference run without them of td3_M_shield.yaml):
#   safeshield train --algo td3 --config td3_M_nohuman --seed S
# td3.yaml's algorithm settings with sac_M_nohuman.yaml's changes for this machine and task: a
# smaller net and batch, 1,000 warm-up steps, the success bonus.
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
  human_motion: null              # no human: the task alone
  reward: {success_bonus: 1.0}
shield:
  enabled: false
train:
  eval_freq: 5000
  eval_episodes: 2
  keep_checkpoints: 1             # replay buffers are large
