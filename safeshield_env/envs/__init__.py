"""The environments: the core env composed of a robot, the people and a task
(``SafeShieldEnv``, ``safeshield_env.envs.core``), the two tasks' envs
([`DrawLetterEnv`][safeshield_env.envs.DrawLetterEnv], ``ReachEnv``), their typed config
(``safeshield_env.envs.config``), the one definition of the observation layout
([`safeshield_env.envs.layout`][]) and the assembly of every id ([`safeshield_env.envs.make`][]).

Importing this package imports the env classes (and so PyBullet, through ``safeshield_env.sim``);
``import safeshield_env`` alone registers the Gymnasium ids without it.
"""

from safeshield_env.envs.config import EnvConfig, make_config
from safeshield_env.envs.core import SafeShieldEnv
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.envs.reach import GoalConditionedEnv, ReachEnv

__all__ = [
    "DrawLetterEnv",
    "EnvConfig",
    "GoalConditionedEnv",
    "ReachEnv",
    "SafeShieldEnv",
    "make_config",
]
