# Recorded co-workers placed with the working wrist in the workspace
# (configs/scenarios/placed.yaml): the embedded CMU clip and DeepMimic clips, 0.18 m in front
# of the letter plane (configs/experiments/coworker_*.yaml place the shared recordings the same
# way). Every seed index draws its own body and placement jitter (reset seed `seed + i`).
letters: [S, M, C]
conditions: [C0, C1, C2, C3, C3nc, CE]   # C3nc: C3 given the true future (non-causal reference); CE: the ceiling
env:
  scenario: placed
  scenario_pool: test
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 10                   # seed index i draws its own people (reset seed `seed + i`)
seed: 0
