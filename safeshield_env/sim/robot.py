"""The robot in the simulation executes its own command (panda-gym's split): an EE input
becomes the controller's joint path over one control step, which the arm follows at every
physics substep, exactly (``control: kinematic``) or under torque control with the tracking
bound checked at every physics step (``control: dynamic``)."""

from __future__ import annotations

import warnings
from typing import Any, Protocol

import numpy as np

from safeshield_env.robot.command import ActionMap, DoubleIntegrator, ExactInput
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.tracking import TrackingBoundExceeded, TrackingMonitor
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.simulation import Simulation

#: Joint speed (rad/s) above which the robot counts as moving for the contact monitor (about
#: 1 mm/s at the links' ~1 m reach). Kinematic control moves the joints only while the command
#: does, so there the arm is either exactly still or moving.
MOVING_JOINT_SPEED = 1e-3


class SubstepObserver(Protocol):
    """What looks at the scene after every physics substep (the contact monitor)."""

    def substep(self, i: int, moving: bool) -> None:
        """Substep ``i`` (1 to n) has run; ``moving``: whether the arm moves in it."""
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
        self._no_qdd = [0.0] * model.dof
        self._bound_warned = False

    def reset(self, start: np.ndarray) -> None:
        """At rest with the EE at ``start``."""
        self.arm.reset(start)
        self.tracking.reset()
        self._qdot_ref = np.zeros(self.model.dof)
        self._bound_warned = False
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
        else:
            # One controller step per control step (the shield predicts exactly this).
            q_end = self.model.controller.step(q_prev, self.integrator.at(u, self.dt)[0])
            qdot = (q_end - q_prev) / self.dt
        path = q_prev + (q_end - q_prev) * self._fractions[:, None]
        path[-1] = q_end
        if self._kinematic:
            self._follow(path, qdot, hold, bool(np.count_nonzero(q_end != q_prev)), observer)
        else:
            self._track(path, qdot, hold, time, observer)
        self.arm.q = q_end
        self.integrator.step(u)

    def _follow(self, path, qdot, hold: bool, moving: bool, observer: SubstepObserver) -> None:
        """``control: kinematic``: the joints set on the path (once when holding)."""
        for i in range(1, len(path)):
            if not hold or i == 1:
                self.arm.drive(path[i], qdot)
            observer.substep(i, moving)

    def _track(self, path, qdot, hold: bool, time: float, observer: SubstepObserver) -> None:
        """``control: dynamic``: torques toward the path at every physics step, each checked
        against the tracking bound."""
        self.tracking.begin_step()
        h = self._h
        # the path's velocity jump at the step's start, made over its first physics step
        qdd_first = ((qdot - self._qdot_ref) / h).tolist()
        self._qdot_ref = qdot
        ref, qdot_l = path.tolist(), qdot.tolist()
        for i in range(1, len(path)):
            self.arm.track(ref[i - 1], qdot_l, qdd_first if i == 1 else self._no_qdd)
            self.arm.step_physics()
            q, qd = self.arm.joint_state()
            if not self.tracking.check(path[i], q, qd, hold, h):
                self._warn_bound(time)
            observer.substep(i, self.tracking.speed > MOVING_JOINT_SPEED)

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
