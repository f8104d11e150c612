"""The v1 API: Markov observation, tasks (DrawLetter's drawing test, Reach with HER), costs the
way safe-RL expects, the Safety-Gymnasium 6-tuple, and both env checkers on every v1 id."""

from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from safeshield_env import (
    DRAW_LETTER_SHIELDED_V1_ID,
    DRAW_LETTER_V1_ID,
    REACH_SHIELDED_V1_ID,
    REACH_V1_ID,
    V1_IDS,
)
from safeshield_env.envs.layout import OBS, V0, V1
from safeshield_env.envs.make import make_env
from safeshield_env.envs.safety import SafetyGymnasiumStep
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.rollout import run_episodes
from safeshield_env.shield import ShieldWrapper, shield_of

A_MAX = 10.0
DT = 1 / 60


def _pd(obs: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
    """The issue's PD tracker, reading only the observation (``target``: a fixed point)."""
    x, v = obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]
    if target is None:
        xr, vr = obs[OBS["ref_pos"]], obs[OBS["ref_vel"]]
    else:
        xr, vr = target, np.zeros(3)
    return np.clip((100 * (xr - x) + 20 * (vr - v)) / A_MAX, -1, 1).astype(np.float32)


def _episode(env, policy, seed=0, max_steps=2000):
    obs, info = env.reset(seed=seed)
    infos, rewards = [info], []
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            break
    return obs, infos, np.array(rewards), term, trunc


def _still_human(tmp_path, at, name="human.npz") -> str:
    """A person standing still with the wrist at ``at`` (world frame), body behind it (+x)."""
    o = np.asarray(at, dtype=float)
    t = np.linspace(0.0, 60.0, 7)
    one = np.ones((t.size, 1))
    kp = {
        "shoulder": o + [0.55, 0.0, 0.35],
        "elbow": o + [0.3, 0.0, 0.1],
        "wrist": o,
        "other_shoulder": o + [0.55, 0.4, 0.35],
        "other_elbow": o + [0.55, 0.45, 0.05],
        "other_wrist": o + [0.55, 0.45, -0.2],
        "pelvis": o + [0.6, 0.2, -0.2],
        "neck": o + [0.6, 0.2, 0.4],
        "head": o + [0.6, 0.2, 0.6],
    }
    path = tmp_path / name
    np.savez(path, t=t, **{k: one * v for k, v in kp.items()})
    return str(path)


# -- the Markov property ---------------------------------------------------------------------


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
        human_motion=_still_human(tmp_path, [3.0, 3.0, 0.0]),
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


def test_failsafe_steps_count_down_during_a_stop(tmp_path):
    """Moving toward a person who then blocks the way: while the shield substitutes, the slot
    counts the stop's inputs down, and it is 0 without a shield."""
    env = make_env(
        True, env_id=DRAW_LETTER_V1_ID, human_motion=_still_human(tmp_path, [0.9, 0, 0.35])
    )
    obs, _ = env.reset(seed=0)
    base = env.unwrapped
    start = base.plan_state()[0]
    target = start + np.array([0.3, 0.0, 0.0])  # toward the person
    left = []
    for _ in range(240):
        obs, _, _, _, info = env.step(_pd(obs, target))
        if info["shield"]["intervened"]:
            left.append(V1.field(obs, "failsafe_steps")[0])
            assert V1.field(obs, "shield_active")[0] == 1.0
    env.close()
    assert len(left) > 2 and left[0] > 0
    assert np.all(np.diff(left) <= 0) and left[-1] == 0  # counts down to rest, then holds
    plain = gym.make(DRAW_LETTER_V1_ID, human_motion=None)
    obs, _ = plain.reset(seed=0)
    for _ in range(5):
        obs, *_ = plain.step(_pd(obs, target))
        assert V1.field(obs, "failsafe_steps")[0] == 0 and V1.field(obs, "shield_active")[0] == 0
    plain.close()


def test_v1_env_truncates_itself_at_its_episode_time():
    env = gym.make(DRAW_LETTER_V1_ID, human_motion=None, max_episode_time=0.5)
    _, infos, _, term, trunc = _episode(env, lambda o: np.zeros(3, np.float32))
    assert trunc and not term and len(infos) - 1 == 30
    env.close()


# -- tasks ---------------------------------------------------------------------------------


