# Env defaults (SI units), in sections. Every key can be overridden by a gym.make kwarg: a
# section as a dict (human={"scenario": "reaching"}) or a flat shorthand (scenario="reaching",
# letter="S", human_motion=..., sensor={...}; the list: safeshield_env.envs.config.SHORTHANDS).
control_rate_hz: 60.0          # the paper's 16.7 ms control/sensor period
terminate_on_collision: null   # null: true in v0, false in v1 (a contact is a cost, not an end)
robot:
  name: panda
  a_max: 10.0                  # EE acceleration limit, m/s^2 (action 1.0)
  v_max: 1.0                   # EE speed limit, m/s
  a_brake: 10.0                # fail-safe braking deceleration, m/s^2
  substeps: 4                  # physics at 240 Hz
human:
  # A person working beside the letter: CMU subject 62 trial 07 (construction work), shipped in
  # the package (safeshield_env/human/data/LICENSE-CMU.md). The left arm works slowly in front
  # of the body (wrist 0.11 m/s mean, 0.94 m/s max in its working window; looped in place at
  # most 1.5 m/s and 15 m/s^2: inside the default shield's model). The stress scenario (the
  # DeepMimic punch, thrown at the robot in a loop) is configs/experiments/punch.yaml.
  motion: "embedded:cmu_62_07"
  placement:
    # Human frame origin (the floor below the pelvis): the robot stands on a 0.45 m pedestal.
    # The person faces the robot across the letter, on its +y side; 1.25 m in front of the
    # robot the working hand comes 0.20-0.26 m from the robot while it draws S, M and C.
    offset: [1.25, 0.18, -0.45]
    yaw_deg: 180.0              # facing the robot (-x)
    arm: left                   # the tracked (working) arm
    time_offset: 1.77           # start of the working window
    speed: 1.0
    loop: true
    root_motion: false          # play the clip in place
  # Cleaning of recorded motions (Vicon .csv, .bvh; DeepMimic clips and .npz are never
  # changed): marker-glitch rejection and a zero-phase Butterworth low-pass, -3 dB at
  # cutoff_hz (safeshield_env/human/loaders/cleaning.py). null or false: play it as it is.
  filter:
    outliers: true
    cutoff_hz: 8.0
  # Who shares the workspace (configs/scenarios/: beside, reaching, placed, two_people), drawn
  # per reset from the pool with np_random; null: the one motion above.
  scenario: null
  pool: train                   # train | test | all
  sensor:
    rate_hz: 60.0
    pos_noise: 0.0
    latency: 0.0
    dropout: 0.0
  observe: true                 # false: the observation's human slots are zeros (the shield still reads the sensor)
task:
  kind: draw_letter             # draw_letter | reach (v1)
  letter: M
  success_tolerance: 0.03
  demo_seed: 0
  demos: null                   # path of an .npz of demonstrations (any letter); null: generated
