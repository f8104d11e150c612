"""Replanning around the human: the derived via-point weight (C2) and the shield-aware planner
(C3) against the shield's own sets."""

from __future__ import annotations

import copy
import dataclasses
import itertools

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from policies.hsmm_mpc import HSMMMPCPolicy
from policies.models import load_policy_config
from policies.replanning import ShieldAwareConfig, ShieldAwareReplanner, via_weight
from safeshield_env.human.motion import ARM
from safeshield_env.human.sensor import Measurement
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from tests.agents.via_checks import assert_same_via_points, random_arm

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

DT = 1.0 / 60.0


@pytest.fixture(scope="module")
def c3(tmp_path_factory):
    """The C3 policy of letter C (no human in the env: the tests make their own)."""
    env = gym.make(safeshield_env.ENV_ID, letter="C", human_motion=None)
    cache = tmp_path_factory.mktemp("models")
    policy = HSMMMPCPolicy.from_env(env, replanning="shield", cache_dir=cache)
    yield env, policy
    env.close()


def _arm(shoulder, elbow, wrist, vel=None) -> Measurement:
    pos = np.array([shoulder, elbow, wrist], dtype=float)
    v = np.zeros((3, 3)) if vel is None else np.asarray(vel, dtype=float)
    return Measurement(stamp=0.0, names=ARM, pos=pos, vel=v, diff_dt=DT)


def _plan(policy: HSMMMPCPolicy, env) -> tuple[np.ndarray, np.ndarray]:
    """The policy's first plan from the letter's start: state xi0 and trajectory (N + 1, 6)."""
    model = policy.model.filter()
    xi0 = np.concatenate([env.unwrapped.ref[0, :3], np.zeros(3)])
    model.update(xi0)
    seq = model.predict(policy.horizon)
    return xi0, seq


def test_derived_via_weight_moves_the_plan_by_the_fraction_asked(c3):
    env, policy = c3
    xi0, seq = _plan(policy, env)
    mpc = copy.deepcopy(policy.mpc)
    for fraction in (0.5, 0.9):
        mpc.c_x = via_weight(mpc, xi0, seq, (10, 20), fraction)
        _, base, _ = mpc.solve(xi0, seq)
        for h in (10, 20):
            # across the plan's velocity, as the probe; 3 cm as a via-point would ask
            v = base[h, 3:]
            e = np.cross(v, [0.0, 0.0, 1.0])
            e /= np.linalg.norm(e)
            _, moved, _ = mpc.solve(xi0, seq, via_points={h: (base[h, :3] + 0.03 * e, None)})
            got = float((moved[h, :3] - base[h, :3]) @ e) / 0.03
            assert got == pytest.approx(fraction, abs=0.08), (fraction, h)
    # the paper's c_x = 2e-3 in SI units hardly moves it (why the weight is derived)
    mpc.c_x = 2e-3
    _, base, _ = mpc.solve(xi0, seq)
    _, moved, _ = mpc.solve(xi0, seq, via_points={10: (base[10, :3] + [0, 0.03, 0], None)})
    assert abs(moved[10, 1] - base[10, 1]) < 0.003


def test_region_is_the_shields_own_sets():
    """With one model and no extrapolation, C3's region is the occupancy's capsules."""
    cfg = ShieldConfig.load("paper")
    hand = ShieldAwareReplanner(
        cfg, DT, 10.0, _hand_stub(), (np.full(3, -1.0), np.full(3, 1.0)), np.array([1.0, 0, 0])
    )
    occ = HumanOccupancy(dataclasses.replace(cfg, model="arm"), "reachable")
    rng = np.random.default_rng(0)
    for _ in range(20):
        m = _arm(*rng.normal(0.0, 0.3, (3, 3)), vel=rng.normal(0.0, 0.5, (3, 3)))
        ta = rng.uniform(0.0, 0.05, 4)
        tb = ta + rng.uniform(0.0, 0.08, 4)
        got = hand.region(m, np.zeros(4), tb, ta)
        want = occ.capsules(m, ta, tb)
        np.testing.assert_allclose(got.radius, want.radius, atol=1e-9)
        np.testing.assert_allclose(got.a, want.a, atol=1e-9)
        np.testing.assert_allclose(got.b, want.b, atol=1e-9)
    assert hand.region(_arm([np.nan] * 3, [0, 0, 0], [0, 0, 0]), [0.0], [0.1]) is None


