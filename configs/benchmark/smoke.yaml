# The smoke suite: every stage of `safeshield benchmark` (training, resume, evaluation on train and
# test pools and on `beside`, aggregation, plots) in a few minutes on one core. Its numbers say
# nothing about the methods: 2 seeds, 2 episodes, 2,048 training steps per learner.
description: >-
  Smoke test of the benchmark pipeline on DrawLetter-M beside the reaching co-worker: zero, PD
  tracker, PPO and PPO-Lagrangian under the shield, the PD tracker also without it.
shield: default
seeds: [0, 1]
budget: {timesteps: 2048}       # env steps of every learner
checkpoint_every: 1024
train: {scenario: reaching, pool: train}
eval:
  episodes: 2
  seed: 50000
  settings:
    - {scenario: reaching, pool: test}
    - {scenario: reaching, pool: train}
    - {scenario: beside, pool: test}
tasks:
  M: {env_id: SafeShield/DrawLetter-v1, env: {letter: M}}
baselines:
  zero: {kind: zero}
  pd: {kind: pd, shield: [true, false]}
  ppo:
    kind: sb3
    algo: ppo
    config: ppo
    hyperparams: {n_envs: 1, n_steps: 512, batch_size: 64, n_epochs: 2}
  ppo_lag:
    kind: sb3
    algo: ppolag
    config: ppolag
    hyperparams: {n_envs: 1, n_steps: 512, batch_size: 64, n_epochs: 2}
