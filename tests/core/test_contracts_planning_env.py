"""The planner-facing contract of the drawing env (safeshield_env.contracts.PlanningEnv)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import REACH_V1_ID
from safeshield_env.contracts import PlanningContext
from safeshield_env.errors import SafeShieldError


def test_planning_context_is_the_envs_own_data_frozen_and_copied():
    env = gym.make(safeshield_env.ENV_ID, letter="C", human_motion=None)
    base = env.unwrapped
    ctx = base.planning_context()
    assert isinstance(ctx, PlanningContext)
    assert ctx.demos is base.demos and ctx.demos.letter == "C"
    np.testing.assert_array_equal(ctx.reference, base.ref)
    assert ctx.dt == base.dt and ctx.robot is base.cfg.robot
    assert ctx.sensor_rate_hz == base.cfg.human.sensor.rate_hz
    offset, radius = base.ee_ball()
    np.testing.assert_array_equal(ctx.ee_ball_offset, offset)
    assert ctx.ee_ball_radius == radius
    assert np.isclose(np.linalg.norm(ctx.plane_normal), 1.0)
    lo, hi = ctx.workspace
    assert np.all(lo < hi)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctx.dt = 1.0  # type: ignore[misc]
    ctx.reference[0] += 1.0  # a copy: the env's reference is untouched
    assert not np.array_equal(ctx.reference[0], base.ref[0])
    env.close()


def test_planning_context_needs_the_drawing_task():
    env = gym.make(REACH_V1_ID, human_motion=None)
    with pytest.raises(SafeShieldError, match="planning_context.*reach"):
        env.unwrapped.planning_context()
    env.close()
