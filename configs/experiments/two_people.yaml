# Two co-workers reaching into the workspace, one across the letter, one at the robot's side
# (configs/scenarios/two_people.yaml); both are shielded, the policies observe person 0.
letters: [S, M, C]
conditions: [C0, C1, C2, C3, C3nc, CE]   # C3nc: C3 given the true future (non-causal reference); CE: the ceiling
env:
  scenario: two_people
  scenario_pool: test
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 10                   # seed index i draws its own people (reset seed `seed + i`)
seed: 0
