"""The robot arm: a task-space double integrator for the end effector (EE), followed by the
PyBullet arm through inverse kinematics and joint position control.

The integrator state ``(x, v)`` is the *commanded* EE motion (what the shield verifies); the
arm's measured EE pose lags it by a tracking error that the shield's EE radius must cover
(see ``tracking_error`` in the env's info).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from safeshield_env.config import require

#: Per robot: URDF, EE link, home joint angles, EE point offset in the EE link frame.
ROBOTS: dict[str, dict] = {
    "panda": {
        "urdf": "franka_panda/panda.urdf",
        "ee_link": 11,  # panda_grasptarget: between the fingertips, our pen tip
        "arm_joints": 7,
        "home": (0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785),
        "fingers": (9, 10),
        # The robot ball of the shield: the EE orientation is held fixed, so the links after
        # joint 7 only translate with the EE and the link before it (panda_link6) turns about
        # joint 7's axis, which is fixed relative to the EE. A ball with a fixed offset from the
        # EE point therefore encloses all of them: probing their collision shapes at 11 poses
        # across the workspace gives centre (-0.034, -0.004, 0.143) m, radius 0.147 m; 0.19 m
        # adds margin for the arm's error against the commanded EE (IK; kinematic control,
        # 3000 steps of random full-scale actions: median 1.2 mm, p99 8.8 mm, max 12 mm).
        # Box (m) the commanded EE is kept in: IK with the fixed EE orientation reaches every
        # point inside within 2 mm (a grid checked in the tests); nearer the base it fails.
        "workspace": ((0.36, -0.28, 0.22), (0.56, 0.28, 0.60)),
        "ball_links": (5, 6, 7, 8, 9, 10, 11),
        "ball_offset": (-0.034, -0.004, 0.143),
        "ball_radius": 0.19,
    },
    "iiwa": {
        "urdf": "kuka_iiwa/model.urdf",
        "ee_link": 6,
        "arm_joints": 7,
        "home": (0.0, 0.6, 0.0, -1.4, 0.0, 1.0, 0.0),
        "fingers": (),
        "workspace": ((0.42, -0.30, 0.15), (0.62, 0.30, 0.62)),
        # as for the Panda: links 6 and 7 probed, centre (-0.004, 0.009, 0.059), radius 0.108,
        # plus the same 0.04 m tracking margin
        "ball_links": (5, 6),
        "ball_offset": (-0.004, 0.009, 0.059),
        "ball_radius": 0.15,
    },
}


@dataclass(frozen=True)
class RobotConfig:
    """Robot and EE-controller parameters.

    Attributes
    ----------
    name : {"panda", "iiwa"}
        Which arm from ``pybullet_data``.
    a_max : float
        EE acceleration limit (m/s^2); action 1.0 maps to it, per axis.
    v_max : float
        EE speed limit (m/s); inputs are saturated so ``|v|`` never exceeds it.
    a_brake : float
        Braking deceleration of the fail-safe stop (m/s^2), at most ``a_max``.
    substeps : int
        Physics steps per control step (physics at ``substeps / dt`` Hz); the contact monitor
        checks at every one.
    control : {"kinematic", "dynamic"}
        ``kinematic`` (default): the joints follow the IK solution exactly (set with their
        velocities at every substep), so the arm is where the verified plan says and stops
        when the commanded EE stops. ``dynamic``: PyBullet joint position control under
        gravity; the arm then lags the command (p99 10 mm) and settles for 50-100 ms after a
        commanded stop, still moving at up to ~60 mm/s, which the shield does not model.
    joint_force : float
        Scale on the URDF's joint force limits for position control.
    """

    name: str = "panda"
    a_max: float = 10.0
    v_max: float = 1.0
    a_brake: float = 10.0
    substeps: int = 4
    control: Literal["kinematic", "dynamic"] = "kinematic"
    joint_force: float = 1.0

    def __post_init__(self) -> None:
        require(
            self.name in ROBOTS, "name", f"unknown robot {self.name!r}; known: {sorted(ROBOTS)}"
        )
        require(self.a_max > 0, "a_max", f"must be > 0, got {self.a_max}")
        require(self.v_max > 0, "v_max", f"must be > 0, got {self.v_max}")
        require(
            0 < self.a_brake <= self.a_max, "a_brake", f"must be in (0, a_max], got {self.a_brake}"
        )
        require(self.substeps >= 1, "substeps", f"must be >= 1, got {self.substeps}")
        require(
            self.control in ("kinematic", "dynamic"),
            "control",
            f"must be 'kinematic' or 'dynamic', got {self.control!r}",
        )
        require(self.joint_force > 0, "joint_force", f"must be > 0, got {self.joint_force}")


def saturate(
    x: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
    dt: float,
    a_max: float,
    v_max: float,
    box: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The input actually applied for a proposal ``u`` from the state ``(x, v)``.

    Clipped per axis to ``a_max``; scaled down so the speed after one step stays within
    ``v_max``; and, with a workspace ``box = (low, high)``, on every axis where the state after
    the step could no longer brake (at ``a_max`` per axis) before the box's face, the input
    becomes the largest braking input on that axis. Stop inputs (along ``-v``, decelerating
    without reversing, the shape of every step of the shield's fail-safe stop) are never
    changed, so a stop is executed exactly as verified (it may end a little outside the box).
    """
    u = np.clip(u, -a_max, a_max)
    # A stop input (the shape of every fail-safe stop step): along -v, every moving axis
    # decelerating without reversing within the step, the others at rest.
    slows = (np.sign(u) == -np.sign(v)) & (np.abs(u) * dt <= np.abs(v) * (1.0 + 1e-9))
    along = float(np.linalg.norm(np.cross(u, v))) <= 1e-9 * float(
        np.linalg.norm(u) * np.linalg.norm(v)
    )
    if along and bool(np.all(np.where(v != 0.0, slows, u == 0.0))):
        return u
    v1 = v + u * dt
    s1 = float(np.linalg.norm(v1))
    if s1 > v_max and s1 > float(np.linalg.norm(v)):
        # Largest scale c in [0, 1] with |v + c u dt| <= v_max (v itself is within the limit).
        a, b, c0 = float(u @ u) * dt * dt, 2.0 * float(v @ u) * dt, float(v @ v) - v_max * v_max
        disc = max(b * b - 4 * a * c0, 0.0)
        c = (-b + np.sqrt(disc)) / (2 * a) if a > 0 else 0.0
        u = u * min(max(c, 0.0), 1.0)
    if box is None:
        return u
    lo, hi = box
    v1 = v + u * dt
    x1 = x + v * dt + 0.5 * u * dt * dt
    # signed stopping distance after the step when braking at a_max in whole control steps
    reach = np.sign(v1) * (v1 * v1 / (2.0 * a_max) + 0.5 * np.abs(v1) * dt)
    out = (x1 + reach > hi) | (x1 + reach < lo)
    if np.any(out):
        u = u.copy()
        # brake on those axes, without reversing within the step
        u[out] = -np.sign(v[out]) * np.minimum(a_max, np.abs(v[out]) / dt)
    return u


