# DrawLetter env defaults (SI units). Every key can be overridden by a gym.make kwarg.
letter: M
control_rate_hz: 60.0          # the paper's 16.7 ms control/sensor period
human_motion: "deepmimic:punch" # real motion capture shipped in the pybullet wheel
human_placement:
  # Human frame origin (the floor below the pelvis): the robot stands on a 0.45 m pedestal,
  # so the punching arm passes just above the letter's plane, as in the paper's Fig. 5; 1.3 m
  # in front of the robot the standing human is 0.29 m clear of the arm (at 1.05 m: 0.05 m).
  offset: [1.3, 0.35, -0.45]
  yaw_deg: 180.0                # facing the robot (-x)
  arm: right
  time_offset: 0.0
  # 0.9 keeps the clip within the shield's model: played in place at full speed the right
  # wrist peaks at 216 m/s^2 (> 189, Table I); at 0.9 at 175 m/s^2.
  speed: 0.9
  loop: true
  root_motion: false            # play the clip in place (punch steps ~1.2 m forward)
# Cleaning of recorded motions (Vicon .csv, .bvh; DeepMimic clips and .npz are never changed):
# marker-glitch rejection and a zero-phase Butterworth low-pass, -3 dB at cutoff_hz
# (safeshield_env/human/loaders/cleaning.py). null or false: play the recording as it is.
human_filter:
  outliers: true
  cutoff_hz: 8.0
robot:
  name: panda
  a_max: 10.0                  # EE acceleration limit, m/s^2 (action 1.0)
  v_max: 1.0                   # EE speed limit, m/s
  a_brake: 10.0                # fail-safe braking deceleration, m/s^2
  substeps: 4                  # physics at 240 Hz
sensor:
  rate_hz: 60.0
  pos_noise: 0.0
  latency: 0.0
  dropout: 0.0
terminate_on_collision: true
success_tolerance: 0.03
demo_seed: 0
demos: null                    # path of an .npz of demonstrations (any letter); null: generated
