"""The ceiling (``policies.oracle``): the reference-capped oracle without people is the
reference, a person on the path stops it, its times grow with the margin and shrink with the
faster cap, its schedules keep the limits, and replayed in PyBullet they keep the margin while
the arm moves (where a schedule that ignores the people does not)."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env  # noqa: F401  (registers the envs)
from policies.oracle import OracleProblem, OracleResult, oracle_episode, prepare, solve
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.errors import ConfigError, SafeShieldError

SEED = 50000
NAMES = ("shoulder", "elbow", "wrist")


class _StandingArm:
    """A scripted person who does not move: a horizontal arm held out from the robot's front
    (+x), its hand ending ``depth`` m past the point ``at``."""

    source = "standing-arm"
    names = NAMES

    def __init__(self, at: np.ndarray, depth: float = 0.02):
        wrist = np.asarray(at, float) + [0.15 - depth, 0.0, 0.0]  # + the 0.15 m hand, along -x
        self._pose = np.array([wrist + [0.5, 0.0, 0.0], wrist + [0.25, 0.0, 0.0], wrist])
        self.keypoints = {n: np.tile(self._pose[k], (2, 1)) for k, n in enumerate(NAMES)}

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self._pose, (np.size(times), 3, 3)).copy()

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        pos = self._pose
        return pos if names is None else pos[[NAMES.index(n) for n in names]]

    def on_env_reset(self, robot, rng) -> None:
        pass


def _make(**kw) -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make("SafeShield/DrawLetter-v1", letter="M", **kw)


@pytest.fixture(scope="module")
def reaching():
    env = _make(scenario="reaching", scenario_pool="test")
    yield env
    env.close()


@pytest.fixture(scope="module")
def reaching_problem(reaching) -> OracleProblem:
    return prepare(reaching, SEED, cut=0.15)


def test_without_people_the_reference_cap_is_the_reference():
    env = _make(human_motion=None)
    try:
        u = env.unwrapped
        r = oracle_episode(env, seed=0, speed_cap="reference")
        assert r.complete and r.progress == 1.0 and r.schedule[-1] == 1.0
        assert abs(r.time_s - u.ref_duration) <= u.dt + 1e-9
        # the arm never runs ahead of the reference's own speed: it arrives when it does
        moving = np.linalg.norm(np.diff(u.ref[:, :3], axis=0), axis=1) > 1e-9
        ref_motion = moving.sum() * u.dt
        assert ref_motion - 0.1 <= r.arrival_s <= ref_motion + 0.1
        fast = oracle_episode(env, seed=0, speed_cap="robot")
        assert fast.complete and fast.arrival_s < 0.5 * r.arrival_s
        assert fast.time_s == pytest.approx(u.ref_duration)  # completion waits for it
    finally:
        env.close()


def test_a_person_standing_on_the_path_blocks_it():
    probe = _make(human_motion=None)
    ref = probe.unwrapped.ref[:, :3]
    probe.close()
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))])
    on_path = ref[np.searchsorted(arc, 0.85 * arc[-1])]  # on the M's last leg
    env = _make(motion=_StandingArm(on_path))
    try:
        for cap in ("reference", "robot"):
            r = oracle_episode(env, seed=0, speed_cap=cap)
            assert not r.complete and r.time_s == pytest.approx(10.0)
            assert np.isnan(r.arrival_s)
            # it gets on (the arm's links meet the person before its pen does), then waits
            assert 0.2 < r.progress < 0.85
            assert len(r.schedule) == 601 and r.schedule[-1] == pytest.approx(r.progress)
    finally:
        env.close()
    # the same person 30 cm farther in front leaves the path free
    away = _make(motion=_StandingArm(on_path + [0.3, 0.0, 0.0]))
    try:
        assert oracle_episode(away, seed=0, speed_cap="reference").complete
    finally:
        away.close()


def test_times_grow_with_the_margin_and_the_robot_cap_is_faster(reaching_problem):
    margins = (0.0, 0.02, 0.05, 0.08, 0.12)
    times = {
        cap: [solve(reaching_problem, m, cap).time_s for m in margins]
        for cap in ("reference", "robot")
    }
    for cap, ts in times.items():
        assert all(a <= b + 1e-9 for a, b in zip(ts, ts[1:])), (cap, ts)
    assert all(f <= s + 1e-9 for f, s in zip(times["robot"], times["reference"])), times
    assert times["reference"][-1] > times["reference"][0]  # the people matter in this episode


def _span_max(cap: np.ndarray, ds: float, s0: float, s1: float) -> float:
    grid = np.arange(len(cap)) * ds
    inside = cap[(grid >= s0) & (grid <= s1)]
    ends = np.interp([s0, s1], grid, cap)
    return float(max(ends.max(), inside.max() if inside.size else 0.0))


@pytest.mark.parametrize("cap", ["reference", "robot"])
@pytest.mark.parametrize("margin", [0.0, 0.05])
def test_the_schedule_keeps_the_speed_and_acceleration_caps(reaching_problem, cap, margin):
    p = reaching_problem
    r = solve(p, margin, cap)
    assert isinstance(r, OracleResult) and r.margin == margin and r.speed_cap == cap
    assert len(r.schedule) == len(r.speed) == round(r.time_s / p.dt) + 1
    s, v = r.schedule * r.path_length, r.speed
    assert s[0] == 0.0 and v[0] == 0.0
    assert v[-1] == 0.0 or not r.complete
    assert np.all(np.diff(s) >= 0.0) and np.all(v >= 0.0)
    dv = p.a_max * p.dt / p.levels
    # constant acceleration in every step: the distance is the mean speed times dt
    np.testing.assert_allclose(np.diff(s)[s[1:] < r.path_length],
                               (0.5 * (v[:-1] + v[1:]) * p.dt)[s[1:] < r.path_length],
                               atol=1e-9)  # fmt: skip
    assert np.abs(np.diff(v)).max() <= p.a_max * p.dt + 1e-9
    assert v.max() <= p.v_max + 1e-9
    limit = p.cap(cap)
    for t in range(len(v) - 1):
        if v[t] or v[t + 1]:
            allowed = _span_max(limit, p.ds, s[t], s[t + 1]) + dv  # rounded up to a level
            assert max(v[t], v[t + 1]) <= max(allowed, dv) + 1e-9, t
    if cap == "reference":
        assert v.max() <= limit.max() + dv + 1e-9


def _replay_min_distance(env, p: OracleProblem, r: OracleResult) -> float:
    """The smallest PyBullet distance (m) of the arm from the people while it moves, at the
    oracle's instants: the arm set to the schedule's joints (interpolated along the path),
    the body posed through the env."""
    u = env.unwrapped
    body, n = u.people.body, p.substeps
    s = r.schedule * r.path_length
    v = r.speed
    samples = np.arange(len(p.path)) * p.ds
    zero = np.zeros(p.joints.shape[1])
    worst = np.inf
    for t in range(len(v) - 1):
        if not (v[t] or v[t + 1]):
            continue
        a = (v[t + 1] - v[t]) / p.dt
        for k in range(n + 1):
            sigma = k * p.dt / n
            here = min(s[t] + v[t] * sigma + 0.5 * a * sigma * sigma, p.length)
            q = np.array([np.interp(here, samples, p.joints[:, j]) for j in range(len(zero))])
            u.arm.drive(q, zero)
            body.update(t * p.dt + sigma)
            worst = min(worst, body.distance(max_distance=1.0))
    return worst


def test_replayed_in_pybullet_the_schedule_keeps_the_margin(reaching, reaching_problem):
    margin = 0.05
    p = reaching_problem
    reaching.reset(seed=SEED)  # the people the problem was prepared with
    for cap in ("reference", "robot"):
        r = solve(p, margin, cap)
        assert r.progress > 0.5  # it drives (completing or not)
        assert _replay_min_distance(reaching, p, r) >= margin - 1e-6
    # a schedule that ignores the people comes closer than the margin: the check can fail
    blind = dataclasses.replace(p, clearance=np.full_like(p.clearance, np.inf))
    assert _replay_min_distance(reaching, p, solve(blind, margin, "robot")) < margin


def test_bad_arguments_are_clear_errors(reaching, reaching_problem):
    with pytest.raises(ConfigError, match="speed_cap"):
        oracle_episode(reaching, SEED, speed_cap="fast")
    with pytest.raises(ConfigError, match="margin"):
        oracle_episode(reaching, SEED, margin=-0.01)
    with pytest.raises(ConfigError, match="cut"):
        solve(reaching_problem, margin=0.5)
    env = gym.make("SafeShield/Reach-v1")
    try:
        assert not isinstance(env.unwrapped, DrawLetterEnv)
        with pytest.raises(SafeShieldError, match="DrawLetter"):
            oracle_episode(env, 0)
    finally:
        env.close()
