# A person working beside the letter (the env's default co-worker, configs/env/default.yaml):
# CMU subject 62 trial 07 (construction work), shipped in the package
# (safeshield_env/human/data/LICENSE-CMU.md), facing the robot across the letter, played in
# place and looped from its working window. The train pool is exactly the default placement;
# the test pool tracks the same person's other arm, on the letter's other side, from another
# part of the clip (one embedded body: the pools differ in arm, place and window only).
description: a co-worker working beside the letter, never in the robot's path
people:
  - pools:
      train:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [1.25, 0.18, -0.45], yaw_deg: 180.0, arm: left, time_offset: 1.77, loop: true, root_motion: false}
      test:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [1.25, -0.30, -0.45], yaw_deg: 180.0, arm: right, time_offset: 4.5, loop: true, root_motion: false}
