"""Attack a shield: adversarial humans (within stated bounds) to run against any shield.

:class:`ChasingHuman` is a reactive :class:`~safeshield_env.contracts.MotionSource` that
attacks the robot with accelerations at (or below) per-class bounds; pass it to the env as
``DrawLetterEnv(motion=ChasingHuman(...))`` and count ``info["contacts_while_moving"]``.
"""

from safeshield_env.testing.adversary import (
    ARM_STRATEGIES,
    EXTRA_STRATEGIES,
    STRATEGIES,
    TABLE_I,
    ChasingHuman,
)

__all__ = ["ARM_STRATEGIES", "EXTRA_STRATEGIES", "STRATEGIES", "TABLE_I", "ChasingHuman"]
