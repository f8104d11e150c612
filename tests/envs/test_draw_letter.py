"""The DrawLetter env: Gymnasium/SB3 API conformance, determinism, contacts, rendering, errors."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_V1_ID,
)
from safeshield_env.envs.layout import OBS, OBS_SIZE, SHIELD_ACTIVE
from safeshield_env.envs.make import make_env
from safeshield_env.errors import ConfigError, SafeShieldError
from tests.conftest import write_static_arm
from tests.episodes import DT, episode, into_person, pd

IDS = [i for i in gym.registry if i.startswith("SafeShield/")]


def test_ids_registered():
    assert safeshield_env.ENV_ID in IDS


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    gym_check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    check_env(env, warn=False)
    env.close()


def _rollout(seed: int, steps: int = 40, **kw) -> np.ndarray:
    env = gym.make(safeshield_env.ENV_ID, **kw)
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    rows = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        rows.append(np.append(obs, [r, info["cost"]]))
        if term or trunc:
            break
    env.close()
    return np.concatenate(rows)


def test_same_seed_same_trajectory():
    noisy = {"sensor": {"pos_noise": 0.01, "dropout": 0.2, "latency": 0.02}}
    a, b = _rollout(3, **noisy), _rollout(3, **noisy)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, _rollout(4, **noisy))


JITTER = {"human_jitter": {"offset_xy": 0.05, "time_offset": 2.0}}


def _reset_human(env: gym.Env, seed: int) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    return obs[OBS["human_pos"]].copy()


def test_human_jitter_varies_the_human_by_reset_seed():
    env = gym.make(safeshield_env.ENV_ID, **JITTER)
    a, b, a_again = _reset_human(env, 1), _reset_human(env, 2), _reset_human(env, 1)
    assert not np.allclose(a, b)  # another seed, another placement and start
    np.testing.assert_array_equal(a, a_again)
    # the default stays fixed: every reset sees the configured placement
    plain = gym.make(safeshield_env.ENV_ID)
    np.testing.assert_array_equal(_reset_human(plain, 1), _reset_human(plain, 2))
    # the placement moves within the configured bounds, the clip starts up to 2 s later
    base = plain.unwrapped.motion
    for seed in range(3):
        env.reset(seed=seed)
        shift = env.unwrapped.motion.keypoints["pelvis"][0] - base.keypoints["pelvis"][0]
        assert np.all(np.abs(shift[:2]) <= 0.05) and shift[2] == pytest.approx(0.0, abs=1e-12)
        delay = base.t[0] - env.unwrapped.motion.t[0]  # env time runs ahead in the clip
        assert 0.0 <= delay <= 2.0
    env.close()
    plain.close()


def test_human_jitter_without_a_placed_human_is_refused(tmp_path):
    with pytest.raises(SafeShieldError, match="human_jitter"):
        gym.make(safeshield_env.ENV_ID, human_placement=None, **JITTER)


def test_observation_layout_and_types():
    env = gym.make(safeshield_env.ENV_ID)
    obs, info = env.reset(seed=0)
    assert obs.shape == (OBS_SIZE,) and obs.dtype == np.float32
    assert obs[SHIELD_ACTIVE] == 0.0
    base = env.unwrapped
    np.testing.assert_allclose(obs[OBS["ee_pos"]], base.ref[0, :3], atol=2e-3)
    obs, r, term, trunc, info = env.step(np.zeros(3, np.float32))
    assert type(r) is float and type(term) is bool and type(trunc) is bool
    assert info["cost"] in (0.0, 1.0) and isinstance(info["is_success"], bool)
    env.close()


def test_ee_observation_is_measured_from_simulation():
    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    x_cmd, v_cmd = env.unwrapped.plan_state()
    # the arm lags the commanded double integrator slightly: close, but not a copy
    assert 0 < np.linalg.norm(obs[OBS["ee_pos"]] - x_cmd) < 0.01
    assert np.linalg.norm(obs[OBS["ee_vel"]] - v_cmd) < 0.2
    env.close()


def test_observed_ee_velocity_is_the_mean_over_the_last_step():
    """The measured velocity is the chord of the last control step, (v_prev + v_cmd) / 2 of
    the commanded double integrator, not v_cmd (what the success test reads): they differ by
    a_max dt |a| / 2, up to 8 cm/s at a full action (a_max 10 m/s^2 at 60 Hz: 10 / 60 / 2)."""
    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    env.reset(seed=0)
    u = env.unwrapped
    rng = np.random.default_rng(0)
    v_prev = u.plan_state()[1].copy()
    off_mean, off_cmd = [], []
    for _ in range(100):
        obs, *_ = env.step(rng.uniform(-0.3, 0.3, 3).astype(np.float32))
        v_cmd = u.plan_state()[1].copy()
        off_mean.append(np.linalg.norm(obs[OBS["ee_vel"]] - (v_prev + v_cmd) / 2))
        off_cmd.append(np.linalg.norm(obs[OBS["ee_vel"]] - v_cmd))
        v_prev = v_cmd
    assert max(off_mean) < 0.005 and np.median(off_cmd) > 0.01
    env.close()


def test_speed_limit_holds():
    env = gym.make(safeshield_env.ENV_ID, human_motion=None, robot={"v_max": 0.3})
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([1.0, 1.0, 0.0], np.float32))
    assert np.linalg.norm(env.unwrapped.plan_state()[1]) <= 0.3 + 1e-9
    env.close()


@pytest.fixture
def arm_through_start(tmp_path):
    """A static human arm whose forearm passes through the letter's start point."""
    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    start = env.unwrapped.ref[0, :3]
    env.close()
    return write_static_arm(
        tmp_path / "arm.npz", start + [0.3, 0, 0.3], start + [0.15, 0, 0.0], start + [-0.15, 0, 0.0]
    )


