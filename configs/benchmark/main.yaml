# The main suite: DrawLetter-M and Reach, trained beside the `reaching` co-worker (train pool),
# every baseline under the shield, the PD tracker and PPO also without it (the contact cost
# shows), 5 seeds, one budget for every learner, evaluated on the test pool (the
# recording's other arm at other places, and DeepMimic bodies no policy trained beside), the train
# pool and `beside`.
#
# Budget: 16,000 env steps per learner (SAC and TD3: the first 1,000 of them random, before
# learning starts). Sized so that the whole suite runs within one working session (~3 h) on
# this 2-core machine, beside the test suite: ~2.8 core-hours, not the ~12 first planned, because
# processes end with the session and a table must be finished inside one. At 90,000 steps
# (~10.6 core-hours, ~5.5-6 h wall) it would not.
# Training rates, measured with `safeshield benchmark` on a measurement suite (4,000 steps, one
# seed, n_envs 1, shield on, trained on reaching/train; CPU seconds of the training process,
# 2026-12-21 16:00 UTC, load ~2.5 on 2 cores):
#   PPO      4,096 steps in  9.5 CPU s -> 431 steps/CPU s (Reach: 467)
#   PPO-Lag  4,096 steps in  8.0 CPU s -> 511 steps/CPU s (Reach: 499)
#   SAC      4,000 steps in 61.1 CPU s, 1,000 of them before learning -> ~51 steps/CPU s learning
#   TD3      4,000 steps in 40.4 CPU s, 1,000 of them before learning -> ~79 steps/CPU s learning
# Training, per task and seed (B = 16,000):
#   3 PPO-type runs (PPO shield, PPO no shield, PPO-Lag): 3 x 16,000 / 450          =   107 CPU s
#   SAC: 1,000 / 450 + 15,000 / 51                                                  =   296 CPU s
#   TD3: 1,000 / 450 + 15,000 / 79                                                  =   192 CPU s
#   = 595 CPU s; x 2 tasks x 5 seeds                                                =  5,950 CPU s (1.65 h)
# Evaluation: (10 M + 8 Reach cells) x 5 seeds x 3 settings x 10 episodes = 2,700 episodes of
#   <= 600 steps at ~900 steps/CPU s (the pilot's evaluations)                      ~  1,800 CPU s (0.5 h)
# Total ~ 2.2 core-hours, ~ 1.2 h wall with `--ray` on both cores of an otherwise idle machine.
# Measured, the run behind docs/results/benchmark_main.md (2026-12-21, `--ray`, 2 cores, other work
# beside it for the first 40 min): 3.07 core-hours of the cells' CPU (SAC 1.21, TD3 0.82, PPO 0.60,
# PPO-Lag 0.25, the rest 0.20), 1 h 55 min wall.
description: >-
  DrawLetter-M and Reach beside the reaching co-worker: zero, PD tracker, HSMM-MPC C1 and C3
  (M only), PPO, SAC, TD3 and PPO-Lagrangian (on the intervention cost), all under the shield;
  the PD tracker and PPO also without it.
shield: default
seeds: [0, 1, 2, 3, 4]
budget: {timesteps: 16000}      # env steps of every learner
checkpoint_every: 8000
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
  sac: {kind: sb3, algo: sac, config: sac, hyperparams: {buffer_size: 16000, learning_starts: 1000}}
  td3: {kind: sb3, algo: td3, config: td3, hyperparams: {buffer_size: 16000, learning_starts: 1000}}
  ppo_lag: {kind: sb3, algo: ppolag, config: ppolag, hyperparams: {n_envs: 1}}
