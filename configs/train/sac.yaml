# SAC on SafeShield/DrawLetter-v1 (safeshield train --algo sac; env.env_id below).
#
# Hyperparameters in rl-baselines3-zoo's format, keyed by env id: this file is also rl_zoo3's
# --conf-file through policies.jobs.rl.zoo_conf (see configs/train/ppo.yaml); the env:, shield:,
# train: sections are safeshield's.
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  n_envs: 1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  buffer_size: 200000             # ~60 MB in every checkpoint
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  learning_rate: !!float 3e-4
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[256, 256])"
SafeShield/DrawLetterShielded-v0: *hyperparams

env:
  env_id: SafeShield/DrawLetter-v1
  letter: M

shield:
  enabled: true
  config: default       # protects the whole body (both arms, torso, head); paper: the tracked arm
  intervention_penalty: 0.0
  # false: learn from the proposed action (the shield is part of the dynamics);
  # true: store the action the shield executed in the replay buffer
  store_executed_action: false

train:
  seed: 0
  eval_freq: 10000
  eval_episodes: 3
  checkpoint_freq: 25000
  keep_checkpoints: 2             # replay buffers are large
  num_threads: 1
  log_interval: 10                # episodes