def test_contact_at_rest_is_not_counted(arm_through_start):
    env = gym.make(safeshield_env.ENV_ID, human_motion=str(arm_through_start))
    env.reset(seed=0)
    assert env.unwrapped.human.in_contact()  # the monitor does see the touch ...
    for _ in range(5):
        _, _, term, _, info = env.step(np.zeros(3, np.float32))
        assert info["cost"] == 0.0 and not term  # ... but at rest it is no violation
    assert info["contacts_while_moving"] == 0
    env.close()


@pytest.mark.parametrize("terminate", [True, False])
def test_contact_while_moving_is_seen(arm_through_start, terminate):
    env = gym.make(
        safeshield_env.ENV_ID, human_motion=str(arm_through_start), terminate_on_collision=terminate
    )
    env.reset(seed=0)
    costs = []
    for _ in range(3):
        _, _, term, _, info = env.step(np.array([0.0, 0.3, 0.0], np.float32))
        costs.append(info["cost"])
        if term:
            break
    assert costs[0] == 1.0
    assert term is terminate
    assert info["contacts_while_moving"] == len(costs)
    env.close()


def test_far_human_gives_no_contact(tmp_path):
    path = write_static_arm(tmp_path / "far.npz", [2.0, 2.0, 1.4], [2.0, 2.0, 1.1], [2.0, 2.0, 0.8])
    env = gym.make(safeshield_env.ENV_ID, human_motion=str(path))
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(env.action_space.sample())
        assert info["cost"] == 0.0
    env.close()


