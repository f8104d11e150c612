# The paper's human model (Sec. III-A, Table I): the tracked arm, acceleration-bounded.
# Loaded by safeshield_env.shield.ShieldConfig.load("paper"); every key is optional (the
# dataclass defaults are these values).

# Which human parts the shield protects:
#   arm  - tracked arm only: forearm (elbow-wrist) and upper arm (shoulder-elbow), as in the paper
#   body - also the other arm, the torso (pelvis-neck) and the head
model: arm

# Robot occupancy: links (every link of the arm along the joint path the controller will take;
# the default everywhere) or ee (the paper's Prop. 1 ball around the end effector, which does not
# protect against contact by the upper links).
robot_reach: links

# Human occupancy models: acceleration (the paper: |a| <= reachable), velocity (|v| <= max_speed),
# combined (both). A part is avoided when the robot misses at least one model's set.
human_models: [acceleration]

# Bound on the position error of every measured keypoint, m. Must be >= the sensor's pos_noise.
dy: 0.005

# Bound on the velocity error, m/s. "auto" derives it per keypoint class and per measurement from
# the sensor's backward difference: 2 dy / diff_dt + a diff_dt / 2 (a = that class's acceleration).
dv: auto

# Maximum accelerations (paper Table I), m/s^2, for the reachable occupancy the shield verifies
# against. shoulder/trunk/head: null = the elbow's (the paper gives no figure; proximal parts
# accelerate less than the elbow, so the elbow's is a conservative stand-in).
reachable:
  hand: 189.0
  elbow: 163.0
  shoulder: null
  trunk: null
  head: null

# Expected accelerations (paper Table I), m/s^2, for the expected occupancy the planner avoids.
expected:
  hand: 10.0
  elbow: 5.0
  shoulder: null
  trunk: null
  head: null

# Radii added to the body-part capsules, m.
inflation:
  forearm: 0.205    # maximum hand length (paper, from [18])
  upper_arm: 0.08   # maximum upper-arm radius with clothes (paper)
  torso: 0.25       # half the shoulder width of a large adult, with clothes
  head: 0.15        # head radius around the head keypoint, with hair

# Radius of the sphere around the robot's end effector (robot_reach: ee), m; the robot's own
# ball (the hand and the last links, 0.19 m for the Panda) is used when larger.
ee_radius: 0.12
