"""The robot arm in the simulation: a fixed-base URDF whose joints follow the shared controller.

:class:`Arm` places the arm and sets its joints, either exactly (``control: kinematic``, the
default: no dynamics, the arm is where the controller puts it) or as targets of PyBullet's joint
position controllers (``control: dynamic``). The joint angles come from the robot model's
task-space controller (:class:`~safeshield_env.robot.controller.Controller`), the same code the
shield predicts the arm with; PyBullet's own inverse kinematics is not used.
"""

from __future__ import annotations

import numpy as np

from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.sim.simulation import Simulation

#: Joint position-control gain (PyBullet's positionGain) of ``control: dynamic``.
POSITION_GAIN = 0.6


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
        self.forces_list: list[float] = [
            infos[j].max_force * config.joint_force for j in self.joints
        ]
        # Stiffer than PyBullet's default (0.1) so the arm settles within ~2 control steps once
        # the commanded EE stops, instead of creeping at > 1 mm/s for ~10 steps.
        self.position_gains: list[float] = [POSITION_GAIN] * len(self.joints)
        #: PyBullet link indices of the whole arm, the base (-1) first.
        self.links = list(range(-1, sim.num_joints(self.body)))
        frozen = [by_joint[name] for name, _ in spec.frozen]
        values = [v for _, v in spec.frozen]
        if frozen:  # held at their values (the Panda's fingers, closed: a pen, not a gripper)
            sim.reset_joints(self.body, frozen, values, None)
            sim.position_control(self.body, frozen, values, forces=[20.0] * len(frozen))
        self.q = self.home.copy()
        sim.reset_joints(self.body, self.joints, self.q, None)

    def reset(self, pos: np.ndarray) -> None:
        """Place the arm at rest with its EE at ``pos`` (the controller's converged pose from
        home), with the motor targets there too, so that ``control: dynamic`` holds it."""
        self.q = self.model.controller.solve(np.asarray(pos, dtype=float))
        self.sim.reset_joints(self.body, self.joints, self.q, None)
        self.drive(self.q, np.zeros(len(self.joints)), kinematic=False)

    def drive(self, q: np.ndarray, qdot: np.ndarray, kinematic: bool) -> None:
        """Move the arm toward joint angles ``q`` with velocities ``qdot``: set them exactly
        (``kinematic``) or as targets of the joint position controllers."""
        if kinematic:
            self.sim.reset_joints(self.body, self.joints, q.tolist(), qdot.tolist())
            return
        self.sim.position_control(
            self.body, self.joints, q, qdot, self.forces_list, self.position_gains
        )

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
