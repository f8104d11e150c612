"""The robot: input saturation, the double integrator, and the EE ball covering the hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.sim.client import Client
from safeshield_env.sim.robot import ROBOTS, Arm, DoubleIntegrator, RobotConfig, saturate

vec = st.lists(st.floats(-20, 20), min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None)
@given(v=vec, u=vec)
def test_saturation_keeps_speed_and_axis_limits(v, u):
    v_max, a_max, dt = 1.0, 10.0, 1 / 60
    n = np.linalg.norm(v)
    if n > v_max:
        v = v / n * v_max
    s = saturate(v, u, dt, a_max, v_max)
    assert np.all(np.abs(s) <= a_max + 1e-12)
    assert np.linalg.norm(v + s * dt) <= v_max + 1e-9


@settings(max_examples=200, deadline=None)
@given(v=vec, c=st.floats(0.0, 1.0))
def test_braking_inputs_pass_unchanged(v, c):
    v = v / max(np.linalg.norm(v), 1e-9) * 0.9
    u = -c * 10.0 * v / max(np.linalg.norm(v), 1e-9)
    np.testing.assert_array_equal(saturate(v, u, 1 / 60, 10.0, 1.0), u)


def test_double_integrator_is_exact():
    d = DoubleIntegrator(0.1)
    d.reset(np.zeros(3), np.array([1.0, 0, 0]))
    d.step(np.array([2.0, 0, 0]))
    np.testing.assert_allclose(d.x, [0.1 + 0.5 * 2 * 0.01, 0, 0])
    np.testing.assert_allclose(d.v, [1.2, 0, 0])


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("target", [(0.5, 0.1, 0.45), (0.4, -0.2, 0.3), (0.6, 0.2, 0.6)])
def test_robot_ball_encloses_the_links_near_the_ee(name, target):
    """Probe points near the EE: every one touching a link of the ball lies in the ball."""
    client = Client()
    try:
        arm = Arm(client, RobotConfig(name=name))
        arm.reset(np.array(target))
        ee, _ = arm.ee_state()
        centre = ee + arm.ball_offset
        probe = client.createMultiBody(
            0, client.createCollisionShape(client.GEOM_SPHERE, radius=1e-3)
        )
        rng = np.random.default_rng(0)
        hits = 0
        half = 1.3 * arm.ball_radius  # probe a cube around the ball
        for q in centre + rng.uniform(-half, half, (6000, 3)):
            client.resetBasePositionAndOrientation(probe, q.tolist(), [0, 0, 0, 1])
            for cp in client.getClosestPoints(arm.body, probe, 0.0):
                if cp[3] in arm.ball_links:
                    hits += 1
                    assert np.linalg.norm(q - centre) <= arm.ball_radius
        assert hits > 20  # the probe did find the hand
    finally:
        client.disconnect()
