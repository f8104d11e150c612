# Stress scenario: the DeepMimic punch played in place, in a loop, at the robot (the env's
# default human, configs/env/default.yaml: 0.05-0.45 m from the robot most of the episode).
# Not a co-worker: it shows what the shield does when the human keeps coming at the robot.
letters: [S, M, C]
conditions: [C0, C1, C2, C3]
human_motion: "deepmimic:punch"
env: {}
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 1
seed: 0
jitter:
  offset_xy: 0.1
  time_offset: 1.0
