"""When the arm counts as moving for the contact cost (``info["cost"]``): under ``control:
dynamic`` a joint speed above ``MOVING_JOINT_SPEED`` (1e-3 rad/s), under ``control: kinematic``
any joint change. An arm creeping through a person's forearm: at ~3e-2 rad/s it moves (cost
1), at ~3e-4 rad/s it is still (cost 0) under dynamic control; under kinematic control both
move."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.human.motion import HumanMotion
from safeshield_env.robot.command import ExactInput

LINK = 4  # the link box the forearm goes through


def _limb(elbow: np.ndarray) -> HumanMotion:
    """A still, horizontal arm 0.6 m long, its elbow at ``elbow``."""
    kp = {"shoulder": elbow + [0.0, -0.3, 0.0], "elbow": elbow, "wrist": elbow + [0.0, 0.3, 0.0]}
    return HumanMotion(
        t=np.array([0.0, 100.0]), keypoints={k: np.tile(v, (2, 1)) for k, v in kp.items()}
    )


def _env(motion, control: str) -> DrawLetterEnv:
    return DrawLetterEnv(
        letter="M", robot={"control": control}, motion=motion, terminate_on_collision=False
    )


def _creep(control: str, ee_speed: float, steps: int = 6) -> tuple[list[float], float, float]:
    """The arm's EE commanded at ``ee_speed`` (m/s, +z) with a still forearm through link
    ``LINK`` from the start. Returns the steps' costs and the smallest and largest joint speed
    (rad/s) at a step's end (dynamic control)."""
    probe = _env(_limb(np.array([3.0, 0.0, 1.0])), control)
    probe.reset(seed=0)
    lo, hi = probe.arm.link_boxes()[LINK]
    probe.close()
    env = _env(_limb(0.5 * (lo + hi)), control)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.reset(seed=0)
            assert env.human_distance() < -0.05  # the forearm goes through the link
            env.integrator.v[:] = [0.0, 0.0, ee_speed]
            a_max = env.robot_config.a_max
            costs, speeds = [], []
            for _ in range(steps):
                costs.append(env.step(ExactInput.of(np.zeros(3), a_max))[4]["cost"])
                speeds.append(env.tracking.speed)  # the last physics step's (dynamic)
        return costs, min(speeds), max(speeds)
    finally:
        env.close()


def test_creeping_arm_counts_as_moving_under_dynamic_control():
    """~3e-2 rad/s (an order of magnitude above the threshold, one below 1e-1): every step
    with the contact costs 1."""
    costs, slow, fast = _creep("dynamic", 1e-2)
    assert 5e-3 < slow <= fast < 5e-2, (slow, fast)
    assert costs == [1.0] * len(costs)


def test_nearly_still_arm_is_still_under_dynamic_control():
    """~3e-4 rad/s (below the threshold): the contact costs nothing."""
    costs, slow, fast = _creep("dynamic", 1e-4)
    assert 5e-5 < slow <= fast < 7e-4, (slow, fast)
    assert costs == [0.0] * len(costs)


@pytest.mark.parametrize("ee_speed", [1e-2, 1e-4])
def test_any_joint_change_is_moving_under_kinematic_control(ee_speed):
    """Kinematic control has no speed threshold: the joints change, so the contact costs 1."""
    costs, _, _ = _creep("kinematic", ee_speed)
    assert costs == [1.0] * len(costs)
