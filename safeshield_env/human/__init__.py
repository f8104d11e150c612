"""The human: motion loaders (and the cleaning of recordings), placement in the world, motion
statistics and the motion-capture sensor model."""

from safeshield_env.human.loaders import (
    DEEPMIMIC_CLIPS,
    HumanFilterConfig,
    load_motion,
    load_motion_with_report,
)
from safeshield_env.human.motion import (
    ARM,
    KEYPOINTS,
    OTHER_ARM,
    TRUNK,
    HumanMotion,
    HumanPlacement,
    PlacementJitter,
    canonicalize,
    place,
)
from safeshield_env.human.sensor import Measurement, Sensor, SensorConfig, velocity_error_bound
from safeshield_env.human.stats import check_bounds, format_stats, motion_stats

__all__ = [
    "ARM",
    "DEEPMIMIC_CLIPS",
    "KEYPOINTS",
    "OTHER_ARM",
    "TRUNK",
    "HumanFilterConfig",
    "HumanMotion",
    "HumanPlacement",
    "PlacementJitter",
    "Measurement",
    "Sensor",
    "SensorConfig",
    "canonicalize",
    "check_bounds",
    "format_stats",
    "load_motion",
    "load_motion_with_report",
    "motion_stats",
    "place",
    "velocity_error_bound",
]
