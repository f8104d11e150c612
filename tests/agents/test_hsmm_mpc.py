"""HSMMMPCPolicy: SB3 predict interface and via-points around the expected occupancy."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from policies.hsmm_mpc import HSMMMPCPolicy
from policies.models import load_policy_config
from safeshield_env.envs.layout import OBS
from tests.agents.via_checks import assert_same_via_points, random_arm


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    cache = tmp_path_factory.mktemp("models")
    env = gym.make(safeshield_env.ENV_ID, letter="C", human_motion=None)
    # a via-point weight that matters in SI units (the paper's 2e-3 barely moves the plan)
    cfg = dataclasses.replace(load_policy_config("C"), c_x=1e6, R=1e-2, c_x_fraction=None)
    policy = HSMMMPCPolicy.from_env(env, replanning="paper", policy_config=cfg, cache_dir=cache)
    yield env, policy
    env.close()


def _obs_with_arm(obs, shoulder, elbow, wrist):
    o = obs.copy()
    o[OBS["human_pos"]] = np.concatenate([shoulder, elbow, wrist])
    o[OBS["human_vel"]] = 0.0
    return o


def test_predict_is_sb3_compatible(setup):
    env, policy = setup
    obs, _ = env.reset(seed=0)
    batch = np.stack([obs, obs])
    act, state = policy.predict(batch, state=None, episode_start=np.array([True, True]))
    assert act.shape == (2, 3) and act.dtype == np.float32 and len(state) == 2
    act1, _ = policy.predict(batch, state=state, episode_start=np.array([False, False]))
    np.testing.assert_allclose(act1[0], act1[1])  # same inputs, same per-env state
    single, _ = policy.predict(obs, episode_start=np.array([True]))
    assert single.shape == (3,) and np.all(np.abs(single) <= 1.0)


def test_sb3_evaluate_policy_accepts_it(setup):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    _, policy = setup

    def make():
        return gym.make(
            safeshield_env.ENV_ID,
            letter="C",
            human_motion=None,
            max_episode_steps=200,  # the letter's 2.8 s and 0.5 s more
        )

    mean, _ = evaluate_policy(policy, DummyVecEnv([make]), n_eval_episodes=1)
    assert np.isfinite(mean)


def test_via_points_push_the_plan_out_of_the_expected_occupancy(setup):
    env, policy = setup
    obs, _ = env.reset(seed=0)
    policy.reset()
    policy(obs)  # one update of the forward variable
    m = policy.model_for(0)
    xi = np.concatenate([obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]])
    seq = m.predict(policy.horizon)
    _, plan, _ = policy.mpc.solve(xi, seq)
    h = policy.via_steps[0]
    p = plan[h, :3] + policy.ball_offset
    # a still forearm lying across the planned point, the upper arm beside it
    wrist, elbow, shoulder = p + [0.0, 0.05, 0.0], p + [0.0, -0.25, 0.0], p + [0.3, -0.35, 0.2]
    o = _obs_with_arm(obs, shoulder, elbow, wrist)
    vias = policy._via_points(o, plan)
    assert h in vias
    caps = policy.expected_capsules(o, np.array([h]))[0]
    reach = policy.ee_radius + policy.margin
    before = caps.distance_to_points(p).min()
    assert before < reach
    moved = vias[h] + policy.ball_offset
    assert caps.distance_to_points(moved).min() >= reach - 1e-6
    _, replanned, _ = policy.mpc.solve(xi, seq, via_points={k: (v, None) for k, v in vias.items()})
    after = caps.distance_to_points(replanned[h, :3] + policy.ball_offset).min()
    assert after > before + 0.05  # the plan itself moved away from the arm


def test_no_human_no_via_points(setup):
    env, policy = setup
    obs, _ = env.reset(seed=0)
    assert policy.measurement_from_obs(obs) is None
    policy.reset()
    policy(obs)
    assert policy.last_via_points == {}


def _numpy_via_points(policy, obs, plan):
    """C2's via-points from the numpy occupancy (HumanOccupancy.capsules) and the tested
    geometry kernels: the reference of the compiled one-call version."""
    from policies.geometry_kernels import point_capsule_distances, push_out_of_arm

    steps = np.array(policy.via_steps)
    caps = policy.expected_capsules(obs, steps)
    if caps is None:
        return {}
    pts = plan[steps, :3] + policy.ball_offset
    reach = policy.ee_radius + policy.margin
    hit = np.any(point_capsule_distances(pts, caps.a, caps.b, caps.radius) < reach, axis=1)
    x_now = obs[OBS["ee_pos"]] + policy.ball_offset
    out = {}
    for j in np.flatnonzero(hit):
        moved = push_out_of_arm(pts[j], x_now, caps.a[j], caps.b[j], caps.radius[j], reach)
        if moved is not None:
            out[int(steps[j])] = moved - policy.ball_offset
    return out


def test_compiled_via_points_equal_the_numpy_occupancy_reference(setup):
    env, policy = setup
    obs, _ = env.reset(seed=0)
    policy.reset()
    policy(obs)
    xi = np.concatenate([obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]])
    _, plan, _ = policy.mpc.solve(xi, policy.model_for(0).predict(policy.horizon))
    rng = np.random.default_rng(7)
    moved = 0
    for _ in range(300):
        p = plan[policy.via_steps[rng.integers(len(policy.via_steps))], :3] + policy.ball_offset
        o = _obs_with_arm(obs, *random_arm(rng, p, 0.15))
        o[OBS["human_vel"]] = rng.normal(0.0, 0.5, 9)
        want = _numpy_via_points(policy, o, plan)
        moved += assert_same_via_points(policy._via_points(o, plan), want, atol=1e-9)
    assert moved > 50  # the scenes do exercise the move
    # an unknown (NaN) arm gives no via-points (the numpy path's "everything" capsules would
    # push to infinity; the env never puts NaN in the observation: no human reads as zeros)
    o = _obs_with_arm(obs, *(np.full(3, np.nan),) * 3)
    assert policy._via_points(o, plan) == {}
