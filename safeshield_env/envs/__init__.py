"""The environments: :class:`DrawLetterEnv` (:mod:`safeshield_env.envs.draw_letter`), its typed
config (:mod:`safeshield_env.envs.config`) and the one definition of its observation layout
(:mod:`safeshield_env.envs.layout`).

Importing this package imports the env class (and so PyBullet, through ``safeshield_env.sim``);
``import safeshield_env`` alone registers the Gymnasium ids without it.
"""

from safeshield_env.envs.config import EnvConfig, make_config
from safeshield_env.envs.draw_letter import DrawLetterEnv

__all__ = ["DrawLetterEnv", "EnvConfig", "make_config"]
