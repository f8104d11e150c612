"""``TrackingMonitor``'s settle check with a real ``settle_time``: once the commanded path has
rested for longer than ``settle_time`` the arm must be still (joint speeds at or below
``still_speed``), and moving before that is allowed. The dynamic-control tests run with
``settle_time = 0`` or never move after it, so a settle check at any multiple of the settle
time passed them."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.robot.config import DYNAMIC_TRACKING
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.tracking import TrackingMonitor
from safeshield_env.sim.robot import MOVING_JOINT_SPEED

H = 1.0 / 240.0  # one physics step (s): 60 Hz control, 4 substeps


def _monitor(settle_time: float) -> tuple[TrackingMonitor, np.ndarray]:
    model = RobotModel.load("panda")
    # a bound no error reaches: only the settle check can fail
    mon = TrackingMonitor(model, 10.0, settle_time, MOVING_JOINT_SPEED)
    mon.reset()
    return mon, model.home.copy()


def _rest_then_move(mon: TrackingMonitor, q: np.ndarray, rest_steps: int, speed: float) -> bool:
    """The commanded path moves for a step, then rests ``rest_steps`` physics steps with the
    arm still; then one more resting step with the arm moving at ``speed`` rad/s. Returns that
    step's check."""
    still, moving = np.zeros(q.size), np.zeros(q.size)
    moving[3] = speed
    assert mon.check(q, q, moving, rest=False, h=H)  # moving along a moving path: fine
    for _ in range(rest_steps):
        assert mon.check(q, q, still, rest=True, h=H)
    return mon.check(q, q, moving, rest=True, h=H)


@pytest.mark.parametrize("settle_time", [DYNAMIC_TRACKING["panda"][1], 0.05, 0.1])
def test_moving_after_the_settle_time_fails(settle_time):
    """Moving once the path has rested a little longer than ``settle_time`` (twice it, and one
    step past it) fails the check and counts a violation; well before 10x the settle time."""
    for rest_for in (2.0 * settle_time, settle_time + H):
        mon, q = _monitor(settle_time)
        steps = int(np.ceil(rest_for / H)) - 1  # the moving step is the last resting one
        assert steps * H + H < 10.0 * settle_time
        assert not _rest_then_move(mon, q, steps, 10 * MOVING_JOINT_SPEED), rest_for
        assert mon.violations == 1 and mon.step_exceeded
        assert mon.speed == pytest.approx(10 * MOVING_JOINT_SPEED)


@pytest.mark.parametrize("settle_time", [DYNAMIC_TRACKING["panda"][1], 0.05, 0.1])
def test_moving_within_the_settle_time_is_allowed(settle_time):
    """Moving up to ``settle_time`` after the path comes to rest holds (the arm settles),
    including the step that ends exactly at it; a speed at the threshold is still."""
    mon, q = _monitor(settle_time)
    steps = int(np.floor(settle_time / H + 1e-9)) - 1
    assert _rest_then_move(mon, q, steps, 10 * MOVING_JOINT_SPEED)
    assert mon.violations == 0
    # past the settle time the arm at exactly the still speed counts as still
    mon, q = _monitor(settle_time)
    assert _rest_then_move(mon, q, 3 * steps, MOVING_JOINT_SPEED)
    assert mon.violations == 0


def test_the_settle_clock_restarts_when_the_path_moves():
    """A moving path resets the rest clock: the arm may move for ``settle_time`` again."""
    settle = 0.05
    mon, q = _monitor(settle)
    still, moving = np.zeros(q.size), np.zeros(q.size)
    moving[0] = 0.1
    for _ in range(40):  # long at rest, still: fine
        assert mon.check(q, q, still, rest=True, h=H)
    assert not mon.check(q, q, moving, rest=True, h=H)
    assert mon.check(q, q, moving, rest=False, h=H)  # the path moves again
    for _ in range(int(settle / H) - 1):
        assert mon.check(q, q, moving, rest=True, h=H)
    assert not mon.check(q, q, moving, rest=True, h=H + 1e-3)
    assert mon.violations == 2
    mon.reset()
    assert mon.violations == 0 and not mon.step_exceeded
