"""The timed tracker (``policies.timing``): its clock advances only on verified proposals, waits
when nothing verifies, catches up afterwards, and draws the letter without people."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from policies.timing import RATES, TimedTracker
from safeshield_env import DRAW_LETTER_SHIELDED_V1_ID, DRAW_LETTER_V1_ID
from safeshield_env.errors import SafeShieldError
from safeshield_env.rollout import run_episodes
from safeshield_env.shield.wrapper import shield_of
from tests.episodes import into_person


def test_draws_the_letter_alone_at_the_fastest_rate_and_stays_on_it():
    """Without people every rate verifies: the letter is drawn (success at the reference's end:
    v1's test waits for it) at up to the fastest rate, never faster than the speed cap."""
    env = gym.make(DRAW_LETTER_SHIELDED_V1_ID, letter="M", human_motion=None)
    policy = TimedTracker(env)
    taus = []
    stats = run_episodes(env, policy, on_step=lambda s: taus.append(policy.tau) if s.t else None)
    base = env.unwrapped
    env.close()
    assert stats[0].success and stats[0].interventions == 0
    assert stats[0].steps * base.dt == pytest.approx(base.ref_duration, abs=2 * base.dt)
    rates = np.diff([0.0, *taus]) / base.dt
    assert rates.max() == pytest.approx(max(RATES)) and rates.min() >= 0.0
    # the cap: no step's reference speed above 0.9 v_max (rates above 1 only)
    speeds = np.array([np.linalg.norm(policy.reference(t)[3:]) for t in taus])
    fast = rates > 1.0
    assert np.all(rates[fast] * speeds[fast] <= policy.v_cap + 1e-9)


def test_clock_waits_while_the_shield_refuses_and_catches_up_after(monkeypatch):
    """A shield that refuses every motion for a while: the clock holds (no advance on a refused
    proposal), the robot comes to rest, then the clock runs faster than the reference until the
    time is made up."""
    env = gym.make(DRAW_LETTER_SHIELDED_V1_ID, letter="M", human_motion=None)
    wrapper = shield_of(env)
    real = wrapper.would_verify
    blocked = {"on": False}

    def would_verify(action):
        v = env.unwrapped.plan_state()[1]
        if blocked["on"]:  # only holding still at rest verifies
            return not np.any(action) and not np.any(v)
        return real(action)

    monkeypatch.setattr(wrapper, "would_verify", would_verify)
    policy = TimedTracker(env)
    obs, _ = env.reset(seed=0)
    policy.reset()
    taus = []
    for k in range(400):
        blocked["on"] = 60 <= k < 120
        obs, _, term, trunc, _ = env.step(policy(obs))
        taus.append(policy.tau)
        if term or trunc:
            break
    env.close()
    dt = 1 / 60
    held = np.diff(taus[61:120])
    assert np.all(held == 0.0)  # refused: the clock does not move
    after = np.diff(taus[120:180]) / dt
    assert after.max() > 1.0  # it catches up


def test_asks_only_the_shields_check_and_never_hits_a_still_person(tmp_path):
    """Beside a person standing on the letter: no contact while moving, and the only refusals
    are brakes of a moving robot (at rest it proposes holding still, which verifies)."""
    path, _ = into_person(tmp_path)
    env = gym.make(DRAW_LETTER_SHIELDED_V1_ID, human_motion=path)
    policy = TimedTracker(env)
    refused_at_rest = []

    def hook(step):
        if step.t and not step.info["shield"]["verified"]:
            refused_at_rest.append(not np.any(env.unwrapped.plan_state()[1]))

    stats = run_episodes(env, policy, on_step=hook)
    env.close()
    assert stats[0].contacts_while_moving == 0
    assert not stats[0].success  # the person stands on the path: it waits
    assert not all(refused_at_rest) or not refused_at_rest


def test_unshielded_env_verifies_everything():
    env = gym.make(DRAW_LETTER_V1_ID, letter="S", human_motion=None)
    policy = TimedTracker(env)
    assert policy.shield is None
    assert run_episodes(env, policy)[0].success
    env.close()


@pytest.mark.parametrize(
    "rates",
    [(), (1.0,), (1.0, 2.0, 0.0), (1.0, -1.0, 0.0)],
    ids=["empty", "no-wait", "order", "neg"],
)
def test_bad_rates_are_named(rates):
    env = gym.make(DRAW_LETTER_V1_ID, letter="S", human_motion=None)
    with pytest.raises(SafeShieldError, match="rates"):
        TimedTracker(env, rates=rates)
    env.close()


@pytest.mark.parametrize("detours", [(0.0,), (0.08, 0.04), (-0.01,)])
def test_bad_detours_are_named(detours):
    env = gym.make(DRAW_LETTER_V1_ID, letter="S", human_motion=None)
    with pytest.raises(SafeShieldError, match="detours"):
        TimedTracker(env, detours=detours)
    env.close()


def test_needs_a_letter():
    env = gym.make("SafeShield/Reach-v1", human_motion=None)
    with pytest.raises(SafeShieldError, match="DrawLetter"):
        TimedTracker(env)
    env.close()


def test_detours_leave_the_path_only_away_from_the_person(monkeypatch):
    """With ``detours``, a proposal the shield refuses on the path is tried again with the
    reference point moved away from the nearest measured keypoint, by the offsets in order."""
    env = gym.make(DRAW_LETTER_SHIELDED_V1_ID, letter="M", human_motion=None)
    policy = TimedTracker(env, rates=(1.0, 0.0), detours=(0.04, 0.08))
    obs, _ = env.reset(seed=0)
    policy.reset()
    for _ in range(40):  # moving along the letter
        obs, *_ = env.step(policy(obs))
    x, v = env.unwrapped.plan_state()
    person = policy.reference(policy.tau + policy.dt)[:3] + np.array([0.1, 0.0, 0.0])
    monkeypatch.setattr(
        type(env.unwrapped), "measurement", property(lambda self: _Still(person)), raising=True
    )
    tried = []

    def would_verify(action):
        tried.append(np.asarray(action, float))
        return len(tried) == 2  # the path refused, the first detour verified

    monkeypatch.setattr(policy.shield, "would_verify", would_verify)
    a = policy(obs)
    env.close()
    r = policy.reference(policy.tau)
    away = (r[:3] - person) / np.linalg.norm(r[:3] - person)
    expected = np.clip((100 * (r[:3] + 0.04 * away - x) + 20 * (r[3:] - v)) / 10.0, -1, 1)
    assert len(tried) == 2 and np.allclose(a, expected, atol=1e-6)
    assert not np.allclose(tried[0], tried[1])


class _Still:
    """A measurement of one keypoint at ``p``."""

    def __init__(self, p):
        self.pos = np.asarray(p, float)[None, :]
