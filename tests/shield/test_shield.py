"""The shield as a plain object (no env, no Gymnasium): it owns the fail-safe stop, executes a
verified proposal, else the verified stop's next input, else holds still; and its decision
reaches the env bit for bit (``ExactInput``)."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env import ExactInput, Measurement, PlanState, RobotConfig, RobotModel, Shield
from safeshield_env.errors import SafeShieldError
from safeshield_env.shield.config import ShieldConfig

DT = 1.0 / 60.0
ARM = ("shoulder", "elbow", "wrist")
WORKSPACE = (np.array([0.2, -0.6, 0.1]), np.array([0.9, 0.6, 1.2]))


def _shield(people: bool = True) -> Shield:
    robot = RobotConfig()
    model = RobotModel.load(robot.name, dt=DT)
    return Shield(ShieldConfig.load("paper"), DT, robot, model, WORKSPACE, people_present=people)


def _state(shield: Shield, x, v) -> PlanState:
    q = shield.verifier.robot.home.copy()
    return PlanState(np.asarray(x, float), np.asarray(v, float), q, 1.0)


def _arm_at(point, t: float = 1.0) -> Measurement:
    """A still arm whose wrist is at ``point``."""
    wrist = np.asarray(point, float)
    pos = np.stack([wrist + [0.0, 0.0, 0.5], wrist + [0.0, 0.0, 0.25], wrist])
    return Measurement(t, ARM, pos, np.zeros((3, 3)), DT)


def _ee(shield: Shield, state: PlanState) -> np.ndarray:
    return shield.verifier.robot.kinematics.ee_pose(state.q)[0]


def test_without_people_a_valid_proposal_is_executed_exactly():
    shield = _shield(people=False)
    state = _state(shield, [0.5, 0.0, 0.6], [0.0, 0.0, 0.0])
    d = shield.step(state, None, np.array([0.2, 0.0, 0.0]))
    assert d.verified and d.reason == "verified"
    assert np.array_equal(d.input, [2.0, 0.0, 0.0]) and np.array_equal(d.action.input, d.input)
    assert d.failsafe_left == 1  # braking from 2 m/s^2 * dt takes one step


def test_refusals_run_the_verified_stop_then_hold_still():
    shield = _shield(people=False)
    x, v = np.array([0.5, 0.0, 0.6]), np.array([0.3, 0.0, 0.0])
    state = _state(shield, x, v)
    first = shield.step(state, None, np.zeros(3))  # verified: coast, the stop is kept
    stop = first.check.stop
    assert first.verified and len(stop) > 1
    executed = []
    for _ in range(len(stop) + 2):
        d = shield.step(state, None, [np.nan, 0.0, 0.0])  # NaN: never verified
        assert not d.verified and d.reason == "invalid_input"
        executed.append(d.input)
    assert np.array_equal(np.array(executed[: len(stop)]), stop)  # the stop, in order
    assert not np.count_nonzero(executed[len(stop) :])  # used up: at rest, hold still
    assert shield.interventions == len(stop) + 2 and shield.failsafe_left == 0
    shield.reset()
    assert shield.interventions == 0 and shield.failsafe_left == 0


def test_a_person_in_the_way_is_refused_and_check_changes_nothing():
    shield = _shield()
    state = _state(shield, [0.5, 0.0, 0.6], [0.0, 0.0, 0.0])
    near = _arm_at(_ee(shield, state) + [0.05, 0.0, 0.0])
    far = _arm_at(_ee(shield, state) + [3.0, 3.0, 0.0])
    push = np.array([1.0, 0.0, 0.0])
    assert shield.check(state, far, push).verified
    assert not shield.check(state, near, push).verified
    assert shield.interventions == 0  # checking is not stepping
    d = shield.step(state, near, push)
    assert not d.verified and d.reason == "collision" and not np.count_nonzero(d.input)
    assert shield.step(state, None, push).reason == "human_unknown"


@pytest.mark.parametrize("bad", [np.zeros(7), [1, 2], "abc"])
def test_a_wrong_shaped_proposal_is_an_error(bad):
    shield = _shield(people=False)
    with pytest.raises(SafeShieldError, match="action must"):
        shield.step(_state(shield, [0.5, 0.0, 0.6], np.zeros(3)), None, bad)


def test_exact_input_carries_the_input_and_derived_arrays_do_not():
    u = np.array([1e-7, -3.3, 9.999999999])
    a = ExactInput.of(u, 10.0)
    assert np.array_equal(a.input, u) and np.allclose(np.asarray(a), u / 10.0)
    assert a[:2].input is None and (a * 2.0).input is None and np.clip(a, -1, 1).input is None
