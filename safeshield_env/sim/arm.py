"""The robot arm in the simulation: a fixed-base URDF whose joints follow the shared controller.

:class:`Arm` places the arm and moves its joints along the joint path of the robot model's
task-space controller (:class:`~safeshield_env.robot.controller.Controller`, the same code the
shield predicts the arm with; PyBullet's own inverse kinematics is not used), either exactly
(``control: kinematic``, the default: the joints are set on the path, no dynamics) or through
PyBullet's physics (``control: dynamic``): joint torques at every physics step from computed
torque control, ``tau = ID(q, qdot, qdd_ref + Kp (q_ref - q) + Kd (qdot_ref - qdot)) + b qdot``
with ``ID`` PyBullet's inverse dynamics of the same URDF (:meth:`Simulation.inverse_dynamics`)
and ``b`` the URDF's joint damping, clipped to the URDF's effort limits. The arm then lags its
path by a bounded tracking error (:mod:`safeshield_env.robot.tracking`), which the shield
inflates every link by.
"""

from __future__ import annotations

import numpy as np

from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.sim.simulation import Simulation

#: Natural frequency (rad/s) and damping ratio of the computed-torque loop's error dynamics
#: (``Kp = w^2``, ``Kd = 2 zeta w``); measured with :mod:`benchmarks.tracking_bound`.
TRACKING_OMEGA = 120.0
TRACKING_ZETA = 1.0


class Arm:
    """A fixed-base arm in a :class:`Simulation`, driven by joint angles.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    config : RobotConfig
        Which robot, limits.
    model : RobotModel
        Its kinematics, capsules and controller (``RobotModel.load(config.name)``).
    """

    def __init__(self, sim: Simulation, config: RobotConfig, model: RobotModel):
        self.sim = sim
        self.config = config
        self.model = model
        spec = model.spec
        self.body = sim.load_urdf(spec.urdf, fixed_base=True)
        infos = [sim.joint_info(self.body, j) for j in range(sim.num_joints(self.body))]
        index = {i.link_name: i.index for i in infos}  # link -> PyBullet link (= joint) index
        by_joint = {i.name: i.index for i in infos}
        self.ee_link: int = index[spec.ee_link]
        #: The paper's robot ball (``robot_model: ee``): centre EE point + offset, radius.
        self.ball_offset = np.asarray(spec.ball_offset, dtype=float)
        self.ball_radius: float = float(spec.ball_radius)
        self.ball_links: tuple[int, ...] = tuple(index[n] for n in spec.ball_links)
        lo, hi = spec.workspace
        #: Box ``(low, high)`` the commanded EE is kept in (:func:`~safeshield_env.robot.saturate`).
        self.workspace = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        self.joints = [by_joint[j.name] for j in model.chain.joints]
        self.home = model.home.copy()
        #: The URDF's effort limits (N m) of the arm joints, scaled by ``joint_force``.
        self.max_torque = np.array([infos[j].max_force * config.joint_force for j in self.joints])
        #: Every movable joint (PyBullet's inverse dynamics takes them all, in joint order) and
        #: where the arm's joints are among them.
        self.dofs = [i.index for i in infos if i.movable]
        self._arm_dofs = np.array([self.dofs.index(j) for j in self.joints])
        #: The URDF's joint damping (N m s/rad), which PyBullet applies explicitly: the law
        #: cancels it (uncancelled it drives the iiwa's light wrist joints unstable).
        self.damping = np.array([infos[j].damping for j in self.joints])
        self.kp = TRACKING_OMEGA**2
        self.kd = 2.0 * TRACKING_ZETA * TRACKING_OMEGA
        #: PyBullet link indices of the whole arm, the base (-1) first.
        self.links = list(range(-1, sim.num_joints(self.body)))
        frozen = [by_joint[name] for name, _ in spec.frozen]
        values = [v for _, v in spec.frozen]
        if frozen:  # held at their values (the Panda's fingers, closed: a pen, not a gripper)
            sim.reset_joints(self.body, frozen, values, None)
            sim.position_control(self.body, frozen, values, forces=[20.0] * len(frozen))
        if config.control == "dynamic":  # torques only: PyBullet's velocity motors off
            sim.disable_motors(self.body, self.joints)
        self.q = self.home.copy()
        sim.reset_joints(self.body, self.joints, self.q, None)
        self._zero_qdd = np.zeros(len(self.dofs))
        #: Every movable joint's (angles, velocities) as :meth:`joint_state` last read them
        #: after a physics step (the next :meth:`track` starts from them); None: read anew.
        self._state: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self, pos: np.ndarray) -> None:
        """Place the arm at rest with its EE at ``pos`` (the controller's converged pose from
        home)."""
        self.q = self.model.controller.solve(np.asarray(pos, dtype=float))
        self.sim.reset_joints(self.body, self.joints, self.q, None)
        self._state = None
        if self.config.control == "dynamic":  # torques only, whatever a restore left
            self.sim.disable_motors(self.body, self.joints)

    def drive(self, q: np.ndarray, qdot: np.ndarray) -> None:
        """Set the joint angles ``q`` and velocities ``qdot`` exactly (``control:
        kinematic``)."""
        self.sim.reset_joints(self.body, self.joints, q.tolist(), qdot.tolist())

    def track(self, q_ref: np.ndarray, qdot_ref: np.ndarray, qddot_ref: np.ndarray) -> None:
        """Joint torques of the computed-torque law (module docstring) toward the reference
        ``q_ref``, ``qdot_ref``, ``qddot_ref`` at the arm's measured state, applied during the
        next physics step (``control: dynamic``)."""
        state, self._state = self._state, None
        q_all, qd_all = state if state is not None else self.sim.joint_states(self.body, self.dofs)
        idx = self._arm_dofs
        q, qd = q_all[idx], qd_all[idx]
        qdd = self._zero_qdd.copy()
        qdd[idx] = qddot_ref + self.kp * (q_ref - q) + self.kd * (qdot_ref - qd)
        tau = self.sim.inverse_dynamics(self.body, q_all.tolist(), qd_all.tolist(), qdd.tolist())
        tau = np.clip(tau[idx] + self.damping * qd, -self.max_torque, self.max_torque)
        self.sim.torque_control(self.body, self.joints, tau.tolist())

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured joint angles (rad) and velocities (rad/s) of the arm joints (call it after
        each physics step of ``control: dynamic``: the next :meth:`track` reuses the read)."""
        self._state = self.sim.joint_states(self.body, self.dofs)
        idx = self._arm_dofs
        return self._state[0][idx], self._state[1][idx]

    def ee_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured EE position and linear velocity from the simulation."""
        pos, _, vel = self.sim.link_state(self.body, self.ee_link)
        return pos, vel

    def joint_speeds(self) -> np.ndarray:
        """Measured joint velocities (rad/s) from the simulation."""
        return self.sim.joint_velocities(self.body, self.joints)

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis-aligned boxes of the base and every link, in :attr:`links` order."""
        return self.sim.link_boxes(self.body)