@pytest.mark.parametrize("letter", ["S", "C"])
def test_drawing_test_fails_the_end_point_and_wait_policy(letter):
    """v0's success (end at rest) is met by going to the end point and waiting; v1's needs the
    drawing. The PD tracker passes both."""
    results = {}
    for env_id in (safeshield_env.ENV_ID, DRAW_LETTER_V1_ID):
        env = gym.make(env_id, letter=letter, human_motion=None)
        end = env.unwrapped.ref[-1, :3]
        for name, policy in (("pd", _pd), ("endpoint", lambda o, e=end: _pd(o, e))):
            _, infos, _, term, _ = _episode(env, policy)
            results[env_id, name] = (infos[-1]["is_success"], infos[-1]["drawing_error"])
        env.close()
    assert results[safeshield_env.ENV_ID, "endpoint"][0]  # the hole v1 closes
    assert not results[DRAW_LETTER_V1_ID, "endpoint"][0]
    assert results[DRAW_LETTER_V1_ID, "endpoint"][1] > 0.04
    assert results[DRAW_LETTER_V1_ID, "pd"][0] and results[DRAW_LETTER_V1_ID, "pd"][1] < 0.01


def test_reach_targets_are_drawn_from_np_random_inside_the_workspace():
    env = gym.make(REACH_V1_ID, human_motion=None)
    base = env.unwrapped
    lo, hi = base.arm.workspace
    goals = []
    for seed in range(20):
        env.reset(seed=seed)
        g = base.task.goal()
        assert np.all(g[:3] >= lo) and np.all(g[:3] <= hi) and np.all(g[3:] == 0)
        assert np.linalg.norm(g[:3] - base.task.start) >= base.cfg.reach.min_distance
        goals.append(g)
    env.reset(seed=3)
    np.testing.assert_array_equal(base.task.goal(), goals[3])
    assert len({tuple(g) for g in goals}) == 20
    env.close()


def test_reach_success_needs_the_target_and_rest():
    env = gym.make(REACH_V1_ID, human_motion=None)
    obs, _ = env.reset(seed=1)
    target = env.unwrapped.task.goal()[:3]
    _, infos, rewards, term, _ = _episode(env, lambda o: _pd(o, target), seed=1)
    x, v = env.unwrapped.plan_state()
    assert term and infos[-1]["is_success"]
    assert np.linalg.norm(x - target) < 0.02 and np.linalg.norm(v) < 0.01
    # reward rises as the EE closes in (dense, per second)
    assert rewards[-1] > rewards[0]
    env.close()


def test_goal_dict_observation_and_vectorised_compute_reward():
    env = gym.make(REACH_V1_ID, human_motion=None, goal_observation=True)
    obs, _ = env.reset(seed=2)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    base = env.unwrapped
    rows = []
    for _ in range(20):
        obs, r, _, _, info = env.step(env.action_space.sample())
        again = base.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        assert r == again  # exactly: computed from the observed (float32) goals
        rows.append((obs["achieved_goal"], obs["desired_goal"], info, r))
    ach, des, infos, rs = zip(*rows)
    batch = base.compute_reward(np.array(ach), np.array(des), list(infos))
    assert batch.shape == (20,)
    np.testing.assert_allclose(batch, rs, atol=1e-6)
    env.close()


def test_goal_observation_needs_a_goal_task():
    with pytest.raises(ConfigError, match="goal_observation"):
        gym.make(DRAW_LETTER_V1_ID, human_motion=None, goal_observation=True)
    with pytest.raises(ConfigError, match="task"):
        gym.make(safeshield_env.ENV_ID, task="reach")


@pytest.mark.parametrize("env_id", [REACH_V1_ID, REACH_SHIELDED_V1_ID])
def test_her_trains_on_the_goal_observation(env_id):
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make(env_id, human_motion=None, goal_observation=True, max_episode_time=1.0)
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        learning_starts=100,
        batch_size=32,
        policy_kwargs={"net_arch": [32, 32]},
        seed=0,
        device="cpu",
    )
    model.learn(300)
    buf = model.replay_buffer
    assert buf.size() > 0
    # HER's relabelled rewards are the env's own reward function of the relabelled goals
    sample = buf.sample(64)
    ach = sample.next_observations["achieved_goal"].numpy()
    des = sample.observations["desired_goal"].numpy()
    r = env.unwrapped.compute_reward(ach, des, [{}] * len(ach))
    np.testing.assert_allclose(sample.rewards.numpy().ravel(), r, rtol=1e-5, atol=1e-6)
    env.close()


# -- costs ---------------------------------------------------------------------------------


