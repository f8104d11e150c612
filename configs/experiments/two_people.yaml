# Two co-workers reaching into the workspace, one across the letter, one at the robot's side
# (configs/scenarios/two_people.yaml); both are shielded, the policies observe person 0.
letters: [S, M, C]
conditions: [C0, C1, C2, C3]
env:
  scenario: two_people
  scenario_pool: test
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 3
seed: 0
