"""Robot parameters: which arm (:data:`~safeshield_env.robot.model.ROBOT_SPECS`), its limits and
how the simulation drives it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from safeshield_env.config import require
from safeshield_env.robot.model import ROBOT_SPECS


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
            self.name in ROBOT_SPECS,
            "name",
            f"unknown robot {self.name!r}; known: {sorted(ROBOT_SPECS)}",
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
