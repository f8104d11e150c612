"""Robot parameters: which arm (``safeshield_env.robot.model.ROBOT_SPECS``), its limits and
how the simulation drives it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from safeshield_env.config import require
from safeshield_env.robot.model import ROBOT_SPECS

#: ``control: dynamic``'s tracking figures per robot at the default substeps (4: 240 Hz physics,
#: computed torque with both discrete poles at ``safeshield_env.sim.arm.TRACKING_POLE``):
#: ``(tracking_bound m, settle_time s)``, each 1.5 times the largest seen in
#: ``benchmarks/tracking_bound.py --episodes 100 --steps 600 --seed 1`` (60,600 control steps
#: per robot of full-acceleration bang-bang actions and fail-safe stops from full speed, rounded
#: up). Panda: link error max 0.0437 m (p99 0.0022 m; the max is torque saturation: the path
#: the controller commands at full acceleration needs more than the URDF's 87 N m at the
#: shoulder on 17% of the physics steps of the first 12 episodes), joint error max 0.225 rad,
#: settle 0.0375 s. iiwa: link error max 0.0015 m (p99 0.0012 m), joint error max 0.008 rad,
#: settle 0.033 s.
DYNAMIC_TRACKING: dict[str, tuple[float, float]] = {
    "panda": (0.066, 0.057),
    "iiwa": (0.0024, 0.05),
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
        ``kinematic`` (default): the joints follow the controller's path exactly (set with
        their velocities at every substep), so the arm is where the verified plan says and
        stops when the commanded EE stops. ``dynamic``: PyBullet's physics under gravity, the
        joints driven by computed-torque control along the same path
        (``safeshield_env.sim.arm.Arm.track``); the arm lags the path by up to
        ``tracking_bound`` and may move for ``settle_time`` after it comes to rest, which the
        shield includes in its verification ([`tracking`][safeshield_env.robot.tracking]).
    joint_force : float
        Scale on the URDF's joint effort limits (the torques are clipped to them).
    tracking_bound : float or None
        Bound (m) on every link's distance from its place on the joint path at every physics
        step ([`link_displacement`][safeshield_env.robot.tracking.link_displacement]); the shield
        inflates every link capsule (and the EE ball) by it, and the env flags any step that exceeds
        it. ``None`` (default): 0 for ``kinematic``, the measured ``DYNAMIC_TRACKING``
        value of the robot for ``dynamic``.
    settle_time : float or None
        How long (s) the arm may still move after its commanded path comes to rest (the shield
        appends this interval to every fail-safe stop; the env flags motion after it). ``None``:
        0 for ``kinematic``, ``DYNAMIC_TRACKING``'s for ``dynamic``.
    """

    name: str = "panda"
    a_max: float = 10.0
    v_max: float = 1.0
    a_brake: float = 10.0
    substeps: int = 4
    control: Literal["kinematic", "dynamic"] = "kinematic"
    joint_force: float = 1.0
    tracking_bound: float | None = None
    settle_time: float | None = None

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
        for field in ("tracking_bound", "settle_time"):
            value = getattr(self, field)
            require(
                value is None or (isinstance(value, (int, float)) and 0 <= value < float("inf")),
                field,
                f"must be a finite number >= 0 or null, got {value!r}",
            )

    def tracking(self) -> tuple[float, float]:
        """``(tracking_bound m, settle_time s)`` in force: the configured values, or for
        ``None`` the control mode's (0 for ``kinematic``, ``DYNAMIC_TRACKING``'s for
        ``dynamic``). Resolved here, not at construction, so that a copy with another
        ``control`` never keeps the other mode's bound."""
        measured = DYNAMIC_TRACKING[self.name] if self.control == "dynamic" else (0.0, 0.0)
        bound = measured[0] if self.tracking_bound is None else float(self.tracking_bound)
        settle = measured[1] if self.settle_time is None else float(self.settle_time)
        return bound, settle
