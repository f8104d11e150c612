# The main suite: DrawLetter-M and Reach, trained beside the `reaching` co-worker (train pool),
# every baseline under the shield, the PD tracker and PPO also without it (the contact cost
# shows), 5 seeds, one budget for every learner, evaluated on the test pool (people and
# placements never seen in training), the train pool and `beside`.
#
# Budget: 50,000 env steps per learner, sized to about 12 core-hours on this 2-core machine.
# Measured (safeshield benchmark on a 4,000-step measurement suite, one seed, n_envs 1, shield on,
# reaching/train, CPU seconds of the training process: the machine was shared, wall time was
# about twice the CPU time):
#   PPO        4,096 steps in 22 CPU s  -> 188 steps/CPU s (Reach: 241)
#   PPO-Lag    4,096 steps in 19 CPU s  -> 216 steps/CPU s
#   SAC        4,000 steps in 88 CPU s  (1,000 before learning starts) -> ~36 steps/CPU s learning
#   TD3        4,000 steps in 49 CPU s  -> ~68 steps/CPU s learning
#   evaluation ~200 steps/CPU s (PD, learners; HSMM-MPC slower)
# Training, per task and seed (B = 50,000; learning_starts 5,000 at ~200 steps/CPU s):
#   3 PPO-type runs (PPO shield, PPO no shield, PPO-Lag): 3 x 50,000 / 190     =   790 CPU s
#   SAC: 5,000 / 200 + 45,000 / 36                                              = 1,275 CPU s
#   TD3: 5,000 / 200 + 45,000 / 68                                              =   687 CPU s
#   = 2,752 CPU s; x 2 tasks x 5 seeds                                          = 27,520 CPU s (7.6 h)
# Evaluation: (10 M + 8 Reach baseline settings) x 5 seeds x 3 settings x 10 episodes = 2,700
#   episodes of <= 600 steps, ~500 on average, at ~200 steps/CPU s                 ~ 6,750 CPU s (1.9 h)
# Total ~ 9.5 core-hours (+ HSMM fits and slack: ~ 10-11 of the 12), i.e. ~ 5-6 h wall with
# `--ray` on both cores of an otherwise idle machine.
description: >-
  DrawLetter-M and Reach beside the reaching co-worker: zero, PD tracker, HSMM-MPC C1 and C3
  (M only), PPO, SAC, TD3 and PPO-Lagrangian (on the intervention cost), all under the shield;
  the PD tracker and PPO also without it.
shield: default
seeds: [0, 1, 2, 3, 4]
budget: {timesteps: 50000}      # env steps of every learner
checkpoint_every: 10000
train: {scenario: reaching, pool: train}
eval:
  episodes: 10
  seed: 50000
  settings:
    - {scenario: reaching, pool: test}
    - {scenario: reaching, pool: train}
    - {scenario: beside, pool: test}
tasks:
  M: {env_id: SafeShield/DrawLetter-v1, env: {letter: M}}
  reach: {env_id: SafeShield/Reach-v1}
baselines:
  zero: {kind: zero}
  pd: {kind: pd, shield: [true, false]}
  hsmm_c1: {kind: hsmm_mpc, replanning: none}
  hsmm_c3: {kind: hsmm_mpc, replanning: shield}
  ppo: {kind: sb3, algo: ppo, config: ppo, shield: [true, false], hyperparams: {n_envs: 1}}
  sac: {kind: sb3, algo: sac, config: sac, hyperparams: {buffer_size: 50000}}
  td3: {kind: sb3, algo: td3, config: td3, hyperparams: {buffer_size: 50000}}
  ppo_lag: {kind: sb3, algo: ppolag, config: ppolag, hyperparams: {n_envs: 1}}
