"""Where the robot and humanoid models live: the data folder of the pybullet wheel.

Found without importing anything, so that the pure-numpy robot model can read its URDFs while
``pybullet`` itself is imported only under ``safeshield_env.sim``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from safeshield_env.errors import SafeShieldError


def pybullet_data_dir() -> Path:
    """Folder of the ``pybullet_data`` package (robot URDFs, meshes, humanoid, DeepMimic clips)."""
    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise SafeShieldError("the pybullet_data package (part of the pybullet wheel) is missing")
    return Path(next(iter(spec.submodule_search_locations)))


#: The data folder of the pybullet wheel.
DATA_DIR: Path = pybullet_data_dir()
