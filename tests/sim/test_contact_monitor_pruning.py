"""The contact monitor prunes its queries at a substep with the body's pose at that substep, not
an earlier one: a body part that is far from every link at one substep and on a link at the
next (a fast hand; here, one that is there at a single substep instant only) is counted.
Pruning with the previous substep's pose skips the query at the substep of the contact and
misses it, whatever slack the links' bounding spheres have."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.robot.command import ExactInput

#: Far from every link: 3 m in front of the robot.
FAR = np.array([3.0, 0.0, 1.0])
STEP = 3  # the control step (from 0) with the contact
LINK = 4  # the link box the forearm goes through
NAMES = ("shoulder", "elbow", "wrist")


def _limb(elbow: np.ndarray) -> np.ndarray:
    """A horizontal arm 0.6 m long (shoulder, elbow, wrist rows), its elbow at ``elbow``."""
    return np.array([elbow + [0.0, -0.3, 0.0], elbow, elbow + [0.0, 0.3, 0.0]])


class _Flash:
    """A scripted person: a limb far from the robot at every instant but ``at`` (s, within
    1e-7 s), where its elbow is at ``touch`` (None: always far)."""

    source = "flash"
    names = NAMES

    def __init__(self, touch: np.ndarray | None, at: float):
        self._far, self._at = _limb(FAR), at
        self._near = self._far if touch is None else _limb(touch)
        self.keypoints = {n: np.tile(self._far[k], (2, 1)) for k, n in enumerate(NAMES)}

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        times = np.asarray(times, dtype=float)
        out = np.broadcast_to(self._far, (times.size, 3, 3)).copy()
        out[np.abs(times - self._at) < 1e-7] = self._near
        return out

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        pos = self.positions_many(np.array([time]))[0]
        return pos if names is None else pos[[NAMES.index(n) for n in names]]

    def on_env_reset(self, robot, rng) -> None:
        pass


def _env(motion, control: str) -> DrawLetterEnv:
    return DrawLetterEnv(
        letter="M", robot={"control": control}, motion=motion, terminate_on_collision=False
    )


def _run(control: str, substep: int | None) -> list[float]:
    """The costs of the first steps with the arm moving (EE at 5 cm/s) beside a limb that
    flashes onto link ``LINK`` at substep ``substep`` (1 to n) of step ``STEP`` only (None: the
    limb stays far)."""
    probe = _env(_Flash(None, -1.0), control)
    probe.reset(seed=0)
    lo, hi = probe.arm.link_boxes()[LINK]
    n, dt = probe.robot_config.substeps, probe.dt
    probe.close()
    at = STEP * dt + (substep or 0) * dt / n
    env = _env(_Flash(None if substep is None else 0.5 * (lo + hi), at), control)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.reset(seed=0)
            env.integrator.v[:] = [0.0, 0.05, 0.0]
            a_max = env.robot_config.a_max
            costs = []
            for k in range(STEP + 3):
                costs.append(env.step(ExactInput.of(np.zeros(3), a_max))[4]["cost"])
                touching = k == STEP and substep == n  # the flash at the step's end
                assert (env.human_distance() < 0.0) == touching
        return costs
    finally:
        env.close()


@pytest.mark.parametrize("control", ["kinematic", "dynamic"])
@pytest.mark.parametrize("substep", [2, 3, 4])
def test_contact_at_one_substep_is_counted(control, substep):
    """The limb is far at substep ``substep - 1`` (and at every instant between) and on a link
    at ``substep``: that step, and no other, costs 1."""
    costs = _run(control, substep)
    want = [0.0] * len(costs)
    want[STEP] = 1.0
    assert costs == want, costs


def test_no_flash_no_contact():
    """The same arm motion beside the limb left far: no cost (the contact above is the
    flash's)."""
    assert _run("kinematic", None) == [0.0] * (STEP + 3)
