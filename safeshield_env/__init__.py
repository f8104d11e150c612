"""safeshield_env: a PyBullet arm drawing letters beside a motion-captured human.

Importing this package registers the Gymnasium ids (Gymnasium 1.x has no plugin entry points,
so ``--gym-packages safeshield_env`` style imports are how other tools find them):

- ``SafeShield/DrawLetter-v0``: the env, no shield.
- ``SafeShield/DrawLetterShielded-v0``: the same env inside
  :class:`~safeshield_env.shield.ShieldWrapper`.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_ID = "SafeShield/DrawLetter-v0"
SHIELDED_ENV_ID = "SafeShield/DrawLetterShielded-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="safeshield_env.envs.draw_letter:DrawLetterEnv")

__all__ = ["ENV_ID", "SHIELDED_ENV_ID", "__version__"]

if SHIELDED_ENV_ID not in registry:
    register(id=SHIELDED_ENV_ID, entry_point="safeshield_env.shield.factory:make_shielded")