def test_rgb_array_render_headless():
    env = gym.make(safeshield_env.ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 0
    env.close()


def test_human_render_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(SafeShieldError, match="display"):
        gym.make(safeshield_env.ENV_ID, render_mode="human")


def test_kwargs_override_yaml():
    env = gym.make(safeshield_env.ENV_ID, letter="S", robot="iiwa", sensor={"rate_hz": 30.0})
    cfg = env.unwrapped.cfg
    assert (cfg.task.letter, cfg.robot.name, cfg.human.sensor.rate_hz) == ("S", "iiwa", 30.0)
    assert cfg.robot.a_max == 10.0  # the rest still comes from the YAML
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sensor": {"rate_hz": -5.0}}, "rate_hz"),
        ({"sensor": {"rate_hz": "fast"}}, "rate_hz"),
        ({"nonsense": 1}, "nonsense"),
        ({"robot": {"a_brake": 99.0}}, "a_brake"),
        ({"robot": "ur5"}, "ur5"),
        ({"terminate_on_collision": "yes"}, "terminate_on_collision"),
        ({"human_placement": {"arm": "middle"}}, "arm"),
        ({"config": "no_such_config"}, "no_such_config"),
    ],
)
def test_invalid_config_is_named(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(safeshield_env.ENV_ID, **kwargs)


def test_unknown_letter_is_named():
    with pytest.raises(SafeShieldError, match="'Q'"):
        gym.make(safeshield_env.ENV_ID, letter="Q")


def test_unknown_clip_is_named():
    with pytest.raises(SafeShieldError, match="nosuchclip"):
        gym.make(safeshield_env.ENV_ID, human_motion="deepmimic:nosuchclip")


@pytest.mark.parametrize("bad", [[np.nan, 0, 0], [np.inf, 0, 0], [0, 0], "up"])
def test_bad_action_in_unshielded_env_is_named(bad):
    env = gym.make(safeshield_env.ENV_ID)
    env.reset(seed=0)
    with pytest.raises(SafeShieldError, match="action"):
        env.unwrapped.step(bad)
    env.close()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec(safeshield_env.ENV_ID, num_envs=2, vectorization_mode=mode)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, OBS_SIZE)
    obs, r, term, trunc, info = envs.step(np.zeros((2, 3), np.float32))
    assert r.shape == (2,)
    envs.close()


def test_scripted_tracking_completes_the_letter_without_human():
    from policies.scripted import TrackingController

    env = gym.make(safeshield_env.ENV_ID, human_motion=None)
    obs, _ = env.reset(seed=0)
    pi = TrackingController(env.unwrapped.cfg.robot.a_max)
    done, errs = False, []
    while not done:
        obs, _, term, trunc, info = env.step(pi(obs))
        errs.append(info["tracking_error"])
        done = term or trunc
    assert info["is_success"] and term
    assert np.mean(errs) < 0.02
    env.close()


def test_rest_term_and_success_bonus_act_only_after_the_reference():
    """The shaping terms keep the task: the rest term is zero while the reference runs and
    then costs dt * w_rest * |v_cmd|; the bonus is paid once, on the successful step."""
    from policies.scripted import TrackingController

    def run(reward):
        env = gym.make(safeshield_env.ENV_ID, human_motion=None, reward=reward)
        obs, _ = env.reset(seed=0)
        u = env.unwrapped
        pi = TrackingController(u.cfg.robot.a_max)
        rows, done = [], False
        while not done:
            obs, r, term, trunc, info = env.step(pi(obs))
            over = u.time >= u.ref_duration
            rows.append((r, over, float(np.linalg.norm(u.plan_state()[1])), info["is_success"]))
            done = term or trunc
        env.close()
        return rows, u.dt

    plain, dt = run({})
    shaped, _ = run({"w_rest": 10.0, "success_bonus": 1.0})
    assert len(plain) == len(shaped) and shaped[-1][3]
    after = [i for i, row in enumerate(shaped) if row[1]]
    assert after and after[0] > 0  # some steps during the letter, some after
    for (r0, _, _, _), (r1, over, speed, success) in zip(plain, shaped, strict=True):
        expected = r0 - (dt * 10.0 * speed if over else 0.0) + (1.0 if success else 0.0)
        assert r1 == pytest.approx(expected, abs=1e-12)
    assert any(row[2] > 0 for row in shaped if row[1])  # the rest term was not trivially zero


def test_negative_rest_weight_is_named():
    with pytest.raises(ConfigError, match="w_rest"):
        gym.make(safeshield_env.ENV_ID, reward={"w_rest": -1.0})


def test_a_human_blind_observation_leaves_the_shield_seeing():
    """observe_human false zeros the human's slots; the human, the sensor and the shield's
    decisions are those of the observed run, step for step."""
    from policies.scripted import TrackingController
    from safeshield_env.envs.layout import OBS

    def run(observe):
        env = make_env(True, observe_human=observe)
        obs, _ = env.reset(seed=0)
        pi = TrackingController(env.unwrapped.cfg.robot.a_max)
        human, decisions = [], []
        for _ in range(240):
            obs, _, term, trunc, info = env.step(pi(obs))
            human.append(obs[OBS["human_pos"]].copy())
            decisions.append((info["shield"]["intervened"], info["shield"]["reason"]))
            if term or trunc:
                break
        env.close()
        return np.array(human), decisions

    seen, seen_decisions = run(True)
    blind, blind_decisions = run(False)
    assert np.any(seen != 0) and np.all(blind == 0)
    assert blind_decisions == seen_decisions
    assert any(d[0] for d in seen_decisions)  # the shield acted in this stretch