def _hand_stub():
    from safeshield_env.geometry import Capsule

    return Capsule(np.zeros((1, 3)), np.array([[0.0, 0.0, 0.1]]), np.array([0.05]))


def _planner(policy: HSMMMPCPolicy, **cfg) -> ShieldAwareReplanner:
    sa = copy.copy(policy.shield_aware)
    sa.config = dataclasses.replace(sa.config, **cfg)
    sa.reset()
    return sa


def test_speed_limit_keeps_far_proposals_and_holds_then_stands_aside(c3):
    env, policy = c3
    x = env.unwrapped.ref[0, :3].astype(float)
    v = np.array([0.0, 0.3, 0.0])
    u = np.array([0.0, 5.0, 0.0])
    sa = _planner(policy, max_hold=0.1, yield_time=0.05)
    far = _arm([2.5, 0.0, 1.4], [2.5, 0.0, 1.1], [2.6, 0.0, 0.9])
    np.testing.assert_array_equal(sa.limit_speed(far, x, v, u), u)
    assert not sa.holding
    # the hand right on the EE's path: the proposal is not kept, the robot brakes and waits
    ahead = x + [0.0, 0.05, 0.0]
    near = _arm(ahead + [0.5, 0.0, 0.2], ahead + [0.25, 0.0, 0.0], ahead)
    out = sa.limit_speed(near, x, v, u)
    assert sa.holding and out[1] < 0.0  # braking along the velocity
    np.testing.assert_allclose(sa.limit_speed(near, x, np.zeros(3), u), 0.0)  # at rest: wait
    # at rest and still blocked: it waits for max_hold, then passes u for yield_time, and again
    sa.reset()
    kept = [np.array_equal(sa.limit_speed(near, x, np.zeros(3), u), u) for _ in range(30)]
    runs = [(k, len(list(g))) for k, g in itertools.groupby(kept)]
    wait = int(np.floor(0.1 / DT + 1e-9)) + 1  # first step with held * dt > max_hold
    assert runs[:4] == [(False, wait), (True, round(0.05 / DT)), (False, wait), (True, 3)]
    sa.reset()
    assert not np.array_equal(sa.limit_speed(near, x, np.zeros(3), u), u)


def test_via_points_leave_the_region_along_the_plane_normal(c3):
    env, policy = c3
    sa = _planner(policy, detour_window=None)
    xi0, seq = _plan(policy, env)
    _, traj, _ = policy.mpc.solve(xi0, seq)
    # a still arm reaching towards the plan's point 12 horizon steps ahead from the human's
    # side of the letter plane, as far off as leaves the point a few cm inside the region
    p, n = traj[12, :3], sa.normal
    steps = np.arange(sa.config.steps, len(traj), sa.config.steps)

    def caps_of(m):
        return sa.region(m, steps * DT, sa.plan_time(np.linalg.norm(traj[steps, 3:], axis=1)))

    def arm_at(d):
        wrist = p + d * n
        return _arm(wrist + 0.55 * n + [0, 0, 0.1], wrist + 0.25 * n, wrist)

    for d in np.linspace(0.2, 1.0, 161):
        m = arm_at(d)
        gap = sa.gaps(traj[12:13, :3], caps_of(m)[2:3])[0]
        if -0.06 < gap < -0.02:
            break
    else:
        pytest.fail("no placement leaves the plan a few cm inside the region")
    via = sa.via_points(m, traj)
    assert via, "a plan through the region gets via-points"
    # by default only while the way ahead is blocked (within detour_window of a hold)
    assert _planner(policy).via_points(m, traj) == {}
    steps = np.array(sorted(via))
    speed = np.linalg.norm(traj[steps, 3:], axis=1)
    caps = sa.region(m, steps * DT, sa.plan_time(speed))
    moved = np.array([via[h] for h in steps])
    assert np.all(sa.gaps(moved, caps) >= sa.config.margin - 1e-12)
    for h in steps:
        d = via[h] - traj[h, :3]
        along = float(d @ n)
        np.testing.assert_allclose(d, along * n, atol=1e-12)  # only off the plane
        assert 0.0 < abs(along) <= sa.config.max_detour + 1e-12
        assert along < 0.0  # away from the human (on the +normal side)
        lo, hi = sa.lo, sa.hi
        assert np.all(via[h] >= lo - 1e-9) and np.all(via[h] <= hi + 1e-9)


