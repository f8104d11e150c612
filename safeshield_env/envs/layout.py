"""The observation layouts: the one place that says which slot holds what.

``v0`` (``SafeShield/DrawLetter-v0`` and its shielded twin, 32 slots)::

    obs = [ee_pos(3), ee_vel(3), human_pos(9), human_vel(9), ref_pos(3), ref_vel(3), phase(1),
           shield_active(1)]

measured EE position/velocity (from the simulation), the latest sensor measurement of the
tracked arm's shoulder, elbow and wrist (positions, then velocities; zeros when the env has no
human), the task reference (demonstration mean at the current time) and its phase in [0, 1],
and 1.0 while the shield executes a fail-safe stop (always 0 without a shield).

``v1`` (the ``-v1`` ids, 51 slots) is ``v0`` followed by what makes it Markov::

    [..v0.., cmd_pos(3), cmd_vel(3), joint_pos(7), last_action(3), failsafe_steps(1),
     measurement_age(1), time_left(1)]

the commanded EE state of the double integrator (``env.plan_state()``: where the next input
starts, which the measured EE velocity, a mean over the last step, does not give), the arm's
joint angles (where the controller and the shield's link prediction start), the last executed
action (normalised: the applied input / ``a_max``), the fail-safe steps the shield still has
in store (0 without a shield: then a refused proposal means holding still), the age (s) of the
human measurement (0 without a human) and the time (s) left in the episode. ``v0``'s slots keep
their indices in ``v1``, so ``OBS`` and ``SHIELD_ACTIVE`` read both.

``v2`` (``SafeShield/DrawLetter-v2`` and its shielded twin, 52 slots) is ``v1`` followed by::

    [..v1.., progress(1)]

the fraction of the letter's path drawn so far (``info["progress"]``). In v2 the reference slots
and the phase follow the task's own clock, which waits while the robot is held
([`DrawLetter`][safeshield_env.task.DrawLetter]), so a stopped robot finds the letter where it
left it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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

#: Joints of the ``joint_pos`` slot (both shipped robots, Panda and iiwa, have 7).
N_JOINTS = 7

FIELDS_V1: tuple[tuple[str, int], ...] = FIELDS + (
    ("cmd_pos", 3),
    ("cmd_vel", 3),
    ("joint_pos", N_JOINTS),
    ("last_action", 3),
    ("failsafe_steps", 1),
    ("measurement_age", 1),
    ("time_left", 1),
)


@dataclass(frozen=True)
class Layout:
    """A flat observation layout: named slots in order.

    Attributes
    ----------
    fields : tuple of (str, int)
        Slot names and widths, in order.
    slices : dict of str to slice
        ``slices[name]`` indexes the last axis of an observation.
    size : int
        Length of the observation vector.
    """

    fields: tuple[tuple[str, int], ...]
    slices: dict[str, slice] = field(init=False, repr=False)
    size: int = field(init=False)

    def __post_init__(self) -> None:
        out, i = {}, 0
        for name, n in self.fields:
            out[name] = slice(i, i + n)
            i += n
        object.__setattr__(self, "slices", out)
        object.__setattr__(self, "size", i)

    def field(self, obs: np.ndarray, name: str) -> np.ndarray:
        """The slot ``name`` of an observation (works on batches: last axis)."""
        return obs[..., self.slices[name]]


#: Bound of every observation slot.
OBS_BOUND = 1e3
#: Layout of the ``-v0`` ids.
V0 = Layout(FIELDS)
#: Layout of the ``-v1`` ids (``V0`` as a prefix).
V1 = Layout(FIELDS_V1)
#: Layout of ``DrawLetter-v2`` (``V1`` as a prefix).
V2 = Layout(FIELDS_V1 + (("progress", 1),))
#: Layouts by env API version (``EnvConfig.version``).
LAYOUTS: dict[int, Layout] = {0: V0, 1: V1, 2: V2}

#: ``OBS["ee_pos"]`` etc.: slices into the flat observation (last axis); valid for v0 and v1.
OBS: dict[str, slice] = V0.slices
#: Length of the v0 observation vector.
OBS_SIZE: int = V0.size
#: Index of the ``shield_active`` slot (the last element of v0; the same index in v1).
SHIELD_ACTIVE: int = OBS_SIZE - 1


def field(obs: np.ndarray, name: str) -> np.ndarray:
    """The slot ``name`` of an observation (works on batches: last axis; v0 slots)."""
    return obs[..., OBS[name]]
