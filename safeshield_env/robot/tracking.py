"""The arm's tracking error under ``control: dynamic``: its bound, what it costs the shield, and
the online check that it holds.

Under ``control: dynamic`` the simulated arm is driven by joint torques
(``safeshield_env.sim.arm.Arm.track``) along the joint path the shield verified (the
controller's, interpolated per physics step as ``control: kinematic`` sets it), so it is near
the path, not on it. The guarantee then rests on two measured numbers of
[`RobotConfig`][safeshield_env.robot.config.RobotConfig]:

``tracking_bound`` (m)
    How far any link capsule's axis end is from its place on the path, at every physics step
    ([`link_displacement`][safeshield_env.robot.tracking.link_displacement]). A link moves rigidly,
    so every point of its capsule's axis (an affine combination of the ends) is then within the
    bound of its place too, and every link capsule inflated by it
    ([`inflated`][safeshield_env.robot.tracking.inflated]) holds the real link. (The joint-space
    error ``max_i |q_i - q_ref,i|`` is measured and reported beside it; bounding it instead would
    cost ``sum_i rho_ji`` times more, 4 m/rad on the Panda: the wrist joints' errors barely
    move the links.)
``settle_time`` (s)
    After the commanded path comes to rest (the end of every fail-safe stop), the arm may move
    for this long, within the bound, and is still afterwards (joint speeds below the contact
    monitor's threshold). The shield checks the rest pose's inflated capsules against the human
    over this settle interval too.

[`TrackingMonitor`][safeshield_env.robot.tracking.TrackingMonitor] checks both at every physics
step; when either fails, the guarantee is void: the env flags the step
(``info["tracking_bound_exceeded"]``) and warns with
[`TrackingBoundExceeded`][safeshield_env.robot.tracking.TrackingBoundExceeded].
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from safeshield_env.jit import jit
from safeshield_env.robot.kinematics import fk_frames
from safeshield_env.robot.model import RobotModel


class TrackingOutsideEnvelope(UserWarning):
    """The arm is configured, or was seen, outside what its tracking bound was measured for
    (``safeshield_env.robot.config.TrackingEnvelope``): the shield's figures may not hold."""


class TrackingBoundExceeded(UserWarning):
    """The simulated arm left its tracking bound (or moved after the settle time): the shield's
    guarantee does not hold for that step."""


def link_displacement(
    model: RobotModel, q: np.ndarray, q_ref: np.ndarray, scratch: np.ndarray | None = None
) -> float:
    """Largest distance (m) of any link capsule's axis end at joints ``q`` from the same end at
    ``q_ref``: the task-space tracking error (every axis point moves at most this far).
    ``scratch``: ``(2, n + 1, 3, 4)`` frames, allocated per call when None."""
    if scratch is None:
        scratch = np.empty((2, model.dof + 1, 3, 4))
    jp, jr = model.chain_arrays.jp, model.chain_arrays.jr
    caps = model.capsule_arrays
    return _end_displacement(
        np.ascontiguousarray(q, dtype=float),
        np.ascontiguousarray(q_ref, dtype=float),
        jp, jr, caps.frame, caps.a, caps.b, scratch,
    )  # fmt: skip


@jit
def _end_displacement(q, q_ref, jp, jr, frame, cap_a, cap_b, scratch):
    fa, fb = scratch[0], scratch[1]
    fk_frames(q, jp, jr, fa)
    fk_frames(q_ref, jp, jr, fb)
    worst = 0.0
    for j in range(frame.shape[0]):
        f = frame[j]
        for pts in (cap_a, cap_b):
            d2 = 0.0
            for i in range(3):
                da = fa[f, i, 3] - fb[f, i, 3]
                for c in range(3):
                    da += (fa[f, i, c] - fb[f, i, c]) * pts[j, c]
                d2 += da * da
            worst = max(worst, d2)
    return math.sqrt(worst)


def inflated(model: RobotModel, bound: float) -> RobotModel:
    """``model`` with every link capsule's radius grown by ``bound`` (m) (the same object when
    ``bound`` is 0: kinematic control needs no inflation)."""
    if bound == 0.0:
        return model
    caps = model.capsule_arrays
    caps = caps._replace(radius=caps.radius + float(bound))
    return dataclasses.replace(model, capsule_arrays=caps)


