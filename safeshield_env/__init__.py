"""safeshield_env: a PyBullet arm drawing letters beside a motion-captured human.

Importing this package registers the Gymnasium ids (Gymnasium 1.x has no plugin entry points,
so ``--gym-packages safeshield_env`` style imports are how other tools find them):

- ``SafeShield/DrawLetter-v0``: the env, no shield.
- ``SafeShield/DrawLetterShielded-v0``: the same env inside
  :class:`~safeshield_env.shield.ShieldWrapper`.

Both carry the episode limit, :data:`MAX_EPISODE_STEPS` control steps (``env.spec``).
"""

from gymnasium.envs.registration import register, registry

#: The one version of the project (pyproject.toml reads it: `[tool.setuptools.dynamic]`).
__version__ = "0.2.0"

ENV_ID = "SafeShield/DrawLetter-v0"
SHIELDED_ENV_ID = "SafeShield/DrawLetterShielded-v0"
#: Episode limit of both ids: 10 s at 60 Hz, more than twice the longest built-in letter's
#: reference (M, 4.0 s) plus 2 s to finish; ``gym.make(..., max_episode_steps=N)`` overrides it.
MAX_EPISODE_STEPS = 600

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="safeshield_env.envs.draw_letter:DrawLetterEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )
if SHIELDED_ENV_ID not in registry:
    register(
        id=SHIELDED_ENV_ID,
        entry_point="safeshield_env.shield.factory:make_shielded",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "SHIELDED_ENV_ID", "__version__"]
