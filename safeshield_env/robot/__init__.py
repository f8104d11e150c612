"""The robot model in numpy + numba (no PyBullet): URDF kinematics, link capsules, the task-space
controller that the env and the shield share, and sound swept-volume capsules.

``RobotModel.load("panda")`` bundles them; the kernels (:func:`fk_frames`,
:func:`controller_step`, :func:`controller_rollout`, :func:`swept_capsules`) take plain arrays so
other ``@njit`` code can call them.
"""

from safeshield_env.robot.capsules import LinkCapsule, fit_capsule, fit_report
from safeshield_env.robot.controller import (
    Controller,
    ControllerConfig,
    controller_rollout,
    controller_step,
)
from safeshield_env.robot.kinematics import (
    ChainArrays,
    Kinematics,
    ee_jacobian,
    ee_pose,
    fk_frames,
)
from safeshield_env.robot.model import ROBOT_SPECS, CapsuleArrays, RobotModel, RobotSpec
from safeshield_env.robot.swept import motion_bounds, swept_capsules
from safeshield_env.robot.urdf import Chain, UrdfError, parse_urdf, serial_chain

__all__ = [
    "ROBOT_SPECS",
    "CapsuleArrays",
    "Chain",
    "ChainArrays",
    "Controller",
    "ControllerConfig",
    "Kinematics",
    "LinkCapsule",
    "RobotModel",
    "RobotSpec",
    "UrdfError",
    "controller_rollout",
    "controller_step",
    "ee_jacobian",
    "ee_pose",
    "fit_capsule",
    "fit_report",
    "fk_frames",
    "motion_bounds",
    "parse_urdf",
    "serial_chain",
    "swept_capsules",
]
