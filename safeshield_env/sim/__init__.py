"""The one door to PyBullet: the simulation, the arm in it, the human's collision capsules.

This is the only subpackage that imports ``pybullet`` (a test scans the package for it).
"""

from safeshield_env.sim.arm import Arm
from safeshield_env.sim.camera import Camera
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.humanoid import posed_link_positions
from safeshield_env.sim.simulation import DATA_DIR, ContactPoint, JointInfo, Simulation

__all__ = [
    "DATA_DIR",
    "Arm",
    "Camera",
    "ContactPoint",
    "HumanBody",
    "JointInfo",
    "Simulation",
    "posed_link_positions",
]
