"""Shield parameters: the human model's bounds and body parts, validated from YAML presets.

Presets live in ``configs/shield/``
([`ShieldConfig.load`][safeshield_env.shield.config.ShieldConfig.load]); every value names its
source there. The guarantee holds only while the human stays inside the preset's bounds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require
from safeshield_env.human.motion import split_person


def _nonneg(value: float | None, name: str) -> None:
    if value is not None:
        require(
            isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
            name,
            f"must be a finite number >= 0, got {value!r}",
        )


#: Human occupancy models (each a sound set under its own bounds; see shield.occupancy).
HUMAN_MODELS: tuple[str, ...] = ("acceleration", "velocity", "combined")
#: Models that need a speed bound (``max_speed``), and those that need an acceleration bound.
NEEDS_SPEED: tuple[str, ...] = ("velocity", "combined")
#: Robot occupancy models: every link of the arm, or the paper's ball around the EE only.
ROBOT_MODELS: tuple[str, ...] = ("links", "ee")
#: What the shield does when the human leaves the model (``ShieldConfig.on_outside_model``).
OUTSIDE_MODEL_ACTIONS: tuple[str, ...] = ("stop", "warn")
#: Keypoint classes, each with its own bounds.
CLASSES: tuple[str, ...] = ("hand", "elbow", "shoulder", "trunk", "head")


@dataclass(frozen=True)
class ClassBounds:
    """A bound per keypoint class: accelerations (m/s^2) or speeds (m/s).

    Attributes
    ----------
    hand, elbow : float
        Wrist and elbow keypoints (paper Table I for accelerations).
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
        """Bound of keypoint class ``kind`` (hand, elbow, shoulder, trunk, head)."""
        value = getattr(self, kind)
        return float(self.elbow if value is None else value)

    def by_class(self) -> dict[str, float]:
        """Every class's bound, ``{"hand": ..., "elbow": ..., "shoulder": ..., ...}``."""
        return {k: self.of(k) for k in CLASSES}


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
    """Shield parameters, usually a preset from ``configs/shield/``
    ([`load`][safeshield_env.shield.config.ShieldConfig.load]).

    Attributes
    ----------
    model : {"arm", "body"}
        Protected human parts: the tracked arm (``ARM_PARTS``) or the whole body
        (``BODY_PARTS``).
    robot_reach : {"links", "ee"}
        Robot occupancy: ``links`` (every link's capsule along the joint path the controller will
        take; protects every part of the robot) or ``ee`` (the paper's ball around the end
        effector, Prop. 1; does not protect against contact by the upper links).
    human_models : tuple of str, or mapping of part name to tuple of str
        Human occupancy models (``HUMAN_MODELS``) for every part, or per part (a mapping
        naming every part of ``model``). Each is a sound set under its own bounds, so a part is
        avoided when the robot misses at least one of its models' sets; the guarantee then needs
        the human within *all* the bounds the models use.
    dy : float
        Position error bound of every keypoint, m (>= the sensor's noise radius).
    dv : float or "auto"
        Velocity error bound, m/s (``acceleration`` and ``combined`` models). ``"auto"``: per
        keypoint class and measurement,
        [`velocity_error_bound`][safeshield_env.human.sensor.velocity_error_bound] ``(dy, a,
        diff_dt)`` with that class's acceleration ``a`` (maximum for the reachable, expected for the
        expected occupancy).
    reachable, expected : ClassBounds
        Maximum (paper Table I: hand 189, elbow 163) and expected (hand 10, elbow 5) m/s^2.
    max_speed : ClassBounds or None
        Maximum speed per class, m/s (``velocity`` and ``combined`` models; required by them).
    inflation : Inflations
        Body-part radii, m.
    ee_radius : float
        Radius of the robot's end-effector sphere (``robot_reach: ee``), m.
    strict : bool
        Refuse (instead of warning about) a recorded human that exceeds the bounds, and a
        ``control: dynamic`` robot outside the envelope its tracking bound was measured in.
    on_outside_model : {"stop", "warn"}
        What the shield does when a measurement shows a person outside the model (faster or
        harder-accelerating than the bounds allow, beyond the sensor's error ``dy``:
        [`AssumptionMonitor`][safeshield_env.shield.human_check.AssumptionMonitor]): ``stop``
        (default) refuses every proposal, so the fail-safe stop runs and the robot then holds
        still (a monitored stop), until the person has been back inside the model for
        ``resume_after``; ``warn`` only flags and warns.
    resume_after : float
        Seconds of measurements consistent with the model before a monitored stop ends.
    people : tuple of str
        Keypoint-name prefixes of the people in the scene (``""``: person 0, ``"p1/"``: the
        next, ``safeshield_env.human.motion.person_prefix``); every person's parts are
        protected. [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper] sets it from the env's
        keypoint names, so a preset never names it.
    """

    model: Literal["arm", "body"] = "arm"
    robot_reach: Literal["links", "ee"] = "links"
    human_models: tuple[str, ...] | dict[str, tuple[str, ...]] = ("acceleration",)
    dy: float = 0.005
    dv: float | Literal["auto"] = "auto"
    reachable: ClassBounds = field(default_factory=lambda: ClassBounds(189.0, 163.0))
    expected: ClassBounds = field(default_factory=lambda: ClassBounds(10.0, 5.0))
    max_speed: ClassBounds | None = None
    inflation: Inflations = field(default_factory=Inflations)
    ee_radius: float = 0.12
    strict: bool = False
    on_outside_model: Literal["stop", "warn"] = "stop"
    resume_after: float = 0.5
    people: tuple[str, ...] = ("",)

    def __post_init__(self) -> None:
        require(len(self.people) > 0, "people", "needs at least one person prefix")
        require(self.model in MODEL_PARTS, "model", f"must be one of {list(MODEL_PARTS)}")
        require(
            self.robot_reach in ROBOT_MODELS, "robot_reach", f"must be one of {list(ROBOT_MODELS)}"
        )
        _nonneg(self.dy, "dy")
        if self.dv != "auto":
            _nonneg(self.dv, "dv")
        _nonneg(self.ee_radius, "ee_radius")
        _nonneg(self.resume_after, "resume_after")
        require(
            self.on_outside_model in OUTSIDE_MODEL_ACTIONS,
            "on_outside_model",
            f"must be one of {list(OUTSIDE_MODEL_ACTIONS)}, got {self.on_outside_model!r}",
        )
        names = [p.name for p in MODEL_PARTS[self.model]]
        hm = self.human_models
        if isinstance(hm, Mapping):
            extra = sorted(set(hm) - set(names))
            missing = [n for n in names if n not in hm]
            require(not extra, "human_models", f"unknown parts {extra}; parts: {names}")
            require(not missing, "human_models", f"parts {missing} have no model")
            per_part = [(f"human_models.{n}", tuple(hm[n])) for n in names]
        else:
            per_part = [("human_models", tuple(hm))]
        for where, models in per_part:
            require(len(models) > 0, where, "needs at least one model")
            bad = [m for m in models if m not in HUMAN_MODELS]
            require(not bad, where, f"unknown models {bad}; known: {list(HUMAN_MODELS)}")
            if any(m in NEEDS_SPEED for m in models):
                require(
                    self.max_speed is not None,
                    "max_speed",
                    f"{where} uses {[m for m in models if m in NEEDS_SPEED]}, which need speed "
                    "bounds per class (max_speed: {hand: ..., elbow: ...})",
                )

    @classmethod
    def load(cls, name: str | Path = "default", **overrides: Any) -> ShieldConfig:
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
        """Body parts of the chosen model, for every person of ``people`` (person by
        person; a person's part and keypoint names carry its prefix)."""
        return tuple(
            BodyPart(p + part.name, (p + part.joints[0], p + part.joints[1]), part.inflation)
            for p in self.people
            for part in MODEL_PARTS[self.model]
        )

    def part_models(self) -> tuple[tuple[str, ...], ...]:
        """The human models of every part, in
        [`parts`][safeshield_env.shield.config.ShieldConfig.parts] order (a mapping names the parts
        without the person prefix: every person uses the same models)."""
        hm = self.human_models
        if isinstance(hm, Mapping):
            return tuple(tuple(hm[split_person(p.name)[1]]) for p in self.parts)
        return tuple(tuple(hm) for _ in self.parts)

    def used_models(self) -> tuple[str, ...]:
        """The models any part uses, in ``HUMAN_MODELS`` order."""
        used = {m for ms in self.part_models() for m in ms}
        return tuple(m for m in HUMAN_MODELS if m in used)

    def accelerations(self, kind: Literal["reachable", "expected"]) -> ClassBounds:
        """The acceleration bounds of occupancy ``kind``."""
        if kind not in ("reachable", "expected"):
            raise ValueError(f"occupancy kind must be 'reachable' or 'expected', got {kind!r}")
        return self.reachable if kind == "reachable" else self.expected

    def bounds(self) -> dict[str, dict[str, float]]:
        """What the guarantee assumes of the human, per keypoint class: ``{class: {"a_max":
        ..., "v_max": ...}}`` (only the bounds the used models rely on)."""
        used = self.used_models()
        out: dict[str, dict[str, float]] = {c: {} for c in CLASSES}
        for c in CLASSES:
            if any(m in ("acceleration", "combined") for m in used):
                out[c]["a_max"] = self.reachable.of(c)
            if any(m in NEEDS_SPEED for m in used) and self.max_speed is not None:
                out[c]["v_max"] = self.max_speed.of(c)
        return out
