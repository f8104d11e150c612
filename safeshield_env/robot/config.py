"""Robot parameters: which arm, its limits and the geometry the shield needs (pure data)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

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