def test_step_after_close_is_a_clear_error():
    env = gym.make(safeshield_env.DRAW_LETTER_V1_ID, human_motion=None)
    env.reset(seed=0)
    env.close()
    with pytest.raises(SafeShieldError, match="closed"):
        env.unwrapped.step(np.zeros(3))
    with pytest.raises(SafeShieldError, match="closed"):
        env.unwrapped.reset(seed=0)


def test_what_a_reset_seed_varies():
    # as documented (docs: Environment, "Reset seeds"): the default scene has nothing to vary,
    # a scenario draws its people from np_random
    def first_obs(seed, **kw):
        env = gym.make(safeshield_env.DRAW_LETTER_V1_ID, **kw)
        obs, _ = env.reset(seed=seed)
        for _ in range(30):
            obs, *_ = env.step(np.zeros(3, np.float32))
        env.close()
        return obs

    assert np.array_equal(first_obs(0), first_obs(12345))
    a, b = first_obs(0, scenario="reaching"), first_obs(1, scenario="reaching")
    assert not np.array_equal(a, b)
    assert np.array_equal(a, first_obs(0, scenario="reaching"))


# -- v1: the episode time, per-second returns, contact costs -------------------------------------


def test_v1_env_truncates_itself_at_its_episode_time():
    env = gym.make(DRAW_LETTER_V1_ID, human_motion=None, max_episode_time=0.5)
    _, infos, _, term, trunc = episode(env, lambda o: np.zeros(3, np.float32))
    assert trunc and not term and len(infos) - 1 == 30
    env.close()


def test_v1_returns_do_not_change_with_the_control_rate():
    """v0's idle return is -344 / -174 / -89 at 30 / 60 / 120 Hz (600 steps are 20 / 10 / 5 s);
    v1's episodes last 10 s at any rate and every term is per second."""
    returns = []
    for rate in (30.0, 60.0, 120.0):
        env = gym.make(DRAW_LETTER_V1_ID, human_motion=None, control_rate_hz=rate)
        _, infos, rewards, _, trunc = episode(env, lambda o: np.zeros(3, np.float32))
        env.close()
        assert trunc and infos[-1]["time"] == pytest.approx(10.0)
        returns.append(rewards.sum())
    np.testing.assert_allclose(returns, returns[1], rtol=0.01)


def test_contact_costs_but_does_not_end_a_v1_episode(tmp_path):
    human, _ = into_person(tmp_path)
    out = {}
    for penalty in (0.0, 6.0):
        env = gym.make(DRAW_LETTER_V1_ID, human_motion=human, reward={"collision_penalty": penalty})
        _, infos, rewards, term, trunc = episode(env, pd)
        env.close()
        out[penalty] = (np.array([i["cost"] for i in infos[1:]]), rewards, infos)
    cost, r0, infos = out[0.0]
    first = int(np.argmax(cost))
    assert cost.sum() >= 3 and len(cost) > first + 1  # contacts, and the episode went on past them
    # it ended by success or the time limit, not on a contact (the PD tracker drives through)
    assert infos[-1]["is_success"] or infos[-1]["time"] == pytest.approx(10.0)
    assert infos[-1]["contacts_while_moving"] == cost.sum()
    assert all(i["cost_intervention"] == 0.0 for i in infos)  # no shield: nothing substituted
    np.testing.assert_array_equal(out[6.0][0], cost)
    np.testing.assert_allclose(r0 - out[6.0][1], DT * 6.0 * cost, rtol=1e-9, atol=1e-12)
    # v0 keeps its end on contact
    env = gym.make(safeshield_env.ENV_ID, human_motion=human)
    _, infos, _, term, _ = episode(env, pd)
    env.close()
    assert term and infos[-1]["cost"] == 1.0 and not infos[-1]["is_success"]
