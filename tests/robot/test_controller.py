"""The shared task-space controller: determinism, convergence, limits, no drift."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.errors import SafeShieldError
from safeshield_env.robot import ROBOT_SPECS, Controller, ControllerConfig, RobotModel, saturate

ROBOT_NAMES = sorted(ROBOT_SPECS)
DT, A_MAX, V_MAX = 1.0 / 60.0, 10.0, 1.0


def workspace(name: str) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = ROBOT_SPECS[name].workspace
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def random_commands(name: str, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Commanded EE positions of a run of random full-scale accelerations through the env's
    saturation (workspace box, 1 m/s, 10 m/s^2), and whether each step moves (the env holds
    the arm on steps with ``u = 0`` and ``v = 0``)."""
    box = workspace(name)
    rng = np.random.default_rng(seed)
    x, v = 0.5 * (box[0] + box[1]), np.zeros(3)
    xs, moves = np.empty((steps, 3)), np.empty(steps, dtype=bool)
    for k in range(steps):
        u = saturate(x, v, rng.uniform(-A_MAX, A_MAX, 3), DT, A_MAX, V_MAX, box)
        moves[k] = bool(np.any(u) or np.any(v))
        x, v = x + v * DT + 0.5 * u * DT * DT, v + u * DT
        xs[k] = x
    return xs, moves


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_step_and_rollout_are_bit_identical_on_repeat(name):
    model = RobotModel.load(name)
    ctl = model.controller
    rng = np.random.default_rng(0)
    q0 = ctl.solve(np.mean(workspace(name), axis=0))
    x0 = model.kinematics.ee_pose(q0)[0]
    xs = x0 + np.cumsum(rng.uniform(-0.01, 0.01, (8, 3)), axis=0)
    a, b = ctl.rollout(q0, xs), ctl.rollout(q0.copy(), xs.copy())
    assert np.array_equal(a, b)
    q = q0
    for k, x in enumerate(xs):  # the rollout is the step, applied in turn
        q = ctl.step(q, x)
        assert np.array_equal(q, a[k])
    # a second controller built from copies of the arrays predicts the same bits
    c = model.chain
    chain = type(model.chain_arrays)(*(np.array(arr) for arr in model.chain_arrays))
    other = Controller(chain, c.lower, c.upper, c.velocity, model.home.copy(),
                       model.ee_rotation.copy(), ctl.config)  # fmt: skip
    assert np.array_equal(other.rollout(q0, xs), a)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_solve_converges_to_a_fixed_point_of_the_step(name):
    model = RobotModel.load(name)
    ctl = model.controller
    lo, hi = workspace(name)
    rng = np.random.default_rng(1)
    for x in rng.uniform(lo, hi, (6, 3)):
        q = ctl.solve(x)
        pos, rot = model.kinematics.ee_pose(q)
        np.testing.assert_allclose(pos, x, atol=1e-8)
        np.testing.assert_allclose(rot, model.ee_rotation, atol=1e-8)
        assert np.all(q >= model.chain.lower) and np.all(q <= model.chain.upper)
        # at its reset pose, a step toward the same point does not move the arm
        np.testing.assert_allclose(ctl.step(q, x), q, atol=1e-8)


def test_solve_raises_for_an_unreachable_point():
    ctl = RobotModel.load("panda").controller
    with pytest.raises(SafeShieldError, match=r"controller.solve: .*EE \[2.0, 0.0, 0.5\]"):
        ctl.solve(np.array([2.0, 0.0, 0.5]))


@pytest.mark.parametrize("name", ROBOT_NAMES)
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    reach=st.sampled_from([0.005, 0.05, 0.5, 3.0]),
)
def test_joint_position_and_speed_limits_hold(name, seed, reach):
    """Any command, near or absurdly far: each joint stays within its position limits and moves
    at most qdot_max dt per step."""
    model = RobotModel.load(name)
    ctl = model.controller
    rng = np.random.default_rng(seed)
    # random joints near the position limits too
    q = rng.uniform(model.chain.lower, model.chain.upper)
    x = model.kinematics.ee_pose(q)[0] + rng.normal(size=3) * reach
    for q_next in ctl.rollout(q, np.repeat(x[None], 5, axis=0)):
        assert np.all(np.abs(q_next - q) <= ctl.limits[2] * (1 + 1e-12))
        assert np.all(q_next >= model.chain.lower) and np.all(q_next <= model.chain.upper)
        q = q_next


def test_speed_limit_scales_the_whole_step():
    """A limited step keeps its direction in joint space (the arm lags along its path)."""
    model = RobotModel.load("panda")
    ctl = model.controller
    q = ctl.solve(np.array([0.45, 0.0, 0.4]))
    x_far = np.array([0.45, 0.25, 0.4])
    slow = RobotModel.load("panda", ControllerConfig(velocity_scale=1e-3)).controller
    free = RobotModel.load("panda", ControllerConfig(velocity_scale=1e3)).controller
    assert ctl.config.velocity_scale == 2.5  # the Panda's default (model.ROBOT_SPECS)
    d_slow, d_free = slow.step(q, x_far) - q, free.step(q, x_far) - q
    assert np.max(np.abs(d_slow) / slow.limits[2]) == pytest.approx(1.0)
    unit = [d / np.linalg.norm(d) for d in (d_slow, d_free)]
    np.testing.assert_allclose(unit[0], unit[1], rtol=0, atol=1e-9)
    assert ctl.limits[2] == pytest.approx(model.velocity_limits * 2.5 * DT)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_no_drift_over_20000_random_steps(name):
    """Random full-scale accelerations for 20,000 steps (5.6 min) in the env's workspace box:
    the EE tracks the command to the millimetre, and the posture stays the one the controller
    converges to for the current EE point (bounded lag in the null space, no accumulation)."""
    model = RobotModel.load(name)
    ctl = model.controller
    xs, moves = random_commands(name, 20000, seed=7)
    assert moves.mean() > 0.99
    q0 = ctl.solve(np.mean(workspace(name), axis=0))
    qs = ctl.rollout(q0, xs[moves])
    err = np.array([np.linalg.norm(model.kinematics.ee_pose(q)[0] - x)
                    for q, x in zip(qs, xs[moves])])  # fmt: skip
    assert err.max() < 2e-3 and np.percentile(err, 99) < 1e-3
    for k in range(999, len(qs), 1000):
        lag = np.abs(qs[k] - ctl.solve(xs[moves][k], qs[k]))
        assert lag.max() < 0.1, (k, lag)
    assert np.all(np.abs(qs - model.home).max(axis=0) < 1.3)
