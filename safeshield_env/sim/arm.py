"""The robot arm in the simulation: a fixed-base URDF whose joints follow the controller.

:class:`Arm` places the arm, solves the inverse kinematics for a commanded EE position and sets
the joints, either exactly (``control: kinematic``, the default) or as targets of PyBullet's
joint position controllers (``control: dynamic``).
"""

from __future__ import annotations

import numpy as np

from safeshield_env.robot.config import ROBOTS, RobotConfig
from safeshield_env.sim.simulation import Simulation

#: Joint position-control gain (PyBullet's positionGain).
POSITION_GAIN = 0.6


class Arm:
    """A fixed-base arm in a :class:`Simulation` whose EE follows a commanded position.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    config : RobotConfig
        Which robot, limits.
    """

    def __init__(self, sim: Simulation, config: RobotConfig):
        self.sim = sim
        self.config = config
        spec = ROBOTS[config.name]
        self.body = sim.load_urdf(spec["urdf"], fixed_base=True)
        self.ee_link: int = spec["ee_link"]
        #: The shield's robot ball: centre ``EE point + ball_offset`` (world frame), radius.
        self.ball_offset = np.asarray(spec["ball_offset"], dtype=float)
        self.ball_radius: float = float(spec["ball_radius"])
        self.ball_links: tuple[int, ...] = spec["ball_links"]
        lo, hi = spec["workspace"]
        #: Box ``(low, high)`` the commanded EE is kept in (:func:`~safeshield_env.robot.saturate`).
        self.workspace = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        self.joints = list(range(spec["arm_joints"]))
        self.home = np.array(spec["home"], dtype=float)
        info = [sim.joint_info(self.body, j) for j in self.joints]
        self.lower = np.array([i.lower for i in info])
        self.upper = np.array([i.upper for i in info])
        self.forces_list: list[float] = [i.max_force * config.joint_force for i in info]
        # Stiffer than PyBullet's default (0.1) so the arm settles within ~2 control steps once
        # the commanded EE stops, instead of creeping at > 1 mm/s for ~10 steps.
        self.position_gains: list[float] = [POSITION_GAIN] * len(self.joints)
        #: PyBullet link indices of the whole arm, the base (-1) first.
        self.links = list(range(-1, sim.num_joints(self.body)))
        fingers = list(spec["fingers"])
        if fingers:  # keep the gripper closed: a pen, not a gripper
            sim.reset_joints(self.body, fingers, [0.0] * len(fingers), None)
            sim.position_control(
                self.body, fingers, [0.0] * len(fingers), forces=[20.0] * len(fingers)
            )
        sim.reset_joints(self.body, self.joints, self.home, None)
        self.orientation = sim.link_state(self.body, self.ee_link)[1]
        self.q_target = self.home.copy()

    def ik(self, pos: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Joint angles placing the EE at ``pos`` with the home orientation."""
        q = self.sim.inverse_kinematics(
            self.body, self.ee_link, pos, self.orientation, iterations, 1e-5
        )
        return np.clip(q[: len(self.joints)], self.lower, self.upper)

    def reset(self, pos: np.ndarray) -> None:
        """Place the arm at rest with its EE at ``pos`` (iterated IK from the home posture)."""
        self.sim.reset_joints(self.body, self.joints, self.home, None)
        for _ in range(20):
            q = self.ik(pos, iterations=50)
            self.sim.reset_joints(self.body, self.joints, q, None)
            if np.linalg.norm(self.ee_state()[0] - pos) < 1e-4:
                break
        # motor targets too, so that control="dynamic" holds the pose it was reset to
        self.drive(q, np.zeros(len(self.joints)), kinematic=False)

    def drive(self, q: np.ndarray, qdot: np.ndarray, kinematic: bool) -> None:
        """Move the arm toward joint angles ``q`` with velocities ``qdot``: set them exactly
        (``kinematic``) or as targets of the joint position controllers."""
        self.q_target = q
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

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis-aligned boxes of the base and every link, in :attr:`links` order."""
        return self.sim.link_boxes(self.body)
