"""The observation layout: the one place that says which slot holds what.

``obs = [ee_pos(3), ee_vel(3), human_pos(9), human_vel(9), ref_pos(3), ref_vel(3), phase(1),
shield_active(1)]``: measured EE position/velocity (from the simulation), the latest sensor
measurement of the tracked arm's shoulder, elbow and wrist (positions, then velocities; zeros
when the env has no human), the task reference (demonstration mean at the current time) and its
phase in [0, 1], and 1.0 while the shield executes a fail-safe stop (always 0 without a shield).
"""

from __future__ import annotations

import numpy as np

FIELDS: tuple[tuple[str, int], ...] = (
    ("ee_pos", 3),
    ("ee_vel", 3),
    ("human_pos", 9),
    ("human_vel", 9),
    ("ref_pos", 3),
    ("ref_vel", 3),
    ("phase", 1),
    ("shield_active", 1),
)


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, n in FIELDS:
        out[name] = slice(i, i + n)
        i += n
    return out


#: ``OBS["ee_pos"]`` etc.: slices into the flat observation (last axis).
OBS: dict[str, slice] = _slices()
#: Length of the observation vector.
OBS_SIZE: int = sum(n for _, n in FIELDS)
#: Index of the ``shield_active`` slot (the last element).
SHIELD_ACTIVE: int = OBS_SIZE - 1


def field(obs: np.ndarray, name: str) -> np.ndarray:
    """The slot ``name`` of an observation (works on batches: last axis)."""
    return obs[..., OBS[name]]