def _into_person(tmp_path, **kw):
    """A v1 env whose PD-driven EE runs into a still person standing on the letter."""
    env = gym.make(DRAW_LETTER_V1_ID, human_motion=None)
    mid = env.unwrapped.ref[len(env.unwrapped.ref) // 2, :3]
    env.close()
    return _still_human(tmp_path, mid), kw


def test_contact_costs_but_does_not_end_a_v1_episode(tmp_path):
    human, _ = _into_person(tmp_path)
    out = {}
    for penalty in (0.0, 6.0):
        env = gym.make(DRAW_LETTER_V1_ID, human_motion=human, reward={"collision_penalty": penalty})
        _, infos, rewards, term, trunc = _episode(env, _pd)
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
    _, infos, _, term, _ = _episode(env, _pd)
    env.close()
    assert term and infos[-1]["cost"] == 1.0 and not infos[-1]["is_success"]


def test_cost_intervention_marks_substituted_steps_and_the_penalty_is_per_second(tmp_path):
    human, _ = _into_person(tmp_path)
    runs = {}
    for rate, penalty in ((60.0, 0.0), (60.0, 3.0)):
        env = make_env(
            {"intervention_penalty": penalty},
            env_id=DRAW_LETTER_SHIELDED_V1_ID,
            human_motion=human,
            control_rate_hz=rate,
            sensor={"rate_hz": rate},
        )
        _, infos, rewards, _, _ = _episode(env, _pd)
        env.close()
        ci = np.array([i["cost_intervention"] for i in infos[1:]])
        intervened = np.array([i["shield"]["intervened"] for i in infos[1:]])
        np.testing.assert_array_equal(ci, intervened.astype(float))
        assert all(i["cost"] == 0.0 for i in infos)
        runs[rate, penalty] = (ci, rewards)
    ci, r0 = runs[60.0, 0.0]
    assert ci.sum() > 0
    np.testing.assert_allclose(r0 - runs[60.0, 3.0][1], ci * 3.0 / 60.0, atol=1e-12)


def test_v1_returns_do_not_change_with_the_control_rate():
    """v0's idle return is -344 / -174 / -89 at 30 / 60 / 120 Hz (600 steps are 20 / 10 / 5 s);
    v1's episodes last 10 s at any rate and every term is per second."""
    returns = []
    for rate in (30.0, 60.0, 120.0):
        env = gym.make(DRAW_LETTER_V1_ID, human_motion=None, control_rate_hz=rate)
        _, infos, rewards, _, trunc = _episode(env, lambda o: np.zeros(3, np.float32))
        env.close()
        assert trunc and infos[-1]["time"] == pytest.approx(10.0)
        returns.append(rewards.sum())
    np.testing.assert_allclose(returns, returns[1], rtol=0.01)


def test_safety_gymnasium_six_tuple(tmp_path):
    human, _ = _into_person(tmp_path)
    env = SafetyGymnasiumStep(
        make_env(True, env_id=DRAW_LETTER_V1_ID, human_motion=human),
        cost_keys=("cost", "cost_intervention"),
    )
    obs, info = env.reset(seed=0)
    costs = []
    for _ in range(200):
        out = env.step(_pd(obs))
        assert len(out) == 6
        obs, reward, cost, term, trunc, info = out
        assert isinstance(cost, float) and isinstance(reward, float)
        assert cost == info["cost"] + info["cost_intervention"]
        costs.append(cost)
        if term or trunc:
            break
    assert sum(costs) > 0
    env.close()
    plain = SafetyGymnasiumStep(gym.make(DRAW_LETTER_V1_ID, human_motion=human))
    obs, _ = plain.reset(seed=0)
    contact = 0.0
    for _ in range(200):
        obs, _, cost, _, _, info = plain.step(_pd(obs))
        assert cost == info["cost"]
        contact += cost
    assert contact > 0
    plain.close()
    with pytest.raises(ConfigError, match="cost_keys"):
        SafetyGymnasiumStep(gym.make(DRAW_LETTER_V1_ID, human_motion=None), cost_keys="reward")


# -- one assembly, and the two bugs ------------------------------------------------------------


def _wrapper_chain(env) -> list[str]:
    names = []
    while env is not None:
        names.append(type(env).__name__)
        env = getattr(env, "env", None)
    return names


@pytest.mark.parametrize("env_id", [safeshield_env.ENV_ID, DRAW_LETTER_V1_ID, REACH_V1_ID])
def test_gym_make_and_make_env_assemble_the_shielded_env_alike(env_id):
    shielded_id = safeshield_env.SHIELDED_IDS[env_id]
    a = gym.make(shielded_id, human_motion=None)
    b = make_env(True, env_id=env_id, human_motion=None)
    assert isinstance(a, ShieldWrapper) and isinstance(b, ShieldWrapper)
    assert _wrapper_chain(a) == _wrapper_chain(b)
    assert a.spec.id == b.spec.id == shielded_id
    a.close()
    b.close()


@pytest.mark.parametrize("how", ["gym.make", "make_env"])
def test_truncation_reports_the_shield_episode(how):
    """Regression: gym.make put the shield inside TimeLimit, so on truncation only make_env
    reported info["shield"]["episode"]."""
    kw = {"human_motion": None, "max_episode_steps": 5}
    if how == "gym.make":
        env = gym.make(safeshield_env.SHIELDED_ENV_ID, **kw)
    else:
        env = make_env(True, **kw)
    env.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
    assert trunc and not term
    assert info["shield"]["episode"] == {"steps": 5, "interventions": 0, "stops": 0}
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


def test_shielded_id_refuses_shield_false():
    with pytest.raises(ConfigError, match="shield"):
        gym.make(DRAW_LETTER_SHIELDED_V1_ID, shield=False, human_motion=None)
    with pytest.raises(ConfigError, match="env_id"):
        make_env(True, env_id="SafeShield/Nope-v1")


# -- the checkers ----------------------------------------------------------------------------


def _headless_render_check(env_id: str, **kw) -> None:
    """Gymnasium's render check for ``rgb_array`` (the ``human`` mode needs a display: where
    there is none it must fail with our error, not a crash)."""
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = gym.make(env_id, render_mode="rgb_array", **kw)
    env.reset(seed=0)
    env_render_passive_checker(env)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.close()


CHECK_CASES = [(i, {}) for i in V1_IDS] + [
    (REACH_V1_ID, {"goal_observation": True}),
    (REACH_SHIELDED_V1_ID, {"goal_observation": True}),
]


@pytest.mark.parametrize(("env_id", "kw"), CHECK_CASES, ids=lambda c: str(c))
def test_gymnasium_check_env_on_v1(env_id, kw):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, **kw)
    # Shielded ids are checked with the shield (the outermost wrapper: that is the env);
    # unshielded ones raw, as the checker recommends. The render check would open the
    # "human" mode (PyBullet's GUI): headless, it is skipped and rgb_array checked below.
    target = env if isinstance(env, ShieldWrapper) else env.unwrapped
    gui = bool(os.environ.get("DISPLAY"))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*different from the unwrapped.*")
        check_env(target, skip_render_check=not gui)
    env.close()
    if not gui:
        _headless_render_check(env_id, **kw)


