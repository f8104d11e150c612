"""Robot parameters: which arm (``safeshield_env.robot.model.ROBOT_SPECS``), its limits and
how the simulation drives it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

from safeshield_env.config import require
from safeshield_env.robot.model import ROBOT_SPECS


class TrackingEnvelope(NamedTuple):
    """A tracking bound and settle time of ``control: dynamic`` with the parameters they were
    measured at (``benchmarks/tracking_bound.py``): they hold for those, not for a faster, weaker
    or differently sampled arm.

    A configuration is inside the envelope when it has the same physics (``substeps``, control
    rate, the computed-torque pole ``safeshield_env.sim.arm.TRACKING_POLE``) and asks no more of
    the arm (``a_max``, ``v_max``, ``a_brake`` at most, ``joint_force`` at least, no payload):
    the measurement drove the arm at those limits, full-acceleration bang-bang and full-speed
    stops, so every command of such a configuration is one the measurement could issue.
    """

    bound: float
    settle_time: float
    substeps: int
    control_rate_hz: float
    pole: float
    a_max: float
    v_max: float
    a_brake: float
    joint_force: float
    payload: float = 0.0

    def outside(self, config: RobotConfig, control_rate_hz: float) -> list[str]:
        """What puts ``config`` (at ``control_rate_hz``) outside this envelope; empty if
        inside."""
        out = []
        if config.substeps != self.substeps:
            out.append(f"substeps {config.substeps} != {self.substeps}")
        if abs(control_rate_hz - self.control_rate_hz) > 1e-9:
            out.append(f"control_rate_hz {control_rate_hz:g} != {self.control_rate_hz:g}")
        for name in ("a_max", "v_max", "a_brake"):
            if getattr(config, name) > getattr(self, name) + 1e-12:
                out.append(f"{name} {getattr(config, name):g} > {getattr(self, name):g}")
        if config.joint_force < self.joint_force - 1e-12:
            out.append(f"joint_force {config.joint_force:g} < {self.joint_force:g}")
        return out


#: ``control: dynamic``'s tracking figures per robot, each 1.5 times the largest seen in
#: ``benchmarks/tracking_bound.py --episodes 100 --steps 600 --seed 1`` (60,600 control steps
#: per robot of full-acceleration bang-bang actions and fail-safe stops from full speed, rounded
#: up), with the envelope they were measured in. Panda: link error max 0.0221 m (p99
#: 0.0015 m), joint error max 0.097 rad, settle 0.0125 s (3 of 1,240 rests moved after the
#: path came to rest), torque saturated on 1.05% of the physics steps (raised, folding poses
#: near the workspace corner, where the path's own mean acceleration over a control step needs
#: up to 1.2 times the URDF's effort limits: no reference near the path can be tracked there).
#: iiwa: link error max 0.0015 m (p99 0.0013 m), joint error max 0.0068 rad, never moving
#: after rest (settle: one physics step, 1/240 s, as a floor), never saturated.
DYNAMIC_TRACKING: dict[str, TrackingEnvelope] = {
    "panda": TrackingEnvelope(0.034, 0.019, 4, 60.0, 0.3, 10.0, 1.0, 10.0, 1.0),
    "iiwa": TrackingEnvelope(0.0023, 0.0042, 4, 60.0, 0.3, 10.0, 1.0, 10.0, 1.0),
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
        measured = DYNAMIC_TRACKING[self.name][:2] if self.control == "dynamic" else (0.0, 0.0)
        bound = measured[0] if self.tracking_bound is None else float(self.tracking_bound)
        settle = measured[1] if self.settle_time is None else float(self.settle_time)
        return bound, settle

    def envelope_gaps(self, control_rate_hz: float) -> list[str]:
        """Why the measured tracking figures in force do not cover this configuration at
        ``control_rate_hz`` ([`TrackingEnvelope.outside`][safeshield_env.robot.config.
        TrackingEnvelope.outside]); empty when they do, under ``kinematic`` (nothing to track)
        and when both figures are given (the user measured them)."""
        if self.control != "dynamic" or (
            self.tracking_bound is not None and self.settle_time is not None
        ):
            return []
        return DYNAMIC_TRACKING[self.name].outside(self, control_rate_hz)
