# TD3 on SafeShield/DrawLetter-v0, letter M, no human, no shield (issue 12 item 1):
#   safeshield train --algo td3 --config td3_M_nohuman --seed S
# td3.yaml's algorithm settings with sac_M_nohuman.yaml's changes for this machine and task: a
# smaller net and batch, 1,000 warm-up steps, the success bonus.
#
# Hyperparameters in rl-baselines3-zoo's format, keyed by env id: this file is also rl_zoo3's
# --conf-file (see configs/train/ppo.yaml); the env:, shield:, train: sections are safeshield's.
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 50000
  policy: MlpPolicy
  n_envs: 1
  normalize: "dict(norm_obs=True, norm_reward=False)"
  buffer_size: 100000             # the whole run: nothing is forgotten
  learning_starts: 1000
  batch_size: 128
  tau: 0.005
  gamma: 0.99
  learning_rate: !!float 1e-3
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal              # exploration noise (rl_zoo3's keys)
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[128, 128])"
SafeShield/DrawLetterShielded-v0: *hyperparams

# gym.make kwargs of SafeShield/DrawLetter-v0 (defaults: configs/env/default.yaml)
env:
  letter: M
  human_motion: null              # no human: the task alone
  reward: {success_bonus: 1.0}

shield:
  enabled: false
  config: default       # protects the whole body (both arms, torso, head); paper: the tracked arm
  intervention_penalty: 0.0
  store_executed_action: false    # true: the replay buffer holds the shield's executed action

train:
  seed: 0
  eval_freq: 5000
  eval_episodes: 2
  checkpoint_freq: 25000
  keep_checkpoints: 1             # replay buffers are large
  num_threads: 1
  log_interval: 10                # episodes
