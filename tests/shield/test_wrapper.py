"""ShieldWrapper behaviour: pass-through, substitution, stops, bad proposals, any-policy runner."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_SHIELDED_V1_ID,
    DRAW_LETTER_V1_ID,
    REACH_SHIELDED_V1_ID,
)
from safeshield_env.envs.layout import SHIELD_ACTIVE, V1
from safeshield_env.envs.make import make_env
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.rollout import as_policy, run_episodes, summarize
from safeshield_env.shield import ShieldWrapper, shield_of
from tests.episodes import DT, episode, into_person, pd, still_human


def _static_human(tmp_path, offset) -> str:
    """Human whose forearm ends ``offset`` from the letter's start point; trunk beside it."""
    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    s = env.unwrapped.ref[0, :3]
    env.close()
    o = np.asarray(offset, dtype=float)
    t = np.linspace(0.0, 30.0, 7)
    one = np.ones((t.size, 1))
    kp = {
        "shoulder": s + o + [0.55, 0.0, 0.35],
        "elbow": s + o + [0.3, 0.0, 0.1],
        "wrist": s + o,
        "other_shoulder": s + o + [0.55, 0.4, 0.35],
        "other_elbow": s + o + [0.55, 0.45, 0.05],
        "other_wrist": s + o + [0.55, 0.45, -0.2],
        "pelvis": s + o + [0.6, 0.2, -0.2],
        "neck": s + o + [0.6, 0.2, 0.4],
        "head": s + o + [0.6, 0.2, 0.6],
    }
    path = tmp_path / "human.npz"
    np.savez(path, t=t, **{k: one * v for k, v in kp.items()})
    return str(path)


def _shielded(**kw):
    return ShieldWrapper(gym.make(safeshield_env.ENV_ID, **kw))


def test_far_human_passes_proposals_through(tmp_path):
    env = _shielded(human_motion=_static_human(tmp_path, [3.0, 3.0, 0.0]))
    env.reset(seed=0)
    a = np.array([0.5, -0.2, 0.1], np.float32)
    obs, _, _, _, info = env.step(a)
    sh = info["shield"]
    assert sh["verified"] and not sh["intervened"] and sh["interventions"] == 0
    np.testing.assert_allclose(sh["executed_action"], a)
    assert obs[SHIELD_ACTIVE] == 0.0
    np.testing.assert_allclose(env.unwrapped.plan_state()[1], a * 10.0 / 60.0, rtol=1e-6)


def test_near_human_stops_the_robot_with_the_verified_failsafe(tmp_path):
    env = _shielded(human_motion=_static_human(tmp_path, [0.0, 0.0, 0.0]))
    env.reset(seed=0)
    # at rest beside the human: any motion is refused, the robot holds still
    obs, _, _, _, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert info["shield"]["intervened"] and obs[SHIELD_ACTIVE] == 1.0
    assert not np.any(env.unwrapped.plan_state()[1])
    assert info["contacts_while_moving"] == 0


def test_moving_robot_brakes_to_rest_when_the_human_comes_close(tmp_path):
    # human 0.6 m ahead along +y; drive at it until the shield refuses, then it must brake
    env = _shielded(human_motion=_static_human(tmp_path, [0.0, 0.6, 0.0]))
    env.reset(seed=0)
    a_brake = env.unwrapped.cfg.robot.a_brake
    speeds, refused = [], 0
    for _ in range(120):
        v_before = env.unwrapped.plan_state()[1]
        _, _, term, trunc, info = env.step(np.array([0.0, 1.0, 0.0], np.float32))
        v_after = env.unwrapped.plan_state()[1]
        if info["shield"]["intervened"]:
            refused += 1
            # substituted inputs never exceed the braking deceleration
            assert np.linalg.norm(v_after - v_before) * 60.0 <= a_brake * (1 + 1e-9)
        speeds.append(np.linalg.norm(v_after))
        assert info["cost"] == 0.0
        if term or trunc:
            break
    assert refused > 0
    assert info["shield"]["stops"] >= 1
    assert speeds[-1] == 0.0  # at rest at the end, exactly


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [np.inf, 0, 0], [1e9, 0, 0], [0.0, 2.0, 0.0]])
def test_bad_values_get_the_failsafe_and_never_raise(tmp_path, bad):
    env = _shielded(human_motion=_static_human(tmp_path, [3.0, 3.0, 0.0]))
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.0, 1.0, 0.0], np.float32))
    v0 = np.linalg.norm(env.unwrapped.plan_state()[1])
    _, _, _, _, info = env.step(np.array(bad, dtype=float))
    assert info["shield"]["intervened"] and info["shield"]["reason"] == "invalid_input"
    assert np.linalg.norm(env.unwrapped.plan_state()[1]) < v0  # braking, not the bad input


