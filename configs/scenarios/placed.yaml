# Recorded co-workers placed with the working wrist in the workspace (no procedural motion):
# the tracked wrist's mean position 0.18 m in front of the letter plane, at the letter's centre
# (benchmarks/scenario_placements.py), facing the robot, played in place and looped. Shipped
# bodies only (the embedded CMU 62_07 clip, DeepMimic clips slowed to stay within the default
# shield's 2.0 m/s); configs/experiments/coworker_*.yaml place the shared Vicon/BVH recordings
# the same way. Pools: train and test share no DeepMimic body (dance_b vs punch; punch is in no
# train pool) and track different arms of the CMU body, at other places (not other people).
description: recorded co-workers with the working hand in the robot's workspace
people:
  - pools:
      train:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [0.979, 0.031, -0.45], yaw_deg: 180.0, arm: left, time_offset: 0.0, loop: true, root_motion: false}
        - motion: "deepmimic:dance_b"
          placement: {offset: [0.904, -0.288, -0.45], yaw_deg: 180.0, arm: right, speed: 0.5, loop: true, root_motion: false}
      test:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [0.894, -0.145, -0.45], yaw_deg: 180.0, arm: right, time_offset: 0.0, loop: true, root_motion: false}
        - motion: "deepmimic:punch"
          placement: {offset: [1.046, 0.072, -0.45], yaw_deg: 180.0, arm: right, speed: 0.35, loop: true, root_motion: false}
    jitter: {offset_xy: 0.03, time_offset: 5.0}
