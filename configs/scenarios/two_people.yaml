# Two co-workers at the table shared with the robot: person 0 is the reaching co-worker of
# reaching.yaml (facing the robot across the letter; the observation's human slots are theirs),
# person 1 works at the robot's side (+y, facing -y: the robots' elbows swing to -y) and reaches into the near half of the
# workspace with the same reach statistics (reach_from). Both are measured by the sensor and
# protected by the shield (their keypoints are p1/shoulder, p1/elbow, ... in the measurement);
# a policy reading the v0 observation sees person 0 only. Placements:
# benchmarks/scenario_placements.py (person 1's tracked shoulder at (0.60, 0.70) m; the walk
# clip is not used at the side: its swinging arms reach into the robot's links).
description: two co-workers reaching into the robot's workspace, one across the letter, one at its side
people:
  - reach_from: reaching
    jitter: {offset_xy: 0.04, time_offset: 5.0}
    pools:
      train:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [1.1, 0.201, -0.45], yaw_deg: 180.0, arm: left, time_offset: 0.0, loop: true, root_motion: false}
        - motion: "deepmimic:walk"
          placement: {offset: [1.006, -0.08, -0.45], yaw_deg: 180.0, arm: right, speed: 0.5, loop: true, root_motion: false}
      test:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [1.072, -0.022, -0.45], yaw_deg: 180.0, arm: right, time_offset: 0.0, loop: true, root_motion: false}
        - motion: "deepmimic:dance_b"
          placement: {offset: [1.085, -0.077, -0.45], yaw_deg: 180.0, arm: right, speed: 0.5, loop: true, root_motion: false}
  - reach_from: reaching
    reach:
      # the near (+y) half of the workspace; from the side the hand often stops short of the
      # target (the shoulder stays on the body), at the letter's +y edge
      targets_low: [0.50, -0.04, 0.34]
      targets_high: [0.60, 0.14, 0.58]
    jitter: {offset_xy: 0.03, time_offset: 5.0}
    pools:
      train:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [0.722, 0.802, -0.45], yaw_deg: 270.0, arm: right, time_offset: 0.0, loop: true, root_motion: false}
      test:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [0.499, 0.83, -0.45], yaw_deg: 270.0, arm: left, time_offset: 0.0, loop: true, root_motion: false}
        - motion: "deepmimic:dance_b"
          placement: {offset: [0.445, 0.684, -0.45], yaw_deg: 270.0, arm: left, speed: 0.5, loop: true, root_motion: false}
