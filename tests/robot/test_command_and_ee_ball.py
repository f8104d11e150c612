"""The robot: input saturation, the double integrator, and the EE ball covering the hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from safeshield_env.robot import ROBOT_SPECS, DoubleIntegrator, RobotConfig, RobotModel, saturate
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.simulation import Simulation

vec = st.lists(st.floats(-20, 20), min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None)
@given(v=vec, u=vec)
def test_saturation_keeps_speed_and_axis_limits(v, u):
    v_max, a_max, dt = 1.0, 10.0, 1 / 60
    n = np.linalg.norm(v)
    if n > v_max:
        v = v / n * v_max
    s = saturate(np.zeros(3), v, u, dt, a_max, v_max)
    assert np.all(np.abs(s) <= a_max + 1e-12)
    assert np.linalg.norm(v + s * dt) <= v_max + 1e-9


@settings(max_examples=200, deadline=None)
@given(v=vec, c=st.floats(0.01, 1.0))
@example(v=np.array([0.0, 1.0, 5e-324]), c=0.03125)  # an axis whose input underflows to 0
def test_braking_inputs_pass_unchanged(v, c):
    """Stop inputs -c a_max v/|v| (c > 0: every moving axis decelerates) are kept as they are."""
    v = v / max(np.linalg.norm(v), 1e-9) * 0.9
    u = -c * 10.0 * v / max(np.linalg.norm(v), 1e-9)
    box = (np.full(3, -0.01), np.full(3, 0.01))  # even where the box would demand more
    np.testing.assert_array_equal(saturate(np.zeros(3), v, u, 1 / 60, 10.0, 1.0, box), u)


def test_double_integrator_is_exact():
    d = DoubleIntegrator(0.1)
    d.reset(np.zeros(3), np.array([1.0, 0, 0]))
    d.step(np.array([2.0, 0, 0]))
    np.testing.assert_allclose(d.x, [0.1 + 0.5 * 2 * 0.01, 0, 0])
    np.testing.assert_allclose(d.v, [1.2, 0, 0])


@pytest.mark.parametrize("name", sorted(ROBOT_SPECS))
@pytest.mark.parametrize("target", [(0.5, 0.1, 0.45), (0.4, -0.2, 0.3), (0.6, 0.2, 0.6)])
def test_robot_ball_encloses_the_links_near_the_ee(name, target):
    """Probe points near the EE: every one touching a link of the ball lies in the ball."""
    with Simulation() as sim:
        arm = Arm(sim, RobotConfig(name=name), RobotModel.load(name))
        arm.reset(np.array(target))
        ee, _ = arm.ee_state()
        centre = ee + arm.ball_offset
        probe = sim.add_shape("sphere", 1e-3)
        rng = np.random.default_rng(0)
        hits = 0
        half = 1.3 * arm.ball_radius  # probe a cube around the ball
        for q in centre + rng.uniform(-half, half, (6000, 3)):
            sim.set_base_poses([probe], q[None])
            for cp in sim.closest_points(arm.body, probe, 0.0):
                if cp.link_a in arm.ball_links:
                    hits += 1
                    assert np.linalg.norm(q - centre) <= arm.ball_radius
        assert hits > 20  # the probe did find the hand


@pytest.mark.parametrize("name", sorted(ROBOT_SPECS))
def test_ik_tracks_everywhere_in_the_workspace_box(name):
    with Simulation() as sim:
        arm = Arm(sim, RobotConfig(name=name), RobotModel.load(name))
        lo, hi = arm.workspace
        grid = np.stack(np.meshgrid(*[np.linspace(lo[i], hi[i], 4) for i in range(3)]), -1)
        for p in grid.reshape(-1, 3):
            arm.reset(p)
            assert np.linalg.norm(arm.ee_state()[0] - p) < 2e-3, p


def test_random_actions_keep_the_command_in_the_box_and_tracked():
    import gymnasium as gym

    import safeshield_env

    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    env.reset(seed=1)
    env.action_space.seed(1)
    lo, hi = env.unwrapped.arm.workspace
    worst = 0.0
    for _ in range(1000):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        x, _ = env.unwrapped.plan_state()
        assert np.all(x >= lo - 1e-6) and np.all(x <= hi + 1e-6)
        worst = max(worst, info["ee_tracking_error"])
        if term or trunc:
            env.reset()
    # the robot ball leaves 0.04 m for the arm's error against the command (0.19 - 0.147 m)
    assert worst < 0.04
    env.close()


def _numpy_saturate(x, v, u, dt, a_max, v_max, box=None):
    """The numpy reference of the compiled saturate (its first version)."""
    u = np.clip(u, -a_max, a_max)
    # A stop input (the shape of every fail-safe stop step): along -v, decelerating without
    # reversing within the step. Tested on vectors, not per axis: a per-axis sign test fails on
    # components that underflow to zero.
    nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    along = float(np.linalg.norm(np.cross(u, v))) <= 1e-9 * nu * nv
    if along and float(u @ v) < 0.0 and nu * dt <= nv * (1.0 + 1e-9):
        return u
    v1 = v + u * dt
    s1 = float(np.linalg.norm(v1))
    if s1 > v_max and s1 > float(np.linalg.norm(v)):
        # Largest scale c in [0, 1] with |v + c u dt| <= v_max (v itself is within the limit).
        a, b, c0 = float(u @ u) * dt * dt, 2.0 * float(v @ u) * dt, float(v @ v) - v_max * v_max
        disc = max(b * b - 4 * a * c0, 0.0)
        c = (-b + np.sqrt(disc)) / (2 * a) if a > 0 else 0.0
        u = u * min(max(c, 0.0), 1.0)
    if box is None:
        return u
    lo, hi = box
    v1 = v + u * dt
    x1 = x + v * dt + 0.5 * u * dt * dt
    # signed stopping distance after the step when braking at a_max in whole control steps
    reach = np.sign(v1) * (v1 * v1 / (2.0 * a_max) + 0.5 * np.abs(v1) * dt)
    out = (x1 + reach > hi) | (x1 + reach < lo)
    if np.any(out):
        u = u.copy()
        # brake on those axes, without reversing within the step
        u[out] = -np.sign(v[out]) * np.minimum(a_max, np.abs(v[out]) / dt)
    return u


def test_compiled_saturate_equals_the_numpy_reference():
    rng = np.random.default_rng(5)
    box = (np.array([0.2, -0.4, 0.3]), np.array([0.8, 0.4, 0.9]))
    dt, a_max, v_max = 1 / 60, 10.0, 1.0
    for i in range(3000):
        x = rng.uniform(0.1, 0.9, 3)
        v = rng.uniform(-1.0, 1.0, 3) * (i % 3 != 0)
        u = rng.uniform(-15.0, 15.0, 3)
        if i % 5 == 0:  # stop inputs along -v
            u = -v * rng.uniform(0.0, 1.2) / dt
        b = box if i % 2 else None
        want = _numpy_saturate(x, v, u, dt, a_max, v_max, b)
        np.testing.assert_allclose(
            saturate(x, v, u, dt, a_max, v_max, b), want, rtol=1e-12, atol=1e-12
        )
    with pytest.raises(ValueError, match="shape"):
        saturate(np.zeros(3), np.zeros(3), np.zeros(4), 1 / 60, 10.0, 1.0)
