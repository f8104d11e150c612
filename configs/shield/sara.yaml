# SaRA's / human-robot-gym's human model (sara-shield safety_shield/config/mujoco_mocap.yaml,
# JakobThumm/sara-shield, commit 14d98b9; the same speeds and accelerations as human-robot-gym's
# cmu_mocap.yaml): every joint at most 2 m/s, arm joints at most 50 m/s^2, pelvis 20 and
# neck/head 25 m/s^2, the combined model (use_combined_model: true), and body thicknesses from
# DIN 33402-2:2020-12 (95th percentiles).
model: body
robot_reach: links
human_models: [acceleration, combined]
reachable:
  hand: 50.0
  elbow: 50.0
  shoulder: 50.0
  trunk: 25.0      # pelvis 20, neck 25: one class here, so the larger
  head: 25.0
expected:
  hand: 10.0
  elbow: 5.0
max_speed:
  hand: 2.0
  elbow: 2.0
  shoulder: 2.0
  trunk: 2.0
  head: 2.0
# Radii added to the part capsules. SaRA's thicknesses are diameters (capsule radius = half);
# the hand is a length, added to the forearm beyond the wrist keypoint as the paper does.
inflation:
  forearm: 0.206     # hand length (DIN 33402-2)
  upper_arm: 0.1     # upper-arm thickness 0.2 (DIN: upper-leg diameter) / 2
  torso: 0.217       # shoulder width 0.434 / 2
  head: 0.217        # 0.434 / 2, as SaRA
