# policies/pretrained/ppo_lag_M_v1.zip: safeshield benchmark --suite main, run M__ppo_lag__shield__s3 (seed 3, 16,384 env steps, final policy), commit 07e8c792aedd9f4979f7532be4edeff0b2556494.
# Chosen on reaching/train (the training pool's people, reset seeds disjoint from training): the learner with the best success IQM, then fewest interventions/ep, then return; of its runs, the best the same way. No test-pool figure entered the choice.
# reaching/test: success 0.00, interventions/ep 309.8, stops/ep 4.7, contacts while moving/ep 0.0, return -342.5 (10 episodes)
# reaching/train: success 0.00, interventions/ep 200.5, stops/ep 6.8, contacts while moving/ep 0.0, return -345.6 (10 episodes)
# beside/test: success 0.00, interventions/ep 59.0, stops/ep 11.0, contacts while moving/ep 0.0, return -174.1 (10 episodes)
algo: ppolag
SafeShield/DrawLetter-v0:
  n_timesteps: 16000
  policy: MlpPolicy
  n_envs: 1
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
  cost_limit: 5.0
  lagrangian_lr: 0.05
  lagrangian_init: 0.0
  cost_key: cost_intervention
  cost_vf_lr: 0.001
  cost_vf_epochs: 10
env:
  letter: M
  env_id: SafeShield/DrawLetter-v1
  scenario: reaching
  scenario_pool: train
shield:
  enabled: true
  config: default
  model: null
  intervention_penalty: 0.0
  store_executed_action: false
train:
  seed: 3
  eval_freq: 0
  eval_episodes: 3
  eval_seed: 1000000
  best_by: return
  checkpoint_freq: 8000
  keep_checkpoints: 3
  num_threads: 1
  vec_env: auto
  log_interval: 1
