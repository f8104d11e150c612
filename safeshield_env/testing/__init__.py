"""Attack a shield: adversarial humans (within stated bounds) to run against any shield.

[`ChasingHuman`][safeshield_env.testing.ChasingHuman] is a reactive
[`MotionSource`][safeshield_env.contracts.MotionSource] that attacks the robot with accelerations at
(or below) per-class bounds; pass it to the env as ``DrawLetterEnv(motion=ChasingHuman(...))`` and
count ``info["contacts_while_moving"]``. [`still_human`][safeshield_env.testing.still_human] and
[`walking_human`][safeshield_env.testing.walking_human] (``safeshield_env.testing.link_humans``)
place a human who stands still, or walks in slowly, with a hand in the path of one robot link, far
from the end effector: the case a shield that models only part of the robot misses.
[`BoneLengthHuman`][safeshield_env.testing.BoneLengthHuman] and
[`bone_length_attack`][safeshield_env.testing.bone_length_attack] (``safeshield_env.testing.bones``)
change bone lengths over time within the bounds: the attack on a contact monitor whose body does not
follow the keypoints.
"""

from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing.adversary import (
    ARM_STRATEGIES,
    EXTRA_STRATEGIES,
    STRATEGIES,
    TABLE_I,
    ChasingHuman,
)
from safeshield_env.testing.bones import BoneLengthHuman, bone_length_attack
from safeshield_env.testing.link_humans import (
    APPROACHES,
    LEVELS,
    LinkAttack,
    joint_path,
    still_human,
    walking_human,
)

__all__ = [
    "APPROACHES",
    "ARM_STRATEGIES",
    "EXTRA_STRATEGIES",
    "STRATEGIES",
    "TABLE_I",
    "BoneLengthHuman",
    "ChasingHuman",
    "LEVELS",
    "LinkAttack",
    "bone_length_attack",
    "joint_path",
    "model_bounds",
    "still_human",
    "walking_human",
]


def model_bounds(config: ShieldConfig) -> dict[str, dict[str, float]]:
    """The keyword arguments that keep a [`ChasingHuman`][safeshield_env.testing.ChasingHuman]
    inside a shield preset's human model:
    ``ChasingHuman(**model_bounds(ShieldConfig.load("default")), ...)`` (its reachable accelerations
    and, if it has them, its speed bounds)."""
    out = {"bounds": config.reachable.by_class()}
    if config.max_speed is not None:
        out["speed_bounds"] = config.max_speed.by_class()
    return out
