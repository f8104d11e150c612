"""Agents for safeshield_env and the jobs that run them.

- the nominal policy: ``policies.hsmm`` (HSMM), ``policies.mpc`` (tracking MPC),
  ``policies.hsmm_mpc`` (the two with via-points), ``policies.models`` (per-letter
  configs and the fitted-model cache);
- [`scripted`][policies.scripted]: tracking controller, random and zero policies;
- ``policies.learners``: what the RL learners are built from (PPO-Lagrangian, the
  executed-action replay buffer, the training env wrappers);
- [`pretrained`][policies.pretrained]: the shipped trained agents (data);
- ``policies.jobs``: the jobs that run agents, none of which an agent imports:
  ``policies.jobs.cli`` (the ``safeshield`` command), ``policies.jobs.rl`` (train,
  evaluate, sweep), ``policies.jobs.experiments`` (the paper's reproduction, the demo, their
  figures), ``policies.jobs.benchmark`` (the learner comparison suites) and
  ``policies.jobs.parallel`` (the Ray runner of reproduce, benchmark and sweep).

What the docs use is importable from here (``from policies import HSMMMPCPolicy``), loaded on
first use: ``import policies`` pulls neither torch nor PyBullet.

The PyPI project named ``policies`` is unrelated; this import package comes with ours
(the distribution ``safeshield-hrc``).
"""

from safeshield_env.lazy import lazy_exports

#: The import surface: name -> the module that defines it (loaded on first use).
_EXPORTS: dict[str, str] = {
    "HSMM": "policies.hsmm",
    "TrackingMPC": "policies.mpc",
    "HSMMMPCPolicy": "policies.hsmm_mpc",
    "HSMMPolicyConfig": "policies.models",
    "ShieldAwareReplanner": "policies.replanning",
    "TrackingController": "policies.scripted",
    "TimedTracker": "policies.timing",
    "oracle_episode": "policies.oracle",
    "OracleResult": "policies.oracle",
    "RandomPolicy": "policies.scripted",
    "zero_policy": "policies.scripted",
    # needs the `rl` extra (torch, stable-baselines3)
    "PPOLagrangian": "policies.learners.ppo_lagrangian",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())


__all__ = sorted(_EXPORTS)
