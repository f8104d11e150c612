"""Attack a shield: adversarial humans (within stated bounds) to run against any shield.

:class:`ChasingHuman` is a reactive :class:`~safeshield_env.contracts.MotionSource` that
attacks the robot with accelerations at (or below) per-class bounds; pass it to the env as
``DrawLetterEnv(motion=ChasingHuman(...))`` and count ``info["contacts_while_moving"]``.
"""

from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing.adversary import (
    ARM_STRATEGIES,
    EXTRA_STRATEGIES,
    STRATEGIES,
    TABLE_I,
    ChasingHuman,
)

__all__ = [
    "ARM_STRATEGIES",
    "EXTRA_STRATEGIES",
    "STRATEGIES",
    "TABLE_I",
    "ChasingHuman",
    "model_bounds",
]


def model_bounds(config: ShieldConfig) -> dict[str, dict[str, float]]:
    """The keyword arguments that keep a :class:`ChasingHuman` inside a shield preset's human
    model: ``ChasingHuman(**model_bounds(ShieldConfig.load("default")), ...)`` (its reachable
    accelerations and, if it has them, its speed bounds)."""
    out = {"bounds": config.reachable.by_class()}
    if config.max_speed is not None:
        out["speed_bounds"] = config.max_speed.by_class()
    return out
