"""The one episode loop's per-step hook, the env factory, and the trivial policies."""

from __future__ import annotations

import numpy as np
import pytest

from policies.scripted import RandomPolicy, TrackingController, zero_policy
from safeshield_env.envs.make import make_env, shield_options
from safeshield_env.errors import ConfigError
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.shield import ShieldWrapper


@pytest.fixture(scope="module")
def env():
    e = make_env(human_motion=None, max_episode_steps=240)  # M: 4.0 s
    yield e
    e.close()


def test_hook_sees_reset_then_every_step(env):
    seen: list[Step] = []
    policy = RandomPolicy(seed=4)
    stats = run_episodes(env, policy, episodes=2, seed=7, on_step=seen.append)
    for ep, s in enumerate(stats):
        mine = [x for x in seen if x.episode == ep]
        assert [x.t for x in mine] == list(range(s.steps + 1))
        assert all(x.seed == 7 + ep and x.env is env for x in mine)
        first, last = mine[0], mine[-1]
        assert first.action is None and first.reward == 0.0 and not first.terminated
        assert last.terminated or last.truncated
        assert sum(x.reward for x in mine) == pytest.approx(s.return_)
    # the actions the hook saw are the policy's, in order
    replay = RandomPolicy(seed=4)
    for x in (x for x in seen if x.t > 0):
        np.testing.assert_array_equal(x.action, replay(x.obs))


def test_hook_ends_the_episode_early(env):
    def stop_at_5(step: Step) -> bool:
        return step.t >= 5

    stats = run_episodes(env, zero_policy, episodes=2, on_step=stop_at_5)
    assert [s.steps for s in stats] == [5, 5]
    (none,) = run_episodes(env, zero_policy, on_step=lambda step: True)
    assert none.steps == 0 and none.return_ == 0.0


def test_hook_reads_the_simulation(env):
    times: list[float] = []
    a_max = env.unwrapped.cfg.robot.a_max

    def record(step: Step) -> bool:
        times.append(step.env.unwrapped.time)
        return step.t >= 3

    run_episodes(env, TrackingController(a_max), on_step=record)
    dt = env.unwrapped.dt
    np.testing.assert_allclose(times, np.arange(4) * dt, atol=1e-12)


def test_make_env_with_and_without_shield():
    plain = make_env(human_motion=None)
    try:
        assert not isinstance(plain, ShieldWrapper)
    finally:
        plain.close()
    shielded = make_env({"config": "paper", "intervention_penalty": 0.5}, letter="S")
    try:
        assert isinstance(shielded, ShieldWrapper) and shielded.intervention_penalty == 0.5
        assert shielded.unwrapped.cfg.task.letter == "S"
        obs, _ = shielded.reset(seed=0)
        _, _, _, _, info = shielded.step(np.zeros(3, np.float32))
        assert "shield" in info
    finally:
        shielded.close()


def test_shield_argument_is_checked():
    assert shield_options(None) is None and shield_options(False) is None
    assert shield_options(True) == {} and shield_options({"config": "paper"}) == {"config": "paper"}
    assert shield_options("paper") == {"config": "paper"}  # a preset name
    with pytest.raises(ConfigError, match="shield: expected true/false, a preset name or"):
        make_env(3)
    with pytest.raises(ConfigError, match="unknown shield option 'confg'; known keys"):
        make_env({"confg": "paper"})


def test_random_policy_is_seeded_and_in_bounds():
    a, b, c = RandomPolicy(3), RandomPolicy(3), RandomPolicy(4)
    obs = np.zeros(32)
    xs = np.array([a(obs) for _ in range(50)])
    assert xs.dtype == np.float32 and xs.shape == (50, 3)
    assert np.all(np.abs(xs) <= 1.0) and xs.std() > 0.3
    np.testing.assert_array_equal(xs, [b(obs) for _ in range(50)])
    assert not np.array_equal(xs[0], c(obs))
    assert RandomPolicy(0, dim=5)(obs).shape == (5,)


def test_time_counts_a_failure_at_the_episode_limit():
    """``time_s``: the steps on success, the limit (240 steps here) on a failure, also one
    the hook ended early; ``progress`` from the last info; ``summarize``'s means of both."""
    from safeshield_env.rollout import summarize

    env = make_env(human_motion=None, letter="S", max_episode_steps=240)  # S: 189 steps
    dt = env.unwrapped.dt
    (idle,) = run_episodes(env, zero_policy)
    assert not idle.success and idle.steps == 240 and idle.time_s == pytest.approx(240 * dt)
    (cut,) = run_episodes(env, zero_policy, on_step=lambda step: step.t >= 5)
    assert cut.steps == 5 and cut.time_s == pytest.approx(240 * dt)
    (done,) = run_episodes(env, TrackingController(env.unwrapped.cfg.robot.a_max))
    env.close()
    assert done.success and done.steps < 240 and done.time_s == pytest.approx(done.steps * dt)
    assert done.progress == 1.0 and idle.progress < 0.1
    s = summarize([idle, done])
    assert s["time_mean"] == pytest.approx((240 + done.steps) * dt / 2)
    assert s["progress_mean"] == pytest.approx((idle.progress + 1.0) / 2)
    assert "time_s" in done.as_dict() and "progress" in done.as_dict()
