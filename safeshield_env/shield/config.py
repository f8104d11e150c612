"""Shield parameters: the human model's bounds and body parts, validated from YAML presets.

Presets live in ``configs/shield/`` (:meth:`ShieldConfig.load`); every value names its source
there. The guarantee holds only while the human stays inside the preset's bounds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require


def _nonneg(value: float | None, name: str) -> None:
    if value is not None:
        require(
            isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
            name,
            f"must be a finite number >= 0, got {value!r}",
        )


@dataclass(frozen=True)
class Accelerations:
    """Acceleration bound per keypoint class, m/s^2.

    Attributes
    ----------
    hand, elbow : float
        Wrist and elbow keypoints (paper Table I).
    shoulder, trunk, head : float or None
        Shoulder, pelvis/neck and head keypoints; None means the elbow's value.
    """

    hand: float
    elbow: float
    shoulder: float | None = None
    trunk: float | None = None
    head: float | None = None

    def __post_init__(self) -> None:
        for name in ("hand", "elbow", "shoulder", "trunk", "head"):
            _nonneg(getattr(self, name), name)

    def of(self, kind: str) -> float:
        """Acceleration of keypoint class ``kind`` (hand, elbow, shoulder, trunk, head)."""
        value = getattr(self, kind)
        return float(self.elbow if value is None else value)

    def by_class(self) -> dict[str, float]:
        """Every class's bound, ``{"hand": ..., "elbow": ..., "shoulder": ..., ...}``."""
        return {k: self.of(k) for k in ("hand", "elbow", "shoulder", "trunk", "head")}


@dataclass(frozen=True)
class Inflations:
    """Radii (m) added to the body-part capsules."""

    forearm: float = 0.205
    upper_arm: float = 0.08
    torso: float = 0.25
    head: float = 0.15

    def __post_init__(self) -> None:
        for name in ("forearm", "upper_arm", "torso", "head"):
            _nonneg(getattr(self, name), name)


@dataclass(frozen=True)
class BodyPart:
    """A rigid body part: the segment between two keypoints, inflated by ``Inflations.<inflation>``.

    A part whose two joints are the same keypoint is a sphere (the head).
    """

    name: str
    joints: tuple[str, str]
    inflation: str


#: Parts of the arm model (paper eq. 1).
ARM_PARTS: tuple[BodyPart, ...] = (
    BodyPart("forearm", ("elbow", "wrist"), "forearm"),
    BodyPart("upper_arm", ("shoulder", "elbow"), "upper_arm"),
)
#: Parts of the whole-body model.
BODY_PARTS: tuple[BodyPart, ...] = ARM_PARTS + (
    BodyPart("other_forearm", ("other_elbow", "other_wrist"), "forearm"),
    BodyPart("other_upper_arm", ("other_shoulder", "other_elbow"), "upper_arm"),
    BodyPart("torso", ("pelvis", "neck"), "torso"),
    BodyPart("head", ("head", "head"), "head"),
)
MODEL_PARTS: dict[str, tuple[BodyPart, ...]] = {"arm": ARM_PARTS, "body": BODY_PARTS}


@dataclass(frozen=True)
class ShieldConfig:
    """Shield parameters, usually from ``configs/shield/paper.yaml`` (:meth:`load`).

    Attributes
    ----------
    model : {"arm", "body"}
        Protected parts: the tracked arm (:data:`ARM_PARTS`) or the whole body (:data:`BODY_PARTS`).
    dy : float
        Position error bound of every keypoint, m (>= the sensor's noise radius).
    dv : float or "auto"
        Velocity error bound, m/s. ``"auto"``: per keypoint class and measurement,
        :func:`~safeshield_env.human.sensor.velocity_error_bound` ``(dy, a, diff_dt)`` with that
        class's acceleration ``a`` (maximum for the reachable, expected for the expected occupancy).
    reachable, expected : Accelerations
        Maximum (paper Table I: hand 189, elbow 163) and expected (hand 10, elbow 5) m/s^2.
    inflation : Inflations
        Body-part radii, m.
    ee_radius : float
        Radius of the robot's end-effector sphere, m (gripper plus tracking margin).
    """

    model: Literal["arm", "body"] = "arm"
    dy: float = 0.005
    dv: float | Literal["auto"] = "auto"
    reachable: Accelerations = field(default_factory=lambda: Accelerations(189.0, 163.0))
    expected: Accelerations = field(default_factory=lambda: Accelerations(10.0, 5.0))
    inflation: Inflations = field(default_factory=Inflations)
    ee_radius: float = 0.12

    def __post_init__(self) -> None:
        require(self.model in MODEL_PARTS, "model", f"must be one of {list(MODEL_PARTS)}")
        _nonneg(self.dy, "dy")
        if self.dv != "auto":
            _nonneg(self.dv, "dv")
        _nonneg(self.ee_radius, "ee_radius")

    @classmethod
    def load(cls, name: str | Path = "paper", **overrides: Any) -> ShieldConfig:
        """Load ``configs/shield/<name>.yaml`` (or a YAML path); keyword overrides win.

        Nested overrides are mappings, e.g. ``load(model="body", inflation={"torso": 0.3})``.
        """
        data = merge(load_yaml(config_path("shield", str(name))), overrides)
        return from_mapping(cls, data, "shield")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ShieldConfig:
        """Validate a mapping (unknown keys and bad values raise ConfigError naming the field)."""
        return from_mapping(cls, data, "shield")

    @property
    def parts(self) -> tuple[BodyPart, ...]:
        """Body parts of the chosen model."""
        return MODEL_PARTS[self.model]

    def accelerations(self, kind: Literal["reachable", "expected"]) -> Accelerations:
        """The acceleration set of occupancy ``kind``."""
        if kind not in ("reachable", "expected"):
            raise ValueError(f"occupancy kind must be 'reachable' or 'expected', got {kind!r}")
        return self.reachable if kind == "reachable" else self.expected
