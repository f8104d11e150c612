"""Human occupancy (paper Sec. III-A); pure numpy.

A keypoint measured at ``y0`` with velocity ``v0`` lies, ``t >= 0`` seconds after the
measurement's stamp, in the ball ``B(y0 + v0 t, dy + dv t + a t^2 / 2)`` (:func:`reachable_ball`).
Over an interval ``[ta, tb]`` it lies in the smallest sphere enclosing the balls at ``ta`` and
``tb`` (:func:`interval_ball`, soundness proof there). A body part between two joints lies in the
capsule over the two joints' interval spheres, inflated by the part's radius
(:class:`HumanOccupancy`). Reachable occupancy uses maximum accelerations, expected occupancy the
expected ones. Times are always counted from the measurement's stamp, so a stale measurement gives
larger sets.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from safeshield_env.errors import ConfigError
from safeshield_env.geometry import Capsule, Sphere
from safeshield_env.human.motion import KEYPOINT_CLASS
from safeshield_env.human.sensor import Measurement, velocity_error_bound
from safeshield_env.shield.config import ShieldConfig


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
