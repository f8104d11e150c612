"""Agents for safeshield_env and the jobs that run them.

- the nominal policy: :mod:`~policies.hsmm` (HSMM), :mod:`~policies.mpc` (tracking MPC),
  :mod:`~policies.hsmm_mpc` (the two with via-points), :mod:`~policies.models` (per-letter
  configs and the fitted-model cache);
- :mod:`~policies.scripted`: tracking controller, random and zero policies;
- :mod:`~policies.learners`: what the RL learners are built from (PPO-Lagrangian, the
  executed-action replay buffer, the training env wrappers);
- :mod:`~policies.pretrained`: the shipped trained agents (data);
- :mod:`~policies.jobs`: the jobs that run agents, none of which an agent imports:
  :mod:`~policies.jobs.cli` (the ``safeshield`` command), :mod:`~policies.jobs.rl` (train,
  evaluate, sweep), :mod:`~policies.jobs.experiments` (the paper's reproduction, the demo, their
  figures), :mod:`~policies.jobs.benchmark` (the learner comparison suites) and
  :mod:`~policies.jobs.parallel` (the Ray runner of reproduce, benchmark and sweep).

What the docs use is importable from here (``from policies import HSMMMPCPolicy``), loaded on
first use: ``import policies`` pulls neither torch nor PyBullet.

The PyPI project named ``policies`` is unrelated; this import package comes with ours
(the distribution ``safeshield-hrc``).
"""

from importlib import import_module
from typing import Any

#: The import surface: name -> the module that defines it (loaded on first use).
_EXPORTS: dict[str, str] = {
    "HSMM": "policies.hsmm",
    "TrackingMPC": "policies.mpc",
    "HSMMMPCPolicy": "policies.hsmm_mpc",
    "HSMMPolicyConfig": "policies.models",
    "ShieldAwareReplanner": "policies.replanning",
    "TrackingController": "policies.scripted",
    "RandomPolicy": "policies.scripted",
    "zero_policy": "policies.scripted",
    # needs the `rl` extra (torch, stable-baselines3)
    "PPOLagrangian": "policies.learners.ppo_lagrangian",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'policies' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = sorted(_EXPORTS)
