"""The robot model in numpy + numba (no PyBullet): its parameters, the commanded end-effector
motion, URDF kinematics, link capsules, the task-space controller that the env and the shield
share, and sound swept-volume capsules.

``RobotModel.load("panda")`` bundles them. The kernels take plain arrays and NamedTuples of
arrays, so other ``@njit`` code can call them::

    fk_frames(q, jp, jr, frames)                                     # kinematics
    controller_step(q, x_cmd, params, scratch, q_next)               # controller
    controller_rollout(q0, x_cmds, params, scratch, qs)
    swept_capsules(q_a, q_b, jp, jr, caps, scratch, a, b, radius)    # swept
    predict_plan(q0, x_cmds, params, caps, scratch, qs, a, b, radius)  # both, for a plan

with ``jp, jr = model.chain_arrays[:2]``, ``params = model.controller.params``,
``caps = model.capsule_arrays`` and scratch from ``controller_scratch``,
``swept_scratch``, ``plan_scratch``.
"""

from safeshield_env.robot.command import DoubleIntegrator, saturate
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.controller import (
    Controller,
    ControllerConfig,
    ControllerParams,
    controller_rollout,
    controller_scratch,
    controller_step,
)
from safeshield_env.robot.kinematics import ChainArrays, Kinematics, fk_frames
from safeshield_env.robot.model import ROBOT_SPECS, RobotModel, RobotSpec
from safeshield_env.robot.reach.predict import plan_scratch, predict_plan
from safeshield_env.robot.reach.swept import CapsuleArrays, swept_capsules, swept_scratch

__all__ = [
    "ROBOT_SPECS",
    "CapsuleArrays",
    "ChainArrays",
    "Controller",
    "ControllerConfig",
    "ControllerParams",
    "DoubleIntegrator",
    "Kinematics",
    "RobotConfig",
    "RobotModel",
    "RobotSpec",
    "controller_rollout",
    "controller_scratch",
    "controller_step",
    "fk_frames",
    "plan_scratch",
    "predict_plan",
    "saturate",
    "swept_capsules",
    "swept_scratch",
]
