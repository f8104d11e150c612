# Stress scenario: the DeepMimic punch played in place, in a loop, at the robot (0.05-0.45 m
# from the robot most of the episode; the first version's default human).
# Not a co-worker: it shows what the shield does when the human keeps coming at the robot.
letters: [S, M, C]
conditions: [C0, C1, C2, C3]
human_motion: "deepmimic:punch"
env:
  human_placement:
    # The punching (right) arm passes just above the letter's plane; at speed 0.9 because at
    # 1.0, played in place, its wrist peaks at 216 m/s^2 (> 189, Table I); at 0.9 175 m/s^2.
    offset: [1.3, 0.35, -0.45]
    yaw_deg: 180.0
    arm: right
    time_offset: 0.0
    speed: 0.9
    loop: true
    root_motion: false
shield: fast_human   # the punch exceeds default.yaml's 2 m/s; this preset has no speed bound
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 1
seed: 0
jitter:
  offset_xy: 0.1
  time_offset: 1.0