@pytest.mark.parametrize("bad", [np.zeros(7), [1, 2], "abc", [[1, 2, 3]] * 2])
def test_a_wrong_shaped_action_raises_as_without_the_shield(tmp_path, bad):
    # a programming error is an error with the shield too, not a silent stop
    motion = _static_human(tmp_path, [3.0, 3.0, 0.0])
    raised = []
    plain = gym.make(safeshield_env.ENV_ID, human_motion=motion)
    for env in (_shielded(human_motion=motion), plain):
        env.reset(seed=0)
        with pytest.raises(SafeShieldError) as err:
            env.step(bad)
        raised.append(str(err.value))
        env.close()
    assert raised[0] == raised[1]


def test_intervention_penalty_is_subtracted(tmp_path):
    path = _static_human(tmp_path, [0.0, 0.0, 0.0])
    rewards = []
    for pen in (0.0, 0.5):
        env = ShieldWrapper(
            gym.make(safeshield_env.ENV_ID, human_motion=path), intervention_penalty=pen
        )
        env.reset(seed=0)
        rewards.append(env.step(np.array([1.0, 0, 0], np.float32))[1])
    # per second of substituted steps: 0.5 / s over one 1/60 s step
    assert rewards[1] == pytest.approx(rewards[0] - 0.5 / 60)


def test_dy_below_sensor_noise_is_rejected():
    with pytest.raises(ConfigError, match="pos_noise"):
        ShieldWrapper(gym.make(safeshield_env.ENV_ID, sensor={"pos_noise": 0.02}))


def test_arm_model_and_robot_ball(tmp_path):
    env = ShieldWrapper(gym.make(safeshield_env.ENV_ID), config="paper")
    assert env.shield_config.model == "arm"
    assert env.shield_config.ee_radius >= env.unwrapped.arm.ball_radius
    env2 = ShieldWrapper(gym.make(safeshield_env.ENV_ID), model="arm", ee_radius=0.3)
    assert env2.shield_config.ee_radius == 0.3


def test_shielded_id_is_the_wrapper():
    env = gym.make(safeshield_env.SHIELDED_ENV_ID, letter="C", shield={"intervention_penalty": 0.1})
    assert isinstance(env, ShieldWrapper)  # outermost: around gym.make's TimeLimit etc.
    assert env.intervention_penalty == 0.1 and env.unwrapped.cfg.task.letter == "C"


class _PredictOnly:
    """SB3-style model: predict(obs, state, episode_start, deterministic)."""

    def __init__(self):
        self.starts = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if episode_start is not None and episode_start[0]:
            self.starts += 1
        return np.zeros(3, np.float32), state


def test_run_any_policy_under_the_shield():
    env = gym.make(safeshield_env.SHIELDED_ENV_ID, max_episode_steps=240)  # M: 4.0 s
    model = _PredictOnly()
    stats = run_episodes(env, model, episodes=2, seed=5)
    assert model.starts == 2 and [s.seed for s in stats] == [5, 6]
    stats += run_episodes(env, lambda obs: np.zeros(3, np.float32), episodes=1)
    summary = summarize(stats)
    assert summary["episodes"] == 3 and summary["contacts_while_moving"] == 0
    assert set(stats[0].as_dict()) >= {"return", "success", "interventions", "stops"}
    with pytest.raises(ValueError, match="policy"):
        as_policy(42)


