# Availability beside people: does the robot finish its work, how fast, and how far is that from
# what is possible? DrawLetter-M in v1 (the reference runs on time) and v2 (the reference waits
# for the robot) beside the three scenarios whose people come into the robot's way, test pool,
# the first evaluation episodes of the main suite (reset seeds 50000-50009).
# The ceiling is the oracle: not a policy, it knows the people's true future and finds the
# fastest schedule along the letter keeping a margin from every body part while it moves
# (policies/oracle.py); "oracle_ref" never goes faster than the reference.
# Cost: no learners; 11 min wall on this 2-core machine beside other work (2026-12-25, the run
# behind docs/results/benchmark_availability.md; HSMM-MPC C3 most of it).
description: >-
  Finishing the work beside people on DrawLetter-M (v1 and v2): the PD tracker and the timed
  tracker with and without the shield, the timed tracker with detours of up to 12 cm away from
  the nearest person, HSMM-MPC C3, and the ceiling (the oracle at 0 and 5 cm,
  at the robot's speed, and at 0 cm never faster than the reference), beside `reaching`,
  `placed` and `two_people`, test pool.
shield: default
seeds: [0]
eval:
  episodes: 10
  seed: 50000
  settings:
    - {scenario: reaching, pool: test}
    - {scenario: placed, pool: test}
    - {scenario: two_people, pool: test}
tasks:
  M: {env_id: SafeShield/DrawLetter-v1, env: {letter: M}}
  M_v2: {env_id: SafeShield/DrawLetter-v2, env: {letter: M}}
baselines:
  pd: {kind: pd, shield: [true, false]}
  timed: {kind: timed, shield: [true, false]}
  timed_detour: {kind: timed, detours: [0.04, 0.08, 0.12]}
  hsmm_c3: {kind: hsmm_mpc, replanning: shield}
  oracle: {kind: oracle, margin: 0.0}
  oracle_5cm: {kind: oracle, margin: 0.05}
  oracle_ref: {kind: oracle, margin: 0.0, speed_cap: reference}
