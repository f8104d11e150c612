"""The robot in the simulation executes its own command (panda-gym's split): an EE input
becomes the controller's joint path over one control step, which the arm follows at every
physics substep, exactly (``control: kinematic``) or under torque control with the tracking
bound checked at every physics step (``control: dynamic``; the torque loop follows a
velocity-continuous reference near the path, ``reference_ramp``, that stops on it where it
comes to rest, ``stop_profile``; the check compares the arm with the verified path itself, so
the reference's own deviation is inside the measured bound)."""

from __future__ import annotations

import itertools
import warnings
from fractions import Fraction
from typing import Any, NamedTuple, Protocol

import numpy as np

from safeshield_env.robot.command import REST_SPEED, ActionMap, DoubleIntegrator, ExactInput
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.tracking import TrackingBoundExceeded, TrackingMonitor
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.simulation import Simulation

#: Joint speed (rad/s) above which the robot counts as moving for the contact monitor (about
#: 1 mm/s at the links' ~1 m reach). Kinematic control moves the joints only while the command
#: does, so there the arm is either exactly still or moving.
MOVING_JOINT_SPEED = 1e-3


class ReferenceRamp(NamedTuple):
    """Per physics step ``s`` of a control step (arrays ``(substeps,)``), the torque loop's
    reference at the step's start as multiples of the path's velocity jumps at this control
    step's start (``*_now``) and the previous one's (``*_prev``): position offset from the path
    (m per rad/s), velocity minus the path's, acceleration (``reference_ramp``)."""

    offset_now: np.ndarray
    offset_prev: np.ndarray
    vel_now: np.ndarray
    vel_prev: np.ndarray
    acc_now: np.ndarray
    acc_prev: np.ndarray


def reference_ramp(substeps: int, h: float) -> ReferenceRamp:
    """The velocity-continuous reference of ``control: dynamic``'s torque loop.

    The verified joint path is straight within each control step, so its velocity jumps by
    ``dv`` at every control-step boundary; made in one physics step, the jump needs ``substeps``
    times the acceleration of the path's own average, and the torque saturates. The reference
    instead spreads each jump over two control steps: a constant acceleration of
    ``(3n - 1) / (2 n^2) dv / h`` over the ``n`` physics steps of the first (the velocity
    overshoots ``v + dv`` by ``(n - 1) / (2n) dv``), ``-(n - 1) / (2 n^2) dv / h`` over the
    next, which takes the overshoot back. Per physics step the two phases add to ``dv / (n h)``
    (a path of constant acceleration gets exactly that acceleration), and the first moment of
    the profile is 0, so the reference rejoins the path after the two steps (in between its
    position is within ``(34/32) h |dv|`` of the path at 4 substeps, ~1 mm at a link for a
    full-acceleration reversal: part of the measured tracking bound, since the arm is checked
    against the path, not the reference). The peak acceleration for one jump is ``(3n - 1) /
    (2n)`` times the path's average (1.375 at 4 substeps, against 4 made at once), which took
    the Panda's saturated physics steps from 17% to 1% (``benchmarks/tracking_bound.py``); the
    rest is where the path's own average acceleration needs more torque than the arm has
    (raised, folding poses near the workspace's corners). With ``substeps = 1`` it is the path
    itself (the jump made at once)."""
    n = substeps
    f = [Fraction(3 * n - 1, 2 * n * n)] * n + [Fraction(-(n - 1), 2 * n * n)] * n
    big_f = list(itertools.accumulate(f))  # velocity reached: fraction of dv after each step
    e = list(itertools.accumulate(x - 1 for x in big_f))  # position offset / (h dv)
    assert big_f[-1] == 1 and e[-1] == 0
    e_m1 = [Fraction(0)] + e  # offset at the start of step s (index s)
    f_m1 = [Fraction(0)] + big_f  # velocity fraction at the start of step s
    arr = lambda xs: np.array([float(x) for x in xs])  # noqa: E731
    return ReferenceRamp(
        offset_now=h * arr(e_m1[:n]),
        offset_prev=h * arr(e_m1[n : 2 * n]),
        vel_now=arr(x - 1 for x in f_m1[:n]),
        vel_prev=arr(x - 1 for x in f_m1[n : 2 * n]),
        acc_now=arr(f[:n]) / h,
        acc_prev=arr(f[n:]) / h,
    )