def test_would_verify_is_the_steps_verdict_and_is_not_computed_twice():
    env = gym.make(safeshield_env.SHIELDED_ENV_ID, letter="C")
    shield = shield_of(env)  # env itself (gym.make puts the shield outermost)
    assert isinstance(shield, ShieldWrapper)
    calls = []
    verify = shield.verifier.verify
    shield.verifier.verify = lambda *a, **k: calls.append(1) or verify(*a, **k)
    try:
        env.reset(seed=0)
        for k in range(40):
            a = np.array([0.0, 0.6 if k % 2 else -0.6, 0.3], np.float32)
            n = len(calls)
            said = shield.would_verify(a)
            assert shield.would_verify(a) == said and len(calls) == n + 1  # kept
            times = len(shield.verify_times_ns)
            _, _, _, _, info = env.step(a)
            # the step used the kept verdict: no second verification, timed once
            assert len(calls) == n + 1 and len(shield.verify_times_ns) == times + 1
            assert info["shield"]["verified"] == said
        # another action, or the same after the state moved on, is verified afresh
        n = len(calls)
        shield.would_verify(np.array([0.1, 0.0, 0.0], np.float32))
        env.step(np.array([0.0, 0.0, 0.0], np.float32))
        assert len(calls) == n + 2
    finally:
        env.close()


# -- v1: the shield's observation slots, cost_intervention, penalties, proposals -----------------


def test_failsafe_steps_count_down_during_a_stop(tmp_path):
    """Moving toward a person who then blocks the way: while the shield substitutes, the slot
    counts the stop's inputs down, and it is 0 without a shield."""
    env = make_env(
        True, env_id=DRAW_LETTER_V1_ID, human_motion=still_human(tmp_path, [0.9, 0, 0.35])
    )
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    start = base.plan_state()[0]
    target = start + np.array([0.3, 0.0, 0.0])  # toward the person
    left = []
    for _ in range(240):
        obs, _, _, _, info = env.step(pd(obs, target))
        if info["shield"]["intervened"]:
            left.append(V1.field(obs, "failsafe_steps")[0])
            assert V1.field(obs, "shield_active")[0] == 1.0
    env.close()
    assert len(left) > 2 and left[0] > 0
    assert np.all(np.diff(left) <= 0) and left[-1] == 0  # counts down to rest, then holds
    plain = gym.make(DRAW_LETTER_V1_ID, human_motion=None)
    obs, _ = plain.reset(seed=0)
    for _ in range(5):
        obs, *_ = plain.step(pd(obs, target))
        assert V1.field(obs, "failsafe_steps")[0] == 0 and V1.field(obs, "shield_active")[0] == 0
    plain.close()


def test_cost_intervention_marks_substituted_steps_and_the_penalty_is_per_second(tmp_path):
    human, _ = into_person(tmp_path)
    runs = {}
    for rate, penalty in ((60.0, 0.0), (60.0, 3.0)):
        env = make_env(
            {"intervention_penalty": penalty},
            env_id=DRAW_LETTER_SHIELDED_V1_ID,
            human_motion=human,
            control_rate_hz=rate,
            sensor={"rate_hz": rate},
        )
        _, infos, rewards, _, _ = episode(env, pd)
        env.close()
        ci = np.array([i["cost_intervention"] for i in infos[1:]])
        intervened = np.array([i["shield"]["intervened"] for i in infos[1:]])
        np.testing.assert_array_equal(ci, intervened.astype(float))
        assert all(i["cost"] == 0.0 for i in infos)
        runs[rate, penalty] = (ci, rewards)
    ci, r0 = runs[60.0, 0.0]
    assert ci.sum() > 0
    np.testing.assert_allclose(r0 - runs[60.0, 3.0][1], ci * 3.0 / 60.0, atol=1e-12)


def test_shielded_compute_reward_subtracts_the_intervention_penalty_per_second():
    env = gym.make(
        REACH_SHIELDED_V1_ID,
        human_motion=None,
        goal_observation=True,
        shield={"intervention_penalty": 2.0},
    )
    env.reset(seed=0)
    ach = np.zeros((2, 6))
    des = np.tile(env.unwrapped.task.goal(), (2, 1))
    infos = [{"cost_intervention": 0.0}, {"cost_intervention": 1.0}]
    plain = env.unwrapped.compute_reward(ach, des, infos)
    np.testing.assert_allclose(env.compute_reward(ach, des, infos), plain - [0.0, 2.0 * DT])
    env.close()


def test_proposed_action_is_a_copy_of_the_callers_buffer():
    """Regression: info["shield"]["proposed_action"] shared memory with the action passed in."""
    env = make_env(True, human_motion=None)
    env.reset(seed=0)
    buf = np.array([0.5, -0.2, 0.1], np.float32)
    _, _, _, _, info = env.step(buf)
    buf[:] = 0.9  # a caller reusing its buffer
    np.testing.assert_array_equal(
        info["shield"]["proposed_action"], np.array([0.5, -0.2, 0.1], np.float32)
    )
    env.close()
