"""The written contracts between the parts of the world (docs: "Shield your own env").

[`MotionSource`][safeshield_env.contracts.MotionSource]
    What the env needs of a human: keypoints at a time, their names, and an explicit reset hook
    that receives a read-only [`RobotView`][safeshield_env.contracts.RobotView]. Recorded motions
    ([`HumanMotion`][safeshield_env.human.motion.HumanMotion]) and the adversaries of
    [`safeshield_env.testing`][] implement it explicitly (they subclass it).
[`RobotView`][safeshield_env.contracts.RobotView]
    The robot as a human may see it: the clock, the measured EE, the links' boxes. Read-only.
[`ShieldableEnv`][safeshield_env.contracts.ShieldableEnv]
    Everything [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper] reads of the env it wraps, and
    a step that executes an [`ExactInput`][safeshield_env.robot.command.ExactInput] action exactly.
    The wrapper checks the whole protocol at construction
    ([`missing_members`][safeshield_env.contracts.missing_members]) and names what is missing.
[`PlanningEnv`][safeshield_env.contracts.PlanningEnv]
    What a planner (the HSMM+MPC policy of ``policies``) reads of a drawing env: one
    [`PlanningContext`][safeshield_env.contracts.PlanningContext], so planners never reach into the
    env's config or simulation.

These are ``typing.Protocol`` classes: any object with the members qualifies; subclassing
is how our own classes say that they implement one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from safeshield_env.human.sensor import Measurement, SensorConfig
    from safeshield_env.robot.config import RobotConfig
    from safeshield_env.robot.model import RobotModel
    from safeshield_env.task.letters import Demos


class RobotView(Protocol):
    """A read-only view of the robot, given to a
    [`MotionSource`][safeshield_env.contracts.MotionSource] at every env reset."""

    @property
    def dt(self) -> float:
        """Control period (s)."""
        ...

    @property
    def substep(self) -> float:
        """Physics step (s): the finest time step at which the env samples the human."""
        ...

    def time(self) -> float:
        """The env's clock now (s)."""
        ...

    def ee_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured EE position (m) and velocity (m/s) now."""
        ...

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis-aligned boxes ``(low, high)`` of the robot's base and links now."""
        ...


@runtime_checkable
class MotionSource(Protocol):
    """A human the env can play back: named world-frame keypoints as functions of time.

    Attributes
    ----------
    source : str
        Where the motion comes from (file, spec or class), for messages.
    names : tuple of str
        Keypoint names, the row order of
        [`positions_many`][safeshield_env.contracts.MotionSource.positions_many].
    keypoints : mapping of str to ndarray, shape (T, 3)
        Sample poses of every keypoint (the env poses the body's collision capsules from the
        keypoints of each instant, not from these).
    """

    source: str
    names: tuple[str, ...]
    keypoints: Mapping[str, np.ndarray]

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` (default: all, in ``names`` order) at env ``time``."""
        ...

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(len(times), len(names), 3)`` at many env times."""
        ...

    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """Called by the env's ``reset`` before the first sample of an episode.

        A reactive human (an adversary) keeps ``robot`` to watch the robot and draws its
        episode's randomness from ``rng`` (the env's ``np_random``); a recording ignores both.
        """
        ...


class ShieldableEnv(Protocol):
    """What the shield reads of the (unwrapped) env, and the step it relies on.

    The shield passes its decision down as the action: an
    [`ExactInput`][safeshield_env.robot.command.ExactInput], whose ``input`` (m/s^2) the env's step
    must execute exactly. On the way up it writes its status into the observation's
    ``shield_active`` and ``failsafe_steps`` slots, found through the env's ``layout``
    attribute (a [`Layout`][safeshield_env.envs.layout.Layout]), if it has one.

    Attributes
    ----------
    dt : float
        Control period (s): the length of every plan step.
    time : float
        Env clock (s), the clock of the measurements' stamps.
    measurement : Measurement or None
        The latest human measurement (None: no human, or none yet).
    human_present : bool
        Whether the scene has a human (without one there is nothing to protect).
    motion : MotionSource or None
        The human's motion (the ground truth), which the shield checks against its model's
        bounds when it is a recording; the shield never reads positions from it.
    robot_config : RobotConfig
        Limits: the acceleration bound of the inputs, the braking deceleration of the stop.
    robot_model : RobotModel
        The arm's kinematics, link capsules and the controller its joints follow: the shield
        predicts every link with it, so it must be the one the env steps the arm with.
    sensor_config : SensorConfig
        The sensor's noise radius, against which the shield's ``dy`` is checked.
    workspace : tuple of ndarray
        The box ``(low, high)`` the commanded EE is kept in (the actions' saturation,
        [`ActionMap`][safeshield_env.robot.command.ActionMap]).
    """

    dt: float
    time: float
    measurement: Measurement | None
    human_present: bool
    motion: MotionSource | None
    robot_config: RobotConfig
    robot_model: RobotModel
    sensor_config: SensorConfig
    workspace: tuple[np.ndarray, np.ndarray]

    def plan_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded EE state ``(x, v)`` now: where the plan to verify starts."""
        ...

    def joint_positions(self) -> np.ndarray:
        """The arm's joints now (rad): where the controller starts the next step."""
        ...

    def ee_ball(self) -> tuple[np.ndarray, float]:
        """The robot ball the EE model uses: centre offset from the commanded EE (m), radius."""
        ...


@dataclass(frozen=True)
class PlanningContext:
    """What a planner needs of a drawing env, read once
    ([`PlanningEnv.planning_context`][safeshield_env.contracts.PlanningEnv.planning_context]).

    Attributes
    ----------
    demos : Demos
        The letter's demonstrations (generated or from a file); ``demos.letter`` names it.
    reference : ndarray, shape (T, 6)
        The reference ``[x, xdot]`` per control step.
    dt : float
        Control period (s).
    robot : RobotConfig
        The robot's limits (``a_max``, ``a_brake``, speed).
    robot_model : RobotModel
        The arm's kinematics and controller (e.g. the joints of the start pose).
    sensor_rate_hz : float
        Rate of the human sensor and of the measured EE velocity's difference quotient.
    workspace : tuple of ndarray
        The EE workspace box ``(low, high)`` (m) that the env saturates the plan to.
    ee_ball_offset : ndarray, shape (3,)
        Centre of the EE's robot ball, offset from the commanded EE (m).
    ee_ball_radius : float
        Its radius (m).
    plane_normal : ndarray, shape (3,)
        Unit normal of the drawing plane (pointing away from the robot by default).
    """

    demos: Demos
    reference: np.ndarray
    dt: float
    robot: RobotConfig
    robot_model: RobotModel
    sensor_rate_hz: float
    workspace: tuple[np.ndarray, np.ndarray]
    ee_ball_offset: np.ndarray
    ee_ball_radius: float
    plane_normal: np.ndarray


class PlanningEnv(Protocol):
    """A drawing env a planner can be built for (``HSMMMPCPolicy.from_env``)."""

    def planning_context(self) -> PlanningContext:
        """The demonstrations, reference, limits and geometry a planner plans with."""
        ...


def missing_members(obj: object, protocol: type) -> list[str]:
    """Names of ``protocol``'s members (attributes and methods) that ``obj`` lacks."""
    names = set(getattr(protocol, "__annotations__", {}))
    names |= {
        n
        for n, v in vars(protocol).items()
        if not n.startswith("_") and (callable(v) or isinstance(v, property))
    }
    return sorted(n for n in names if not hasattr(obj, n))
