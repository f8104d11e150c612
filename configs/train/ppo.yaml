# PPO on SafeShield/DrawLetter-v1 (safeshield train --algo ppo).
#
# The hyperparameters are in rl-baselines3-zoo's format (rl_zoo3 reads only the block of its
# --env and ignores the other sections); `safeshield train` uses the
# SafeShield/DrawLetterShielded-v0 block when the shield is on (here the same block, a YAML
# alias) and adds the env:, shield: and train: sections below.
# The env is env.env_id's (SafeShield/DrawLetter-v1; SafeShield/DrawLetterShielded-v1 when the
# shield is on). The hyperparameters stay under the SafeShield/DrawLetter-v0 key, the one block
# safeshield reads whatever the env id; rl_zoo3 reads the block of its --env, so hand it the file
# written by `python -m policies.jobs.rl.zoo_conf ppo OUT.yaml`, which copies the block under
# env.env_id and its shielded twin:
#   python -m rl_zoo3.train --algo ppo --env SafeShield/DrawLetter-v1 \
#       --gym-packages safeshield_env --conf-file OUT.yaml
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  n_envs: 2                       # the machine has 2 cores
  normalize: true                 # VecNormalize of observations and rewards
  n_steps: 1024                   # per env: 2048 steps per update, ~4 episodes of the letter M
  batch_size: 64
  n_epochs: 10
  gamma: 0.99                     # ~100 steps (1.7 s) horizon at 60 Hz
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
SafeShield/DrawLetterShielded-v0: *hyperparams

# gym.make kwargs (defaults: configs/env/default.yaml); env_id: the registered id to train on
# (SafeShield/DrawLetter-v1, SafeShield/Reach-v1; safeshield train --env-id overrides it)
env:
  env_id: SafeShield/DrawLetter-v1
  letter: M

# ShieldWrapper options (--shield / --no-shield override enabled)
shield:
  enabled: true
  config: default       # protects the whole body (both arms, torso, head); paper: the tracked arm
  intervention_penalty: 0.0       # > 0 teaches the agent to propose what the shield accepts
  store_executed_action: false    # off-policy only; PPO learns from the action it sampled

# safeshield train's own settings (rl_zoo3 ignores them)
train:
  seed: 0
  eval_freq: 20000                # env steps, all envs together
  eval_episodes: 3
  checkpoint_freq: 50000
  keep_checkpoints: 3
  num_threads: 1
  log_interval: 1                 # PPO: every update
