# HSMM-MPC policy of the letter S (policies.models.HSMMPolicyConfig). K set empirically, as in
# the paper: the smallest that reproduces the letter's corners without a human (C0).
letter: S
n_states: 10
n_restarts: 8
max_iter: 100
reg: 0.01
seed: 0
demo_source: generated
demo_seed: 0
horizon: 50        # N_p (paper)
R: 1.0e-8          # input cost R I (paper)
c_x: 2.0e-3        # via-point position weight (paper)
c_xdot: 0.0        # via-point velocity weight (paper)
via_steps: [10, 20]  # potential via-points at these horizon steps (paper)
