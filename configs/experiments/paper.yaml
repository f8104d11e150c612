# The paper's experiment (Table II, Table III, Fig. 5): letters x conditions.
#   C0: no human, no shield; C1: shield, nominal HSMM-MPC; C2: shield + the paper's via-point
#   replanning; C3: shield + ours (policies/replanning.py).
letters: [S, M, C]
conditions: [C0, C1, C2, C3]
# The default scenario's co-worker (configs/env/default.yaml, placement included) under the
# paper's own shield: the tracked arm only, Table I accelerations, every robot link.
human_motion: "embedded:cmu_62_07"
env: {}
# The paper's model: the tracked arm (forearm + upper arm), Table I accelerations.
shield: paper
policy: {}            # overrides of configs/policy/hsmm_<L>.yaml
time_limit: 12.0      # s; a reproduction not finished by then counts as not completed
rest_speed: 0.01      # m/s: "observed velocity is zero" for the termination
seeds: 1
seed: 0
jitter:
  offset_xy: 0.1      # m, for seeds > 0
  time_offset: 1.0    # s, for seeds > 0
