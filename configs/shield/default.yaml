# The default shield: the whole body (both arms, torso, head: everything the env's contact
# monitor can touch), every link of the robot, and two human models whose bounds the shared
# co-worker recordings respect (`safeshield motion-stats SPEC --shield default` measures it):
#   acceleration - the paper's Table I (hand 189, elbow 163 m/s^2; the elbow's for the rest)
#   combined     - the same accelerations, and speeds at most max_speed (2.0 m/s: the hand/arm
#                  approach speed of ISO 13855, also SaRA's and human-robot-gym's joint v_max)
# A part is avoided when the robot misses either set. Over the ~50 ms of a short plan the
# combined set is far smaller than the acceleration model's (a still hand measured at 60 Hz,
# 50 / 67 ms later: 0.10 / 0.14 m vs 0.31 / 0.50 m of reach), which is what lets the robot
# work beside a person. The guarantee needs the human
# within both bounds; the env warns when a recorded human is not (strict: true refuses).
# Every key not given here is paper.yaml's / the dataclass default.
model: body
robot_reach: links
human_models: [acceleration, combined]
max_speed:
  hand: 2.0
  elbow: 2.0
  shoulder: 2.0
  trunk: 2.0
  head: 2.0
