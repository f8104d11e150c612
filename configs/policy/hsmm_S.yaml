# HSMM-MPC policy of the letter S (policies.models.HSMMPolicyConfig). K set empirically as in the
# paper, by the closed-loop reproduction without a human (tests/agents/test_mpc.py).
letter: S
n_states: 8
n_restarts: 8        # k-means initialisations; the best log-likelihood is kept
max_iter: 100
tol: 1.0e-6
reg: 0.003         # covariance floor, relative to the position / velocity variance of the data
duration_reg: 0.1    # relative spread added to the state durations
seed: 0              # seed of the restarts
observe: position    # online update observes x (see policies.hsmm.HSMM, 'observe')
gate: 8.0            # ignore a measurement farther than 8 sigma from every state
horizon: 50          # N_p (paper)
R: 1.0e-8            # input cost R I (paper)
c_x: 2.0e-3          # via-point position weight (paper; used as given only with c_x_fraction: null)
c_x_fraction: 0.9    # derive c_x from the plan: a via-point moves it 90% of the way asked
c_xdot: 0.0          # via-point velocity weight (paper)
via_steps: [10, 20]  # potential via-points at these horizon steps (paper)