#: Joint position-control gain (PyBullet's positionGain).
POSITION_GAIN = 0.6
#: Commanded EE speed (m/s) below which the integrator snaps to rest (round-off only).
REST_SPEED = 1e-9


class DoubleIntegrator:
    """Exact discretisation of ``x'' = u`` with ``u`` constant over a step (DESIGN.md)."""

    def __init__(self, dt: float):
        self.dt = dt
        self.x = np.zeros(3)
        self.v = np.zeros(3)

    def reset(self, x: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the state."""
        self.x = np.array(x, dtype=float)
        self.v = np.zeros(3) if v is None else np.array(v, dtype=float)

    def at(self, u: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """State ``tau`` seconds into a step with input ``u`` (the state is not changed)."""
        return self.x + self.v * tau + 0.5 * u * tau * tau, self.v + u * tau

    def step(self, u: np.ndarray) -> None:
        """Advance by one control step ``dt``.

        A speed below ``REST_SPEED`` becomes exactly zero: a stop ending with ``u = -v / dt``
        leaves round-off behind, and the arm must then count as (and be held) at rest.
        """
        self.x, self.v = self.at(u, self.dt)
        if float(self.v @ self.v) < REST_SPEED * REST_SPEED:
            self.v = np.zeros(3)


class Arm:
    """A fixed-base arm in a PyBullet client whose EE follows a commanded position.

    Parameters
    ----------
    client : pybullet_utils.bullet_client.BulletClient
        The simulation.
    config : RobotConfig
        Which robot, limits.
    """

    def __init__(self, client, config: RobotConfig):
        import pybullet_data

        self.p = client
        self.config = config
        spec = ROBOTS[config.name]
        self.p.setAdditionalSearchPath(pybullet_data.getDataPath())
        flags = self.p.URDF_USE_SELF_COLLISION * 0
        self.body = self.p.loadURDF(spec["urdf"], [0, 0, 0], useFixedBase=True, flags=flags)
        self.ee_link = spec["ee_link"]
        #: The shield's robot ball: centre ``EE point + ball_offset`` (world frame), radius.
        self.ball_offset = np.asarray(spec["ball_offset"], dtype=float)
        self.ball_radius: float = float(spec["ball_radius"])
        self.ball_links: tuple[int, ...] = spec["ball_links"]
        lo, hi = spec["workspace"]
        #: Box ``(low, high)`` the commanded EE is kept in (:func:`saturate`).
        self.workspace = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        self.joints = list(range(spec["arm_joints"]))
        self.home = np.array(spec["home"], dtype=float)
        info = [self.p.getJointInfo(self.body, j) for j in self.joints]
        self.lower = np.array([i[8] for i in info])
        self.upper = np.array([i[9] for i in info])
        self.forces = np.array([i[10] for i in info]) * config.joint_force
        self.forces_list: list[float] = self.forces.tolist()
        # Stiffer than PyBullet's default (0.1) so the arm settles within ~2 control steps once
        # the commanded EE stops, instead of creeping at > 1 mm/s for ~10 steps.
        self.position_gains: list[float] = [POSITION_GAIN] * len(self.joints)
        self.links = list(range(-1, self.p.getNumJoints(self.body)))
        for f in spec["fingers"]:  # keep the gripper closed: a pen, not a gripper
            self.p.resetJointState(self.body, f, 0.0)
            self.p.setJointMotorControl2(self.body, f, self.p.POSITION_CONTROL, 0.0, force=20)
        self._set_joints(self.home)
        self.orientation = self.p.getLinkState(
            self.body, self.ee_link, computeForwardKinematics=True
        )[5]
        self.q_target = self.home.copy()

    def _set_joints(self, q: np.ndarray) -> None:
        for j, qj in zip(self.joints, q):
            self.p.resetJointState(self.body, j, float(qj), 0.0)

    def ik(self, pos: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Joint angles placing the EE at ``pos`` with the home orientation."""
        q = self.p.calculateInverseKinematics(
            self.body,
            self.ee_link,
            pos.tolist(),
            self.orientation,
            maxNumIterations=iterations,
            residualThreshold=1e-5,
        )
        return np.clip(np.asarray(q[: len(self.joints)]), self.lower, self.upper)

    def reset(self, pos: np.ndarray) -> None:
        """Place the arm at rest with its EE at ``pos`` (iterated IK from the home posture)."""
        self._set_joints(self.home)
        for _ in range(20):
            q = self.ik(pos, iterations=50)
            self._set_joints(q)
            if np.linalg.norm(self.ee_state()[0] - pos) < 1e-4:
                break
        # motor targets too, so that control="dynamic" holds the pose it was reset to
        self.drive(q, np.zeros(len(self.joints)), kinematic=False)

    def drive(self, q: np.ndarray, qdot: np.ndarray, kinematic: bool) -> None:
        """Move the arm toward joint angles ``q`` with velocities ``qdot``: set them exactly
        (``kinematic``) or as targets of the joint position controllers."""
        self.q_target = q
        if kinematic:
            reset = self.p.resetJointState
            for j, qj, vj in zip(self.joints, q.tolist(), qdot.tolist()):
                reset(self.body, j, qj, vj)
            return
        self.p.setJointMotorControlArray(
            self.body,
            self.joints,
            self.p.POSITION_CONTROL,
            targetPositions=q.tolist(),
            targetVelocities=qdot.tolist(),
            forces=self.forces_list,
            positionGains=self.position_gains,
        )

    def ee_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured EE position and linear velocity from the simulation."""
        s = self.p.getLinkState(
            self.body, self.ee_link, computeLinkVelocity=1, computeForwardKinematics=1
        )
        return np.asarray(s[4]), np.asarray(s[6])
