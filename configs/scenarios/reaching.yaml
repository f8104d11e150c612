# A co-worker who, at random times, reaches to random points of the robot's workspace and back,
# like picking parts from a table shared with the robot (safeshield_env/human/reaching.py).
# Recorded bodies (the embedded CMU 62_07 clip, DeepMimic clips of the pybullet wheel) face the
# robot across the letter, played in place and looped, the tracked shoulder 0.39 m behind the
# wrist targets (placements: benchmarks/scenario_placements.py). Between reaches the body plays
# as recorded; a reach moves the tracked wrist on a minimum-jerk path to a target (the shoulder
# stays on the body, the elbow follows by two-bone IK with the recording's bone lengths), holds,
# and goes back. Every arm keypoint stays within 1.9 m/s and 100 m/s^2 (inside the default
# shield's 2.0 m/s and 163/189 m/s^2; reaches that would not are slowed down).
# Pools: train and test share no DeepMimic clip (walk vs dance_b; dance_b is in placed's train
# pool) and play the same CMU body with different arms tracked, at other places: the test pool
# holds out arm, placement and clip, not people (docs/scenarios.md).
description: a co-worker reaching into the robot's workspace at random times
people:
  - pools:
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
    jitter: {offset_xy: 0.04, time_offset: 5.0}   # m, s: where in the clip the episode starts
    reach: &reach
      first: [0.3, 3.0]          # s: the first reach starts in this window (the letter M takes 4.3 s)
      pause_min: 1.0             # s between reaches: 1.0 + exponential(mean 3.0 - 1.0)
      pause_mean: 3.0
      hold: [0.5, 1.5]           # s at the target (picking the part)
      # Wrist targets: the letters' box (x 0.49-0.50, y -0.11..0.10, z 0.31-0.59) moved 0.03-0.13 m
      # towards the person, so the hand (0.15 m beyond the wrist) crosses the drawing plane.
      targets_low: [0.53, -0.12, 0.32]
      targets_high: [0.63, 0.12, 0.58]
      speed:
        # Peak wrist speed of every movement: log-normal fitted to the 19 movement peaks
        # (scipy find_peaks: > 0.2 m/s, prominence 0.15 m/s, 0.3 s apart) of both wrists in the
        # shared Vicon co-worker recordings (CollaborativeHammering_0, HumanRobotHandover_0):
        # median 0.76 m/s, log-sd 0.50 (p10 0.43, p50 0.73, p90 1.48, max 1.96 m/s), truncated
        # to [0.3, 1.8] m/s.
        median: 0.76
        sigma: 0.50
        low: 0.3
        high: 1.8
        source: "peaks of the wrist speed in the shared Vicon co-worker recordings (n = 19)"
      min_duration: 0.3
      reach_fraction: 0.95
      horizon: 30.0
      max_speed: 1.9
      max_accel: 100.0
