# The embedded default scenario (`make demo`): a person working *beside* the letter.
#   C0: no human, no shield; C1: shield, nominal HSMM-MPC; C2: shield + the paper's via-point
#   replanning (around the expected occupancy); C3: shield + ours (via-points and speed scaling
#   outside the region the shield would reject: policies/replanning.py).
letters: [S, M, C]
conditions: [C0, C1, C2, C3, CE]   # CE: the ceiling (policies.oracle), computed, not a policy
# CMU subject 62 trial 07 (construction work), shipped in the package (licence:
# safeshield_env/human/data/LICENSE-CMU.md). Its left arm works slowly in front of the body
# (wrist 0.11 m/s mean, 0.94 m/s max in the working window, 15 m/s^2 max looped: inside the
# default preset's model). The person faces the robot across the letter, on the letter's +y
# side, and plays the clip in place from its working window (t = 1.77 s), looped.
human_motion: "embedded:cmu_62_07"
env: {}              # the placement is configs/env/default.yaml's
# The whole body, every robot link, acceleration + combined models (configs/shield/default.yaml).
shield: default
policy: {}            # overrides of configs/policy/hsmm_<L>.yaml
time_limit: 12.0      # s; a reproduction not finished by then counts as not completed
rest_speed: 0.01      # m/s: "observed velocity is zero" for the termination
seeds: 1
seed: 0
jitter:
  offset_xy: 0.05     # m, for seeds > 0
  time_offset: 2.0    # s added to the working window's start, for seeds > 0
