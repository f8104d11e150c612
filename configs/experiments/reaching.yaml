# A co-worker reaching into the robot's workspace at random times (configs/scenarios/reaching.yaml):
# every seed index draws its own person (a body of the pool, placement jitter, reach times,
# targets and speeds) with the reset seed `seed + i`. Shipped bodies only.
letters: [S, M, C]
conditions: [C0, C1, C2, C3, C3nc, CE]   # C3nc: C3 given the true future (non-causal reference); CE: the ceiling
env:
  scenario: reaching
  scenario_pool: test          # the held-out arm, placements and bodies (docs: Scenarios)
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 10                   # seed index i draws its own people (reset seed `seed + i`)
seed: 0