#: Joint speed (rad/s) below which a resting arm counts as stopped by ``SimRobot._stop`` (a
#: tenth of ``MOVING_JOINT_SPEED``); faster at a resting step's end, the next stops it again from
#: its measured state.
SETTLED_JOINT_SPEED = 1e-4

#: Share of the effort limits the reference's own torque may use when it stops the arm on a
#: resting path (``SimRobot._stop``: the least number of physics steps within it). The stop
#: starts from the arm's measured state, so the feedback has no error to correct: the whole
#: limit is the reference's (0.9 when the stop started from the ramp's reference).
STOP_TORQUE_SHARE = 1.0


def stop_profile(r0, w0, rest, h: float, m: int, n: int) -> tuple[np.ndarray, ...]:
    """A reference from position ``r0`` and velocity ``w0`` (arrays) to ``rest`` at rest after
    ``m`` of the ``n`` physics steps of length ``h`` (semi-implicit, as the arm integrates:
    ``w' = w + h a``, ``r' = r + h w'``), with accelerations linear in the step index
    (``a_j = alpha + beta j``: the two end conditions fix both), then held at ``rest``.
    Returns ``(ref, vel, acc)`` ``(n, dof)`` at every physics step's start."""
    j = np.arange(m)
    # sum_j a_j = -w0 / h;  h m w0 + h^2 sum_j a_j (m - j) = rest - r0
    mat = np.array([[m, j.sum()], [(m - j).sum(), (j * (m - j)).sum()]], dtype=float)
    rhs = np.stack([-w0 / h, (rest - r0 - h * m * w0) / (h * h)])
    alpha, beta = np.linalg.solve(mat, rhs)
    acc = np.zeros((n, len(r0)))
    acc[:m] = alpha + beta * j[:, None]
    vel, ref = np.empty_like(acc), np.empty_like(acc)
    w, q = np.asarray(w0, dtype=float), np.asarray(r0, dtype=float)
    for k in range(n):
        vel[k], ref[k] = w, q
        w = w + h * acc[k] if k < m - 1 else np.zeros_like(w)  # exactly at rest after m
        q = q + h * w if k < m - 1 else np.asarray(rest, dtype=float)  # exactly on the path
    return ref, vel, acc


class SubstepObserver(Protocol):
    """What looks at the scene after every physics substep (the contact monitor)."""

    def substep(self, i: int, moving: bool, q: np.ndarray | None = None) -> None:
        """Substep ``i`` (1 to n) has run; ``moving``: whether the arm moves in it; ``q``:
        the arm's joints after it (the path's, or the physics' under ``control: dynamic``)."""
        ...


