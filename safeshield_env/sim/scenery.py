"""What a rendered frame shows besides robot and human: the floor, the robot's pedestal and the
letter to draw. Visual shapes only (no collision shapes), so physics, the contact monitor and
the shield never see them; the env adds them only when it renders."""

from __future__ import annotations

import numpy as np

from safeshield_env.sim.simulation import Simulation

#: Height (m) of the pedestal the robot's base stands on: the floor is this far below the base
#: unless the human's placement says where the floor is.
PEDESTAL_HEIGHT = 0.45
FLOOR_RGBA = (0.78, 0.78, 0.74, 1.0)
PEDESTAL_RGBA = (0.35, 0.37, 0.40, 1.0)
LETTER_RGBA = (0.10, 0.20, 0.55, 1.0)
#: Segments the drawn letter is made of (a visual capsule each).
LETTER_SEGMENTS = 48


def _quat_z_to(d: np.ndarray) -> list[float]:
    """The quaternion ``(x, y, z, w)`` turning +z onto the unit vector ``d``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s, c = float(np.linalg.norm(axis)), float(z @ d)
    if s < 1e-12:
        return [0.0, 0.0, 0.0, 1.0] if c > 0 else [1.0, 0.0, 0.0, 0.0]
    half = 0.5 * np.arctan2(s, c)
    return [*(axis / s * np.sin(half)).tolist(), float(np.cos(half))]


def add_scenery(sim: Simulation, letter: np.ndarray, floor_z: float = -PEDESTAL_HEIGHT) -> None:
    """Add the floor (8 x 8 m around the robot), the pedestal (a 0.3 m square column from the
    floor to the base at the origin) and the letter ``(T, 3)`` as a thin tube along it."""
    sim.add_visual("box", (4.0, 4.0, 0.005), (0.8, 0.0, floor_z - 0.005), FLOOR_RGBA)
    if floor_z < 0.0:
        h = -0.5 * floor_z
        sim.add_visual("box", (0.15, 0.15, h), (0.0, 0.0, floor_z + h), PEDESTAL_RGBA)
    pts = np.asarray(letter, dtype=float).reshape(-1, 3)
    if len(pts) < 2:  # no path to draw (a task without a letter)
        return
    idx = np.unique(np.linspace(0, len(pts) - 1, LETTER_SEGMENTS + 1).round().astype(int))
    for a, b in zip(pts[idx[:-1]], pts[idx[1:]]):
        d = b - a
        n = float(np.linalg.norm(d))
        if n < 1e-6:
            continue
        sim.add_visual("capsule", (0.006, n), 0.5 * (a + b), LETTER_RGBA, _quat_z_to(d / n))
