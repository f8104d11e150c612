"""Human and robot occupancy (paper Sec. III-A and Prop. 1) and the fail-safe stop; pure numpy.

Human
    A keypoint measured at ``y0`` with velocity ``v0`` lies, ``t >= 0`` seconds after the
    measurement's stamp, in the ball ``B(y0 + v0 t, dy + dv t + a t^2 / 2)``
    (:func:`reachable_ball`).
    Over an interval ``[ta, tb]`` it lies in the smallest sphere enclosing the balls at ``ta`` and
    ``tb`` (:func:`interval_ball`, soundness proof there). A body part between two joints lies in
    the capsule over the two joints' interval spheres, inflated by the part's radius
    (:class:`HumanOccupancy`). Reachable occupancy uses maximum accelerations, expected occupancy
    the expected ones. Times are always counted from the measurement's stamp, so a stale
    measurement gives larger sets.

Robot
    A sphere of radius ``r`` under constant acceleration ``a`` for ``t`` seconds stays in the
    capsule of its centre's chord with radius ``r + |a| t^2 / 8`` (:func:`robot_capsule`, Prop. 1).
    The fail-safe stop brakes along the velocity until exactly at rest (:func:`fail_safe_stop`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require
from safeshield_env.errors import ConfigError
from safeshield_env.geometry import Capsule, Sphere
from safeshield_env.human.motion import ARM, OTHER_ARM, TRUNK
from safeshield_env.human.sensor import Measurement, velocity_error_bound

#: Acceleration class of every keypoint name the shield knows.
KEYPOINT_CLASS: dict[str, str] = {
    ARM[0]: "shoulder",
    ARM[1]: "elbow",
    ARM[2]: "hand",
    OTHER_ARM[0]: "shoulder",
    OTHER_ARM[1]: "elbow",
    OTHER_ARM[2]: "hand",
    TRUNK[0]: "trunk",
    TRUNK[1]: "trunk",
    TRUNK[2]: "head",
}

#: Default stop-length cap (control steps) of :func:`fail_safe_stop`.
MAX_STOP_STEPS = 10_000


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


# --------------------------------------------------------------------------------------------
# Human occupancy


def reachable_ball(
    y0: np.ndarray, v0: np.ndarray, dy: float, dv: np.ndarray, a_max: np.ndarray, t: np.ndarray
) -> Sphere:
    """Reachable set of a point ``t >= 0`` s after a measurement (paper Sec. III-A).

    ``y(0) + B(dy) + (v(0) + B(dv)) t + B(a t^2 / 2)`` is the ball of centre ``y0 + v0 t`` and
    radius ``dy + dv t + a t^2 / 2``. Arguments broadcast (points (..., 3), the rest (...)).
    """
    t = np.asarray(t, dtype=float)
    centre = np.asarray(y0, dtype=float) + np.asarray(v0, dtype=float) * t[..., None]
    radius = dy + np.asarray(dv, dtype=float) * t + 0.5 * np.asarray(a_max, dtype=float) * t * t
    return Sphere(centre, radius)


def enclosing_sphere(s1: Sphere, s2: Sphere) -> Sphere:
    """Smallest sphere enclosing both balls of each pair, batched."""
    c1, r1, c2, r2 = s1.center, s1.radius, s2.center, s2.radius
    d = np.linalg.norm(c2 - c1, axis=-1)
    big = 0.5 * (d + r1 + r2)
    frac = np.where(d > 0, (big - r1) / np.where(d > 0, d, 1.0), 0.0)
    centre = c1 + (c2 - c1) * frac[..., None]
    one_in_two = d + r1 <= r2
    two_in_one = d + r2 <= r1
    centre = np.where(one_in_two[..., None], c2, np.where(two_in_one[..., None], c1, centre))
    radius = np.where(one_in_two, r2, np.where(two_in_one, r1, big))
    return Sphere(centre, radius)


def interval_ball(
    y0: np.ndarray,
    v0: np.ndarray,
    dy: float,
    dv: np.ndarray,
    a_max: np.ndarray,
    ta: np.ndarray,
    tb: np.ndarray,
) -> Sphere:
    """Sphere enclosing the reachable sets of every ``t`` in ``[ta, tb]``, ``0 <= ta <= tb``.

    It is the smallest sphere enclosing the balls at ``ta`` and ``tb`` (the paper's choice, whose
    proof the paper omits). Proof that it encloses every intermediate ball: write
    ``t = (1 - s) ta + s tb``, ``s`` in [0, 1]. The centre ``c(t) = y0 + v0 t`` is affine in ``s``
    and the radius ``r(t) = dy + dv t + a t^2 / 2`` is convex in ``s`` because ``a >= 0``. For any
    ball ``B(m, R)`` containing both end balls, ``phi(s) = |c(t) - m| + r(t)`` is convex (a norm of
    an affine map plus a convex function), so ``phi(s) <= max(phi(0), phi(1)) <= R``, i.e.
    ``B(c(t), r(t))`` lies in ``B(m, R)``. Any enclosing sphere of the two end balls is therefore
    sound, the smallest one included; a concave radius (a negative acceleration term) would break
    the argument, which is why the accelerations are validated ``>= 0``.
    """
    ra = reachable_ball(y0, v0, dy, dv, a_max, ta)
    rb = reachable_ball(y0, v0, dy, dv, a_max, tb)
    return enclosing_sphere(ra, rb)


class HumanOccupancy:
    """Occupancy of the configured body parts from one :class:`Measurement`.

    Parameters
    ----------
    config : ShieldConfig
        Model, error bounds, inflations.
    kind : {"reachable", "expected"}
        Maximum accelerations (formal verification) or expected ones (planning).

    Attributes
    ----------
    parts : tuple of BodyPart
        The model's parts; the last axis of :meth:`capsules` follows this order.
    joints : tuple of str
        Keypoints the model needs, in first-use order.
    accel : ndarray, shape (J,)
        Acceleration bound per joint.
    part_joints : ndarray of int, shape (P, 2)
        Indices into ``joints`` of each part's two joints.
    part_inflation : ndarray, shape (P,)
        Inflation radius per part.
    """

    def __init__(self, config: ShieldConfig, kind: Literal["reachable", "expected"] = "reachable"):
        self.config = config
        self.kind = kind
        acc = config.accelerations(kind)
        self.parts = config.parts
        joints: list[str] = []
        for part in self.parts:
            for j in part.joints:
                if j not in joints:
                    joints.append(j)
        self.joints: tuple[str, ...] = tuple(joints)
        self.accel = np.array([acc.of(KEYPOINT_CLASS[j]) for j in self.joints])
        self.part_joints = np.array(
            [[self.joints.index(j) for j in p.joints] for p in self.parts],
            dtype=np.int64,
        )
        self.part_inflation = np.array([getattr(config.inflation, p.inflation) for p in self.parts])
        self._rows: dict[tuple[str, ...], np.ndarray] = {}

    def rows(self, names: tuple[str, ...]) -> np.ndarray:
        """Rows of :attr:`joints` in a measurement with keypoints ``names`` (cached).

        Raises
        ------
        ConfigError
            If a keypoint the model needs is not measured.
        """
        rows = self._rows.get(names)
        if rows is None:
            missing = [j for j in self.joints if j not in names]
            if missing:
                raise ConfigError(
                    f"shield.model: {self.config.model!r} needs keypoints {missing} that the "
                    f"measurement lacks (measured: {list(names)}); use a motion that has them "
                    "or model: arm"
                )
            rows = np.array([names.index(j) for j in self.joints], dtype=np.int64)
            self._rows[names] = rows
        return rows

    def velocity_bound(self, diff_dt: float) -> np.ndarray:
        """Velocity error bound per joint (J,), m/s (``inf``: auto ``dv``, bad ``diff_dt``)."""
        dv = self.config.dv
        if dv != "auto":
            return np.full(len(self.joints), float(dv))
        if not (math.isfinite(diff_dt) and diff_dt > 0):
            return np.full(len(self.joints), np.inf)
        return np.array([velocity_error_bound(self.config.dy, a, diff_dt) for a in self.accel])

    def joint_state(self, measurement: Measurement) -> tuple[np.ndarray, np.ndarray, bool]:
        """Measured positions and velocities (J, 3) of :attr:`joints`; whether all are finite."""
        rows = self.rows(measurement.names)
        pos = np.asarray(measurement.pos, dtype=float)[rows]
        vel = np.asarray(measurement.vel, dtype=float)[rows]
        known = bool(np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)))
        return pos, vel, known

    @staticmethod
    def _times(ta: np.ndarray, tb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ta, tb = np.broadcast_arrays(np.asarray(ta, dtype=float), np.asarray(tb, dtype=float))
        if not (np.all(ta >= -1e-9) and np.all(tb >= ta)):
            raise ValueError(
                "occupancy intervals are counted from the measurement's stamp: need 0 <= ta <= tb"
            )
        return np.maximum(ta, 0.0), tb

    def joint_balls(self, measurement: Measurement, t: np.ndarray) -> Sphere:
        """Reachable ball of every joint at times ``t`` (...) after the stamp: batch (..., J)."""
        t, _ = self._times(t, t)
        pos, vel, _ = self.joint_state(measurement)
        dv = self.velocity_bound(measurement.diff_dt)
        return reachable_ball(pos, vel, self.config.dy, dv, self.accel, t[..., None])

    def joint_interval_balls(
        self, measurement: Measurement, ta: np.ndarray, tb: np.ndarray
    ) -> Sphere:
        """:func:`interval_ball` of every joint over ``[ta, tb]`` (...): batch (..., J)."""
        ta, tb = self._times(ta, tb)
        pos, vel, _ = self.joint_state(measurement)
        dv = self.velocity_bound(measurement.diff_dt)
        return interval_ball(pos, vel, self.config.dy, dv, self.accel, ta[..., None], tb[..., None])

    def capsules(self, measurement: Measurement, ta: np.ndarray, tb: np.ndarray) -> Capsule:
        """Body-part capsules over ``[ta, tb]`` s after the stamp: batch (..., P), parts last.

        Each part is the capsule between its joints' interval-sphere centres with radius the
        larger sphere radius plus the inflation: it contains the convex hull of the two spheres,
        hence every segment between possible joint positions, inflated. If any needed keypoint
        is NaN (human unknown), or ``dv`` is auto and ``diff_dt`` is not positive, every capsule
        is "everything": radius ``inf``.
        """
        ta, tb = self._times(ta, tb)
        _, _, known = self.joint_state(measurement)
        shape = ta.shape + (len(self.parts),)
        if not known or not np.all(np.isfinite(self.velocity_bound(measurement.diff_dt))):
            zero = np.zeros(shape + (3,))
            return Capsule(zero, zero, np.full(shape, np.inf))
        balls = self.joint_interval_balls(measurement, ta, tb)
        ia, ib = self.part_joints[:, 0], self.part_joints[:, 1]
        radius = np.maximum(balls.radius[..., ia], balls.radius[..., ib]) + self.part_inflation
        return Capsule(balls.center[..., ia, :], balls.center[..., ib, :], radius)


# --------------------------------------------------------------------------------------------
# Robot occupancy and the fail-safe stop


def robot_capsule(
    s0: np.ndarray, v0: np.ndarray, a: np.ndarray, t: float, radius: float
) -> Capsule:
    """Capsule enclosing a sphere of ``radius`` under constant acceleration ``a`` for ``t`` s.

    Paper Prop. 1.

    The centre moves on ``s(tau) = s0 + v0 tau + a tau^2 / 2``; it deviates from the chord
    ``s(0) s(t)`` by ``|a| tau (t - tau) / 2 <= |a| t^2 / 8``. Batched over (..., 3).
    """
    s0, v0, a = (np.asarray(z, dtype=float) for z in (s0, v0, a))
    s1 = s0 + v0 * t + 0.5 * a * t * t
    return Capsule(s0, s1, radius + np.linalg.norm(a, axis=-1) * t * t / 8.0)


def fail_safe_stop(
    v: np.ndarray, a_brake: float, dt: float, max_steps: int = MAX_STOP_STEPS
) -> np.ndarray:
    """Inputs (m, 3) of the fail-safe stop from velocity ``v`` (the position plays no part).

    Each control step of length ``dt`` applies the constant deceleration ``a_brake`` along
    ``-v/|v|``; the last one applies ``-v_last / dt`` (magnitude ``<= a_brake``) so that the robot
    ends at rest. The path is a straight line along ``v``. The number of steps is the least one,
    ``ceil(|v| / (a_brake dt))``, counted with a relative slack of 1e-12 so that rounding never adds
    a near-empty step; the price is a residual speed of at most 1e-12 ``|v|`` when the last step is
    capped at ``a_brake``, the order of the rounding of integrating the steps anyway. A robot at
    rest needs no input: shape (0, 3).

    Raises
    ------
    ValueError
        On non-positive ``a_brake``/``dt``, a non-finite ``v``, or a stop longer than ``max_steps``.
    """
    v = np.asarray(v, dtype=float).reshape(3)
    if not (a_brake > 0 and dt > 0 and np.all(np.isfinite(v))):
        raise ValueError(f"need a_brake > 0, dt > 0 and a finite v; got {a_brake}, {dt}, {v}")
    speed = _norm(v)
    if speed == 0.0:
        return np.zeros((0, 3))
    m = stop_steps(speed, a_brake, dt)
    if m > max_steps:
        raise ValueError(f"stopping from {speed} m/s takes {m} > {max_steps} steps")
    mags = np.full(m, float(a_brake))
    mags[-1] = min((speed - (m - 1) * a_brake * dt) / dt, a_brake)
    return -mags[:, None] * (v / speed)


def _norm(v: np.ndarray) -> float:
    # Scaled so that a tiny nonzero velocity (1e-200) does not underflow to 0, i.e. to "at rest".
    m = float(np.max(np.abs(v)))
    return m * float(np.linalg.norm(v / m)) if 0.0 < m < 1e150 else float(np.linalg.norm(v))


def stop_steps(speed: float, a_brake: float, dt: float) -> int:
    """Number of control steps of :func:`fail_safe_stop` from ``speed > 0`` (huge if inf)."""
    q = speed / (a_brake * dt)
    return max(1, math.ceil(q * (1.0 - 1e-12))) if math.isfinite(q) else 2**62


def rollout(
    x: np.ndarray, v: np.ndarray, inputs: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """States of the double integrator under piecewise-constant ``inputs`` (m, 3).

    Returns positions and velocities, shape (m + 1, 3), at the step boundaries.
    """
    inputs = np.asarray(inputs, dtype=float).reshape(-1, 3)
    xs = [np.asarray(x, dtype=float).reshape(3)]
    vs = [np.asarray(v, dtype=float).reshape(3)]
    for u in inputs:
        xs.append(xs[-1] + vs[-1] * dt + 0.5 * u * dt * dt)
        vs.append(vs[-1] + u * dt)
    return np.array(xs), np.array(vs)


def plan_capsules(
    x: np.ndarray, v: np.ndarray, inputs: np.ndarray, dt: float, radius: float
) -> Capsule:
    """Prop.-1 capsules (m,) of an EE sphere following piecewise-constant ``inputs`` (m, 3)."""
    inputs = np.asarray(inputs, dtype=float).reshape(-1, 3)
    xs, vs = rollout(x, v, inputs, dt)
    return robot_capsule(xs[:-1], vs[:-1], inputs, dt, radius)
