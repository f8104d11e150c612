"""The v1 observation (``safeshield_env.envs.observation`` / ``layout``): Markov, it tells apart
histories that v0 confuses, and its slots hold the state they name."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_V1_ID,
)
from safeshield_env.envs.layout import V0, V1
from safeshield_env.envs.make import make_env
from safeshield_env.shield import shield_of
from tests.episodes import DT, still_human


def test_v1_observation_tells_apart_histories_that_v0_confuses():
    """Issue 19's pair: inputs differing along (1, -3, 4) leave position and the step's mean
    velocity equal (the double integrator: dx3 ~ 5 d1 + 3 d2 + d3 = 0, mean v3 ~ 2 d1 + 2 d2 +
    d3 = 0) while the commanded velocity differs by 2 dt a_max 0.1 = 0.033 m/s."""
    d = np.array([0.0, 1.0, 0.0])
    histories = {"rest": [np.zeros(3)] * 3, "moved": [0.1 * c * d for c in (1, -3, 4)]}
    v0, v1, cmd_v = {}, {}, {}
    for name, actions in histories.items():
        for version, out in ((0, v0), (1, v1)):
            env = gym.make(
                safeshield_env.ENV_ID if version == 0 else DRAW_LETTER_V1_ID, human_motion=None
            )
            env.reset(seed=0)
            for a in actions:
                obs, *_ = env.step(a.astype(np.float32))
            out[name] = obs
            cmd_v[name] = env.unwrapped.plan_state()[1]
            env.close()
    np.testing.assert_allclose(v0["rest"], v0["moved"], atol=1e-5, rtol=0)
    np.testing.assert_allclose(np.linalg.norm(cmd_v["moved"] - cmd_v["rest"]), 1 / 30, rtol=1e-6)
    # v1 keeps v0's slots and adds the state that tells them apart
    np.testing.assert_array_equal(v1["rest"][: V0.size], v0["rest"])
    gap = np.abs(V1.field(v1["moved"], "cmd_vel") - V1.field(v1["rest"], "cmd_vel"))
    assert gap.max() == pytest.approx(1 / 30, rel=1e-5)
    np.testing.assert_allclose(V1.field(v1["moved"], "cmd_vel"), cmd_v["moved"], atol=1e-7)


def test_v1_slots_hold_the_state(tmp_path):
    """cmd state = plan_state, last action = the executed one, the time left counts down, the
    measurement's age grows with latency, and the shield's fail-safe steps while it stops."""
    env = make_env(
        True,
        env_id=DRAW_LETTER_V1_ID,
        human_motion=still_human(tmp_path, [3.0, 3.0, 0.0]),
        sensor={"latency": 0.05},
    )
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    assert V1.field(obs, "time_left")[0] == pytest.approx(10.0)
    a = np.array([0.5, -0.2, 0.1], np.float32)
    obs, *_ = env.step(a)
    x, v = base.plan_state()
    np.testing.assert_allclose(V1.field(obs, "cmd_pos"), x, atol=1e-6)
    np.testing.assert_allclose(V1.field(obs, "cmd_vel"), v, atol=1e-7)
    np.testing.assert_allclose(V1.field(obs, "joint_pos"), base.joint_positions(), atol=1e-6)
    np.testing.assert_allclose(V1.field(obs, "last_action"), a, atol=1e-7)
    assert V1.field(obs, "time_left")[0] == pytest.approx(10.0 - DT, abs=1e-5)
    age = V1.field(obs, "measurement_age")[0]
    assert age == pytest.approx(base.time - base.measurement.stamp, abs=1e-6) and age >= 0.05 - 1e-9
    # the verified proposal's stop is in store: braking from |v| at a_brake takes these steps
    assert V1.field(obs, "failsafe_steps")[0] == shield_of(env).shield.failsafe_left > 0
    env.close()
