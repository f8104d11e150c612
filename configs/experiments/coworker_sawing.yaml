# Co-worker scenario from the shared recordings (../shared/data, not shipped: run from the
# checkout with shared/ beside it). Placement (benchmarks/scenario_candidates.py): the working wrist's
# mean over its working window 0.18 m in front of the letter plane, on the letter's right side.
letters: [S, M, C]
conditions: [C0, C1, C2, C3]
human_motion: "../shared/data/mocap/bvh/62_03.bvh"
data: "a recording not shipped with the package: the CMU Graphics Lab Motion Capture Database, subject 62, trial 03 (mocap.cs.cmu.edu, 62_03.bvh), at ../shared/data/mocap/bvh/ relative to where you run, or pass it with --human PATH"
env:
  human_placement:
    offset: [1.121,0.150, -0.45]
    yaw_deg: 180.0
    arm: left
    time_offset: 2.68
    speed: 1.0
    loop: true
    root_motion: false
shield: default
policy: {}
time_limit: 12.0
rest_speed: 0.01
seeds: 1
seed: 0
jitter:
  offset_xy: 0.05
  time_offset: 2.0
