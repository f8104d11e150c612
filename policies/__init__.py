"""Agents for safeshield_env and the jobs that run them.

- the nominal policy: :mod:`~policies.hsmm` (HSMM), :mod:`~policies.mpc` (tracking MPC),
  :mod:`~policies.hsmm_mpc` (the two with via-points), :mod:`~policies.models` (per-letter
  configs and the fitted-model cache);
- :mod:`~policies.scripted`: tracking controller, random and zero policies;
- :mod:`~policies.rl`: SB3 baselines (config, envs, callbacks, checkpoints, train, evaluate);
- :mod:`~policies.experiments`: the paper's reproduction, the demo, their figures;
- :mod:`~policies.cli`: the ``safeshield`` command.
"""
