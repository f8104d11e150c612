"""The robot in numpy (no PyBullet): its parameters and the commanded end-effector motion."""

from safeshield_env.robot.command import DoubleIntegrator, saturate
from safeshield_env.robot.config import ROBOTS, RobotConfig

__all__ = ["ROBOTS", "DoubleIntegrator", "RobotConfig", "saturate"]
