"""The human: motion loaders, placement in the world and the motion-capture sensor model."""

from safeshield_env.human.loaders import DEEPMIMIC_CLIPS, load_motion
from safeshield_env.human.motion import (
    ARM,
    KEYPOINTS,
    OTHER_ARM,
    TRUNK,
    HumanMotion,
    HumanPlacement,
    canonicalize,
    place,
)
from safeshield_env.human.sensor import Measurement, Sensor, SensorConfig, velocity_error_bound

__all__ = [
    "ARM",
    "DEEPMIMIC_CLIPS",
    "KEYPOINTS",
    "OTHER_ARM",
    "TRUNK",
    "HumanMotion",
    "HumanPlacement",
    "Measurement",
    "Sensor",
    "SensorConfig",
    "canonicalize",
    "load_motion",
    "place",
    "velocity_error_bound",
]
