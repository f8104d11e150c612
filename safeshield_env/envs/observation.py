"""The flat observation, filled slot by slot from the layout ([`safeshield_env.envs.layout`][]).

The env writes 0 in the shield's slots (``shield_active``, v1's ``failsafe_steps``); a shield
around it writes its own status there on the way up, so the spaces are the same with and
without one.
"""

from __future__ import annotations

import numpy as np

from safeshield_env.envs.layout import OBS, OBS_BOUND, Layout
from safeshield_env.human.motion import ARM
from safeshield_env.human.sensor import Measurement
from safeshield_env.sim.robot import SimRobot

# The observation's slots, looked up once (v0's, kept in v1).
_EE_POS, _EE_VEL, _PHASE = OBS["ee_pos"], OBS["ee_vel"], OBS["phase"]
#: The measured arm's positions and velocities, side by side in the observation.
_HUMAN_SLOTS = slice(OBS["human_pos"].start, OBS["human_vel"].stop)
#: The reference's position and velocity, side by side.
_REF = slice(OBS["ref_pos"].start, OBS["ref_vel"].stop)


class ObservationBuilder:
    """Builds the flat observation of one layout.

    Parameters
    ----------
    layout : Layout
        The version's layout (v0: 32 slots, v1: 51, v2: 52; the env writes v2's ``progress``
        after the task's update).
    observe_human : bool
        Whether the measured arm fills its slots (zeros otherwise).
    """

    def __init__(self, layout: Layout, observe_human: bool):
        self.layout = layout
        self.observe_human = observe_human
        self._v1 = "cmd_pos" in layout.slices
        self._rows_for: tuple[str, ...] | None = None  # the measurement's names of _arm_rows
        self._arm_rows: list[int] = []

    def build(
        self,
        robot: SimRobot,
        measurement: Measurement | None,
        reference: tuple[np.ndarray, float],
        time: float,
        time_left: float,
        last_action: np.ndarray,
    ) -> np.ndarray:
        """The observation now: the robot, the latest measurement, the task's ``reference``
        ``(xi, phase)``, env ``time``, the episode's ``time_left`` and the last executed
        action (v1)."""
        ee_x, ee_v = robot.arm.ee_state()
        obs = np.zeros(self.layout.size, dtype=np.float32)
        obs[_EE_POS] = ee_x
        obs[_EE_VEL] = ee_v
        m = measurement
        if m is not None and self.observe_human:
            self._human(obs, m)
        obs[_REF] = reference[0]
        obs[_PHASE] = reference[1]
        if self._v1:
            sl = self.layout.slices
            obs[sl["cmd_pos"]] = robot.integrator.x
            obs[sl["cmd_vel"]] = robot.integrator.v
            obs[sl["joint_pos"]] = robot.arm.q
            obs[sl["last_action"]] = last_action
            obs[sl["measurement_age"]] = 0.0 if m is None else time - m.stamp
            obs[sl["time_left"]] = time_left
        np.maximum(obs, -OBS_BOUND, out=obs)
        return np.minimum(obs, OBS_BOUND, out=obs)  # np.clip's values, less per-call overhead

    def _human(self, obs: np.ndarray, m: Measurement) -> None:
        if m.names is not self._rows_for:  # the arm's rows, once per set of names
            self._rows_for, self._arm_rows = m.names, [m.index(nm) for nm in ARM]
        idx = self._arm_rows
        human = obs[_HUMAN_SLOTS]
        human[:9] = m.pos[idx].reshape(-1)
        human[9:] = m.vel[idx].reshape(-1)
        # A NaN measurement stays NaN-free in the observation (zeros), the shield reads the
        # Measurement itself and stops on NaN (an infinite one is clipped below, as
        # np.nan_to_num's largest float would be).
        human[np.isnan(human)] = 0.0