class SimRobot:
    """The arm, its commanded EE state and how it executes a command.

    Parameters
    ----------
    sim : Simulation
        The scene.
    config : RobotConfig
        Which robot, limits, substeps, control mode.
    model : RobotModel
        Its kinematics and controller (the shield predicts the arm with the same).
    dt : float
        Control period (s).
    """

    def __init__(self, sim: Simulation, config: RobotConfig, model: RobotModel, dt: float):
        self.config, self.model, self.dt = config, model, dt
        self.arm = Arm(sim, config, model)
        #: The commanded EE motion (what the shield verifies).
        self.integrator = DoubleIntegrator(dt)
        self.actions = ActionMap(dt, config.a_max, config.v_max, self.arm.workspace)
        #: The online check of ``control: dynamic``'s tracking bound and settle time.
        self.tracking = TrackingMonitor(model, *config.tracking(), MOVING_JOINT_SPEED)
        n = config.substeps
        self._h = dt / n
        self._fractions = np.arange(n + 1) / n  # where each substep ends on the step's path
        self._kinematic = config.control == "kinematic"
        self._qdot_ref = np.zeros(model.dof)  # the path's joint velocity
        self._dv_prev = np.zeros(model.dof)  # the path's last velocity jump
        self._ramp = reference_ramp(n, self._h)
        self._bound_warned = False
        #: Whether the arm may still move from its last motion (the first resting step then
        #: stops it from its measured state, ``_stop``).
        self._settling = False

    def reset(self, start: np.ndarray) -> None:
        """At rest with the EE at ``start``."""
        self.arm.reset(start)
        self.tracking.reset()
        self._qdot_ref = np.zeros(self.model.dof)
        self._dv_prev = np.zeros(self.model.dof)
        self._bound_warned = False
        self._settling = False
        self.integrator.reset(start)

    def input_from_action(self, action: Any) -> np.ndarray:
        """The EE input (m/s^2) that ``execute`` applies for ``action``: an
        [`ExactInput`][safeshield_env.robot.command.ExactInput]'s own, else scaled and saturated."""
        if isinstance(action, ExactInput) and action.input is not None:
            return action.input
        return self.actions.input(self.integrator.x, self.integrator.v, action)

    def execute(self, u: np.ndarray, time: float, observer: SubstepObserver) -> None:
        """One control step under the input ``u`` from env ``time``: one controller step, the
        joints along the straight line to its result over the substeps, ``observer`` told
        after each; then the commanded state advances."""
        q_prev = self.arm.q
        # Commanded to stay at rest: the joints stay exactly where they are (the shield's plans
        # end at rest, and a robot at rest is safe by definition).
        # (np.count_nonzero: ndarray.any costs 1.3 us a call, this 0.2)
        hold = not (np.count_nonzero(u) or np.count_nonzero(self.integrator.v))
        if hold:
            q_end, qdot = q_prev, np.zeros(len(q_prev))
            stops = False
        else:
            # One controller step per control step (the shield predicts exactly this).
            x_next, v_next = self.integrator.at(u, self.dt)
            q_end = self.model.controller.step(q_prev, x_next)
            qdot = (q_end - q_prev) / self.dt
            # the commanded motion comes to rest at this step's end (a stop's last step: the
            # integrator zeroes a speed below REST_SPEED, DoubleIntegrator.step)
            stops = float(v_next @ v_next) < REST_SPEED * REST_SPEED
        path = q_prev + (q_end - q_prev) * self._fractions[:, None]
        path[-1] = q_end
        if self._kinematic:
            self._follow(path, qdot, hold, bool(np.count_nonzero(q_end != q_prev)), observer)
        else:
            self._track(path, qdot, hold, time, observer, stops)
        self.arm.q = q_end
        self.integrator.step(u)

    def _follow(self, path, qdot, hold: bool, moving: bool, observer: SubstepObserver) -> None:
        """``control: kinematic``: the joints set on the path (once when holding)."""
        for i in range(1, len(path)):
            if not hold or i == 1:
                self.arm.drive(path[i], qdot)
            observer.substep(i, moving, path[i])

    def _track(
        self, path, qdot, hold: bool, time: float, observer: SubstepObserver, stops: bool = False
    ) -> None:
        """``control: dynamic``: torques toward the smoothed reference (``reference_ramp``) at
        every physics step, the arm checked against the verified path itself. The law gets the
        reference's velocity at each physics step's start (earlier the step's new velocity from
        the first physics step on, so its velocity term asked for the jump once more on top of
        the feed-forward that made it).

        Where the commanded motion comes to rest (``stops``: the last step of a stop, after
        which the path rests or starts again from rest), the reference brings the arm from its
        measured state to the step's end point at rest exactly at the step's end
        (``stop_profile`` over all ``substeps``, ``_stop_at_end``), so that it is still where
        the path rests; on the first resting step the same from wherever the arm then is
        (``_stop``)."""
        self.tracking.begin_step()
        v_prev, dv_prev = self._qdot_ref, self._dv_prev
        dv = qdot - v_prev
        self._qdot_ref, self._dv_prev = qdot, dv
        r = self._ramp
        planned = None
        if hold:
            # the path rests: the arm stops on it from its measured state after as few physics
            # steps as its torque allows (deadbeat: zero velocity and zero error), not along the
            # ramp (which would keep it moving for two control steps: the settle time the shield
            # must allow after every stop)
            planned = self._stop(path[0], v_prev, dv_prev, r)
            self._dv_prev = np.zeros_like(dv)  # the jump is made: the reference rests
        elif stops:
            planned = self._stop_at_end(path[-1])
            if planned is not None:
                # the reference ends on the path at rest: the next step starts from rest there
                self._qdot_ref, self._dv_prev = np.zeros_like(dv), np.zeros_like(dv)
                self._settling = True
        if planned is not None:
            ref, vel, acc = planned
        else:
            ref = path[:-1] + r.offset_now[:, None] * dv + r.offset_prev[:, None] * dv_prev
            ref = ref.tolist()
            vel = (qdot + r.vel_now[:, None] * dv + r.vel_prev[:, None] * dv_prev).tolist()
            acc = (r.acc_now[:, None] * dv + r.acc_prev[:, None] * dv_prev).tolist()
            self._settling = True
        for i in range(1, len(path)):
            self.arm.track(ref[i - 1], vel[i - 1], acc[i - 1])
            self.arm.step_physics()
            q, qd = self.arm.joint_state()
            if not self.tracking.check(path[i], q, qd, hold, self._h):
                self._warn_bound(time)
            observer.substep(i, self.tracking.speed > MOVING_JOINT_SPEED, q)
        if hold and self.tracking.speed > SETTLED_JOINT_SPEED:
            self._settling = True  # not stopped yet (torque-limited): stop it from here again

    def _stop_at_end(self, end) -> tuple | None:
        """The reference over the last step of a stop: from the arm's measured state to ``end``
        at rest after all ``substeps`` (``stop_profile``; where that asks more than the effort
        limits the arm gets its acceleration scaled into them, ``Arm.track``, and the first
        resting step stops what is left; falling back to the ramp there instead settled the
        Panda over up to 6 physics steps, this over 3; spilling the stop over up to ``2
        substeps`` within the limits instead gained nothing). None at ``substeps = 1`` (the
        ramp is the path)."""
        n = self.config.substeps
        if n == 1:
            return None
        q, qd = self.arm.joint_state()
        ref, vel, acc = stop_profile(q, qd, end, self._h, n, n)
        return ref.tolist(), vel.tolist(), acc.tolist()

    def _stop(self, rest, v_prev, dv_prev, r: ReferenceRamp) -> tuple:
        """The reference over a control step whose path rests at ``rest`` (after velocity
        ``v_prev``, reached by the jump ``dv_prev``). On the first resting step after motion
        (``_settling``): from the arm's measured state (position ``r0``, velocity ``w0``; the
        feedback's error is then zero and the arm, tracking the feed-forward, is on ``rest``
        at rest when the reference is) to ``rest`` at rest after as few physics steps ``m``
        (2 to ``substeps``) as keep its torque within ``STOP_TORQUE_SHARE`` of the effort
        limits (``stop_profile``; ``substeps`` when none does; at ``substeps = 1`` the
        velocity is dropped in the one step), then held; the same on the next resting step
        while the arm is not stopped (faster than ``SETTLED_JOINT_SPEED`` at the step's end:
        the torque fell short). Else held at ``rest``."""
        h, n = self._h, self.config.substeps
        z = np.zeros_like(rest)
        settling, self._settling = self._settling, False
        if settling and n > 1:
            r0, w0 = self.arm.joint_state()
        elif settling:  # one physics step: the ramp is the path, its velocity dropped at once
            r0 = rest + r.offset_prev[0] * dv_prev
            w0 = v_prev + r.vel_prev[0] * dv_prev
        else:
            r0, w0 = rest, z
        if n == 1 or not (np.count_nonzero(w0) or np.count_nonzero(r0 - rest)):
            ref, vel, acc = [r0] + [rest] * (n - 1), [w0] + [z] * (n - 1), [-w0 / h] + [z] * (n - 1)
            return tuple([x.tolist() for x in v] for v in (ref, vel, acc))
        for m in range(2, n + 1):
            ref, vel, acc = stop_profile(r0, w0, rest, h, m, n)
            if m == n or self.arm.within_limits(ref[:m], vel[:m], acc[:m], STOP_TORQUE_SHARE):
                break
        return tuple(v.tolist() for v in (ref, vel, acc))

    def _warn_bound(self, time: float) -> None:
        if self._bound_warned:
            return
        self._bound_warned = True
        warnings.warn(
            f"robot.tracking_bound exceeded at t = {time:.4f} s (a link "
            f"{self.tracking.step_error:.4g} m from its path > {self.tracking.bound:.4g}, "
            f"or motion after settle_time {self.tracking.settle_time} s): the shield's "
            "guarantee does not hold from here",
            TrackingBoundExceeded,
            stacklevel=5,
        )

    def show(self, defer: bool) -> None:
        """Pose the scene's arm where the physics has it (``control: dynamic``; the kinematic
        arm is the scene's own)."""
        if not self._kinematic:
            self.arm.show(defer=defer)

    def close(self) -> None:
        """Disconnect the arm's own physics client (idempotent)."""
        self.arm.close()