def _numpy_detours(sa, meas, traj):
    """Reference of the compiled detour search (its numpy first version)."""
    steps = np.arange(sa.config.steps, len(traj), sa.config.steps)
    caps = sa.region(meas, steps * DT, sa.plan_time(np.linalg.norm(traj[steps, 3:], axis=1)))
    if caps is None:
        return {}
    ee = np.ascontiguousarray(traj[steps, :3])
    near = sa.gaps(ee, caps) < sa.config.margin
    out = {}
    lam = np.linspace(0.0, sa.config.max_detour, 25)[1:]
    for j in np.flatnonzero(near):
        towards = 0.5 * (caps.a[j] + caps.b[j]).mean(axis=0) - ee[j]
        d = -sa.normal if float(towards @ sa.normal) > 0.0 else sa.normal
        cand = ee[j] + lam[:, None] * d
        inside = np.all((cand >= sa.lo - 1e-9) & (cand <= sa.hi + 1e-9), axis=1)
        good = inside & (sa.gaps(cand, caps[j]) >= sa.config.margin)
        if np.any(good):
            out[int(steps[j])] = cand[int(np.argmax(good))]
    return out


def test_compiled_detours_equal_the_numpy_reference(c3):
    env, policy = c3
    sa = _planner(policy, detour_window=None)
    xi0, seq = _plan(policy, env)
    _, traj, _ = policy.mpc.solve(xi0, seq)
    rng = np.random.default_rng(11)
    n_via = 0
    for _ in range(200):
        p = traj[rng.integers(4, len(traj)), :3]
        m = _arm(*random_arm(rng, p, 0.2), rng.normal(0.0, 0.3, (3, 3)))
        want = _numpy_detours(sa, m, traj)
        n_via += assert_same_via_points(sa.via_points(m, traj), want, atol=1e-12)
    assert n_via > 20  # the scenes exercise the search


def test_config_errors_name_the_field():
    from safeshield_env.errors import ConfigError

    for field, bad in (("steps", 0), ("margin", -1.0), ("max_hold", -0.1), ("yield_time", -1)):
        with pytest.raises(ConfigError, match=field):
            ShieldAwareConfig(**{field: bad})


def test_policy_rejects_an_unknown_mode(c3):
    env, policy = c3
    with pytest.raises(ValueError, match="replanning"):
        HSMMMPCPolicy(
            policy.model, policy.mpc, load_policy_config("C"), 10.0, DT, replanning="magic"
        )


def test_with_the_shields_check_it_waits_instead_of_standing_aside(c3):
    """Asking the shield, the planner holds as long as the shield would reject: it never passes
    a proposal the shield rejects after max_hold (that would only count interventions)."""
    env, policy = c3
    x = env.unwrapped.ref[0, :3].astype(float)
    u = np.array([0.0, 5.0, 0.0])
    sa = _planner(policy, max_hold=0.1, yield_time=0.05)
    sa.check = lambda cand: not np.any(cand)  # the shield takes only "stay at rest"
    near = _arm(x + [0.5, 0.0, 0.2], x + [0.25, 0.0, 0.0], x)
    outs = [sa.limit_speed(near, x, np.zeros(3), u) for _ in range(30)]
    assert all(not np.any(o) for o in outs)  # never u, over 3 x max_hold + yield_time
