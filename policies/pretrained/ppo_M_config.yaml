# policies/pretrained/ppo_M.zip: safeshield train --algo ppo --config ppo_M_shield --seed 0 (102,400 steps, evaluating on 5 episodes, best by return), then --resume --timesteps 184320 and 245760; then --resume --timesteps 307200 with this train section (10 episodes, best by success); the best evaluation (at 266,240 steps: 10 of 10 validation episodes)
algo: ppo
SafeShield/DrawLetter-v0:
  n_timesteps: 307200
  policy: MlpPolicy
  n_envs: 2
  normalize: true
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 0.0003
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)
env:
  letter: M
  reward:
    success_bonus: 1.0
  human_jitter:
    offset_xy: 0.05
    time_offset: 2.0
shield:
  enabled: true
  config: default
  model: null
  intervention_penalty: 0.0
  store_executed_action: false
train:
  seed: 0
  eval_freq: 10240
  eval_episodes: 10
  eval_seed: 1000000
  best_by: return
  checkpoint_freq: 50000
  keep_checkpoints: 3
  num_threads: 1
  vec_env: dummy
  log_interval: 1
