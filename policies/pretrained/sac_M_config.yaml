# policies/pretrained/sac_M.zip: safeshield train --algo sac --config sac_M_shield_blind --seed 0 --timesteps 100000 (a straight run; the policy does not observe the human, env.observe_human false, the shield does); the best evaluation (at 65,000 steps: 10 of 10 validation episodes, the best return of the 1.0s)
algo: sac
SafeShield/DrawLetter-v0:
  n_timesteps: 100000
  policy: MlpPolicy
  n_envs: 1
  normalize: dict(norm_obs=True, norm_reward=False)
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 128
  tau: 0.005
  gamma: 0.99
  learning_rate: 0.0003
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.001
  policy_kwargs: dict(net_arch=[128, 128])
env:
  letter: M
  reward:
    success_bonus: 1.0
  human_jitter:
    offset_xy: 0.05
    time_offset: 2.0
  observe_human: false
shield:
  enabled: true
  config: default
  model: null
  intervention_penalty: 0.0
  store_executed_action: true
train:
  seed: 0
  eval_freq: 5000
  eval_episodes: 10
  eval_seed: 1000000
  best_by: success
  checkpoint_freq: 10000
  keep_checkpoints: 2
  num_threads: 1
  vec_env: auto
  log_interval: 10