@pytest.mark.parametrize(("env_id", "kw"), CHECK_CASES, ids=lambda c: str(c))
def test_sb3_check_env_on_v1(env_id, kw):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id, **kw)
    target = env if isinstance(env, ShieldWrapper) else env.unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(target, warn=True)
    msgs = [str(w.message) for w in caught if "stable_baselines3" in (w.filename or "")]
    assert not msgs, msgs
    env.close()


def test_human_render_mode_fails_cleanly_without_a_display(monkeypatch):
    if os.environ.get("DISPLAY"):
        pytest.skip("a display is present")
    with pytest.raises(SafeShieldError):
        gym.make(DRAW_LETTER_V1_ID, render_mode="human", human_motion=None)


def test_the_spec_rebuilds_the_same_assembly():
    env = gym.make(REACH_SHIELDED_V1_ID, human_motion=None, shield={"intervention_penalty": 2.0})
    again = gym.make(env.spec)
    assert isinstance(again, ShieldWrapper) and again.intervention_penalty == 2.0
    assert _wrapper_chain(again) == _wrapper_chain(env)
    env.close()
    again.close()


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


@pytest.mark.parametrize("condition", ["C0", "C1"])
def test_hsmm_mpc_passes_the_v1_drawing_test(condition):
    """The nominal policy, as ``safeshield reproduce`` builds it (seed 2: 123 interventions on C
    under the shield), meets v1's success, drawing test included."""
    from policies.hsmm_mpc import HSMMMPCPolicy
    from policies.jobs.experiments.reproduce import REPLANNING, _placement, load_experiment
    from policies.models import load_policy_config

    cfg = load_experiment()
    kw = {**cfg.env, "letter": "C"}
    if condition == "C0":
        kw["human_motion"] = None
        kw.pop("human_placement", None)
    else:
        kw["human_motion"] = cfg.human_motion
        kw["human_placement"] = _placement(cfg, 2)
    shield = None if condition == "C0" else {"config": cfg.shield}
    env = make_env(shield, env_id=DRAW_LETTER_V1_ID, **kw)
    policy = HSMMMPCPolicy.from_env(
        env,
        replanning=REPLANNING[condition],
        policy_config=load_policy_config("C", **cfg.policy),
    )
    infos = []
    (stats,) = run_episodes(
        env, policy, seed=cfg.seed + 2, on_step=lambda step: infos.append(step.info) and False
    )
    env.close()
    info = infos[-1]
    interventions = sum(int(i["cost_intervention"]) for i in infos)
    assert stats.steps < 600 and info["is_success"] and info["drawing_error"] < 0.01
    assert (interventions > 0) == (condition == "C1")