class TrackingMonitor:
    """The online check of one episode: the joint error against ``bound`` at every physics step,
    and stillness once the commanded path has rested for ``settle_time``.

    Parameters
    ----------
    model : RobotModel
        The arm (its link capsules).
    bound : float
        Tracking bound (m, [`link_displacement`][safeshield_env.robot.tracking.link_displacement]).
    settle_time : float
        Settle interval (s) after the commanded path comes to rest.
    still_speed : float
        Joint speed (rad/s) at or below which the arm counts as still (the contact monitor's).
    """

    def __init__(self, model: RobotModel, bound: float, settle_time: float, still_speed: float):
        self.model = model
        self._scratch = np.empty((2, model.dof + 1, 3, 4))
        self.bound = float(bound)
        self.settle_time = float(settle_time)
        self.still_speed = float(still_speed)
        #: Largest link displacement (m) since ``reset`` and in the current control step.
        self.max_error = 0.0
        self.step_error = 0.0
        #: Largest joint error ``max_i |q_i - q_ref,i|`` (rad) in the current control step.
        self.step_joint_error = 0.0
        #: Longest time (s) the commanded path had been at rest at a physics step of the current
        #: control step where the arm still moved (faster than ``still_speed``); 0 if none.
        self.step_rest_motion = 0.0
        #: Physics steps on which a check failed since ``reset``.
        self.violations = 0
        #: Whether a check failed in the current control step.
        self.step_exceeded = False
        self._rest_for = np.inf
        #: The arm's largest joint speed (rad/s) at the last ``check``.
        self.speed = 0.0
        self._jp, self._jr = model.chain_arrays.jp, model.chain_arrays.jr

    def reset(self) -> None:
        """A new episode (the arm placed at rest on its path)."""
        self.max_error = self.step_error = self.step_joint_error = 0.0
        self.step_rest_motion = 0.0
        self.violations = 0
        self.step_exceeded = False
        self._rest_for = np.inf

    def begin_step(self) -> None:
        """A new control step: ``step_error`` and ``step_exceeded`` restart."""
        self.step_error = self.step_joint_error = self.step_rest_motion = 0.0
        self.step_exceeded = False

    def check(self, q_ref: np.ndarray, q: np.ndarray, qdot: np.ndarray, rest: bool, h: float):
        """One physics step of length ``h``: the arm at ``q``, ``qdot`` against the path point
        ``q_ref``; ``rest`` whether the commanded path is at rest over it. Returns whether
        both checks hold; ``speed`` is then the arm's largest joint speed (rad/s)."""
        caps = self.model.capsule_arrays
        joint_err, err, self.speed = _errors(
            q, q_ref, qdot, self._jp, self._jr, caps.frame, caps.a, caps.b, self._scratch
        )
        self.step_joint_error = max(self.step_joint_error, joint_err)
        self.step_error = max(self.step_error, err)
        self.max_error = max(self.max_error, err)
        self._rest_for = self._rest_for + h if rest else 0.0
        ok = err <= self.bound
        if self.speed > self.still_speed and self._rest_for > self.step_rest_motion:
            self.step_rest_motion = self._rest_for  # inf: at rest since the episode began
        if self._rest_for > self.settle_time + 1e-12:
            ok = ok and self.speed <= self.still_speed
        if not ok:
            self.violations += 1
            self.step_exceeded = True
        return ok


@jit
def _errors(q, q_ref, qdot, jp, jr, frame, cap_a, cap_b, scratch):
    """[`TrackingMonitor.check`][safeshield_env.robot.tracking.TrackingMonitor.check]'s three
    figures in one compiled call: the joint error ``max |q - q_ref|``, the link displacement and the
    largest joint speed ``max |qdot|``."""
    joint_err = 0.0
    speed = 0.0
    for i in range(q.shape[0]):  # as numpy's max: a NaN stays
        d, v = abs(q[i] - q_ref[i]), abs(qdot[i])
        if d > joint_err or d != d:
            joint_err = d
        if v > speed or v != v:
            speed = v
    return joint_err, _end_displacement(q, q_ref, jp, jr, frame, cap_a, cap_b, scratch), speed
