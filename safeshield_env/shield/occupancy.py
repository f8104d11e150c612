"""Human occupancy: where a measured keypoint can be ``t`` seconds later; pure numpy.

Three models, each a sound set under its own bounds (docs: Concepts, "The sets"), for a keypoint
measured at ``y0`` (error ``<= dy``) with velocity ``v0`` (error ``<= dv``):

``acceleration`` (the paper, Sec. III-A)
    ``|a| <= a_max``: the ball ``B(y0 + v0 t, dy + dv t + a_max t^2 / 2)``
    ([`reachable_ball`][safeshield_env.shield.occupancy.reachable_ball]).
``velocity`` (SaRA)
    ``|v| <= v_max``: the ball ``B(y0, dy + v_max t)``; needs no velocity estimate.
``combined`` (SaRA)
    both: starting at most at ``s0 = min(|v0| + dv, v_max)``, the keypoint accelerates at most
    at ``a_max`` until ``v_max``: ``B(y0, dy + D(t))`` with ``D`` the distance covered
    ([`combined_distance`][safeshield_env.shield.occupancy.combined_distance]).

Over an interval ``[ta, tb]`` each model's sets are enclosed by one sphere
([`interval_ball`][safeshield_env.shield.occupancy.interval_ball] for the acceleration model, the
ball at ``tb`` for the two centred ones; proofs there). A body part between two joints lies in the
capsule over its joints' interval spheres, inflated by the part's radius
([`HumanOccupancy`][safeshield_env.shield.occupancy.HumanOccupancy]). Reachable occupancy uses the
maximum bounds, expected occupancy (for planning, acceleration model only) the expected
accelerations. Times are always counted from the measurement's stamp, so a stale measurement gives
larger sets.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from safeshield_env.errors import ConfigError
from safeshield_env.geometry import Capsule, Sphere
from safeshield_env.human.motion import keypoint_class
from safeshield_env.human.sensor import Measurement, velocity_error_bound
from safeshield_env.shield.config import HUMAN_MODELS, NEEDS_SPEED, ShieldConfig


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


def velocity_ball(y0: np.ndarray, dy: float, v_max: np.ndarray, t: np.ndarray) -> Sphere:
    """Velocity model: the ball ``B(y0, dy + v_max t)`` (broadcasts like
    [`reachable_ball`][safeshield_env.shield.occupancy.reachable_ball]).

    Sound because the keypoint was within ``dy`` of ``y0`` at the stamp and has covered at most
    ``v_max t`` since. The radius grows with ``t`` and the centre is fixed, so the ball at ``tb``
    contains every ball of ``[ta, tb]``: that ball is the interval's set.
    """
    radius = dy + np.asarray(v_max, dtype=float) * np.asarray(t, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    radius = np.broadcast_to(radius, np.broadcast_shapes(radius.shape, y0.shape[:-1]))
    return Sphere(np.broadcast_to(y0, radius.shape + (3,)), radius)


def combined_distance(s0: np.ndarray, a_max: np.ndarray, v_max: np.ndarray, t: np.ndarray):
    """Farthest a point starting at speed ``<= s0`` (``<= v_max``) gets in ``t`` s when it
    accelerates at ``<= a_max`` and never exceeds ``v_max``: ``s0 t + a t^2 / 2`` until it reaches
    ``v_max`` at ``t* = (v_max - s0) / a``, then ``v_max`` more per second.

    Its speed at ``tau`` is at most ``min(s0 + a tau, v_max)``, whose integral this is; the
    integrand does not decrease, so the distance is convex and increasing in ``t``, and with a
    fixed centre the ball at ``tb`` contains every ball of ``[ta, tb]``.
    """
    s0, a, v, t = np.broadcast_arrays(*(np.asarray(z, dtype=float) for z in (s0, a_max, v_max, t)))
    s0 = np.minimum(s0, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_star = np.where(a > 0, (v - s0) / np.where(a > 0, a, 1.0), np.inf)
    ramp = np.minimum(t, t_star)
    return s0 * ramp + 0.5 * a * ramp * ramp + v * np.maximum(t - t_star, 0.0)


class HumanOccupancy:
    """Occupancy of the configured body parts from one ``Measurement``.

    Parameters
    ----------
    config : ShieldConfig
        Parts, models, error bounds, bounds, inflations.
    kind : {"reachable", "expected"}
        Maximum bounds (formal verification) or expected accelerations (planning; the
        acceleration model only).

    Attributes
    ----------
    parts : tuple of BodyPart
        The model's parts; the last axis of
        [`capsules`][safeshield_env.shield.occupancy.HumanOccupancy.capsules] follows this order.
    joints : tuple of str
        Keypoints the model needs, in first-use order.
    accel : ndarray, shape (J,)
        Acceleration bound per joint.
    speed : ndarray, shape (J,)
        Speed bound per joint (``inf`` without ``max_speed``).
    part_joints : ndarray of int, shape (P, 2)
        Indices into ``joints`` of each part's two joints.
    part_inflation : ndarray, shape (P,)
        Inflation radius per part.
    part_models : ndarray of bool, shape (P, M)
        Which of ``safeshield_env.shield.config.HUMAN_MODELS`` each part uses.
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
        self.accel = np.array([acc.of(str(keypoint_class(j))) for j in self.joints])
        vmax = config.max_speed
        self.speed = np.array(
            [np.inf if vmax is None else vmax.of(str(keypoint_class(j))) for j in self.joints]
        )
        self.part_joints = np.array(
            [[self.joints.index(j) for j in p.joints] for p in self.parts],
            dtype=np.int64,
        )
        self.part_inflation = np.array([getattr(config.inflation, p.inflation) for p in self.parts])
        models = (
            config.part_models() if kind == "reachable" else [("acceleration",)] * len(self.parts)
        )
        self.part_models = np.array([[m in ms for m in HUMAN_MODELS] for ms in models])
        self._rows: dict[tuple[str, ...], np.ndarray] = {}

    def rows(self, names: tuple[str, ...]) -> np.ndarray:
        """Rows of ``joints`` in a measurement with keypoints ``names`` (cached).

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
        """Measured positions and velocities (J, 3) of ``joints``; whether all are finite."""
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

    def _model(self, model: str) -> str:
        if model not in HUMAN_MODELS:
            raise ValueError(f"unknown human model {model!r}; known: {list(HUMAN_MODELS)}")
        if model in NEEDS_SPEED and not np.all(np.isfinite(self.speed)):
            raise ValueError(f"the {model!r} model needs shield.max_speed")
        if self.kind == "expected" and model != "acceleration":
            raise ValueError("the expected occupancy has the acceleration model only")
        return model

    def joint_balls(
        self, measurement: Measurement, t: np.ndarray, model: str = "acceleration"
    ) -> Sphere:
        """Every joint's set at times ``t`` (...) after the stamp under ``model``: (..., J)."""
        t, _ = self._times(t, t)
        return self._balls(measurement, t[..., None], self._model(model))

    def _balls(self, measurement: Measurement, t: np.ndarray, model: str) -> Sphere:
        pos, vel, _ = self.joint_state(measurement)
        dy = self.config.dy
        if model == "velocity":
            return velocity_ball(pos, dy, self.speed, t)
        dv = self.velocity_bound(measurement.diff_dt)
        if model == "acceleration":
            return reachable_ball(pos, vel, dy, dv, self.accel, t)
        s0 = np.linalg.norm(vel, axis=-1) + dv
        dist = combined_distance(s0, self.accel, self.speed, t)
        return Sphere(np.broadcast_to(pos, dist.shape + (3,)), dy + dist)

    def joint_interval_balls(
        self, measurement: Measurement, ta: np.ndarray, tb: np.ndarray, model: str = "acceleration"
    ) -> Sphere:
        """One sphere per joint enclosing its sets over ``[ta, tb]`` (...) under ``model``:
        [`interval_ball`][safeshield_env.shield.occupancy.interval_ball] for the acceleration model,
        the ball at ``tb`` for the centred ones; batch (..., J)."""
        ta, tb = self._times(ta, tb)
        model = self._model(model)
        if model != "acceleration":
            return self._balls(measurement, tb[..., None], model)
        pos, vel, _ = self.joint_state(measurement)
        dv = self.velocity_bound(measurement.diff_dt)
        return interval_ball(pos, vel, self.config.dy, dv, self.accel, ta[..., None], tb[..., None])

    def capsules(
        self, measurement: Measurement, ta: np.ndarray, tb: np.ndarray, model: str = "acceleration"
    ) -> Capsule:
        """Body-part capsules over ``[ta, tb]`` s after the stamp under ``model``: batch
        (..., P), parts last.

        Each part is the capsule between its joints' interval-sphere centres with radius the
        larger sphere radius plus the inflation: it contains the convex hull of the two spheres,
        hence every segment between possible joint positions, inflated. If a keypoint the model
        needs is NaN (human unknown: positions for every model, velocities for the acceleration
        and combined ones), or ``dv`` is auto and ``diff_dt`` is not positive, every capsule is
        "everything": radius ``inf``.
        """
        ta, tb = self._times(ta, tb)
        model = self._model(model)
        pos, vel, _ = self.joint_state(measurement)
        shape = ta.shape + (len(self.parts),)
        known = bool(np.all(np.isfinite(pos)))
        if model != "velocity":
            known = known and bool(np.all(np.isfinite(vel)))
            known = known and bool(np.all(np.isfinite(self.velocity_bound(measurement.diff_dt))))
        if not known:
            zero = np.zeros(shape + (3,))
            return Capsule(zero, zero, np.full(shape, np.inf))
        balls = self.joint_interval_balls(measurement, ta, tb, model)
        ia, ib = self.part_joints[:, 0], self.part_joints[:, 1]
        radius = np.maximum(balls.radius[..., ia], balls.radius[..., ib]) + self.part_inflation
        return Capsule(balls.center[..., ia, :], balls.center[..., ib, :], radius)

    def model_capsules(
        self, measurement: Measurement, ta: np.ndarray, tb: np.ndarray
    ) -> dict[str, Capsule]:
        """[`capsules`][safeshield_env.shield.occupancy.HumanOccupancy.capsules] of every model some
        part uses; a part avoids the robot when the robot misses the capsule of at least one of
        *its* models (``part_models``)."""
        used = [m for i, m in enumerate(HUMAN_MODELS) if self.part_models[:, i].any()]
        return {m: self.capsules(measurement, ta, tb, m) for m in used}
