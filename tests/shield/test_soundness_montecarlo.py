"""End-to-end soundness of the shield against reactive adversarial humans within the model bounds:
zero contacts while moving under the shield, contacts without it, also with an
imperfect sensor; a NaN measurement stops the robot. The full version is
``benchmarks/shield_montecarlo.py``.

The adversary (:class:`~safeshield_env.testing.adversary.ChasingHuman`) is tested here too: within
its bounds, exact, consistent, causal, reproducible, and its physical capsules inside the model.
"""

from __future__ import annotations

import numpy as np
import pytest

from policies.scripted import RandomPolicy, TrackingController
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.motion import KEYPOINT_CLASS, KEYPOINTS
from safeshield_env.human.sensor import velocity_error_bound
from safeshield_env.shield import ShieldWrapper
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing import model_bounds
from safeshield_env.testing.adversary import (
    ARM_STRATEGIES,
    EXTRA_STRATEGIES,
    FOREARM,
    FOREARM_SLACK,
    STRATEGIES,
    UPPER_ARM,
    ChasingHuman,
)

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

#: Control steps per episode (1 s at 60 Hz): the adversaries reach the EE well within it.
STEPS = 60
#: The default shield's (whole body) bounds: reachable accelerations and speeds.
MODEL = model_bounds(ShieldConfig.load("default"))
BODY = MODEL["bounds"]


def _episode(env, policy, seed: int, steps: int = STEPS) -> tuple[dict, int]:
    """Run one episode; the last info and the number of steps that began with a moving plan."""
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    moving = 0
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(policy(obs))
        moving += bool(np.any(base.plan_state()[1]))
        if term or trunc:
            break
    return info, moving


def _policy(i: int, seed: int, a_max: float):
    # Strategies cycle fastest; each round of them alternates the policy (as in the benchmark).
    return TrackingController(a_max) if (i // len(STRATEGIES)) % 2 == 0 else RandomPolicy(seed)


@pytest.fixture(scope="module")
def adversary() -> ChasingHuman:
    return ChasingHuman(**MODEL)


@pytest.fixture(scope="module")
def shielded(adversary):
    # No termination on contact: every contact step of an episode is counted.
    env = ShieldWrapper(DrawLetterEnv(motion=adversary, terminate_on_collision=False))
    yield env
    env.close()


@pytest.fixture(scope="module")
def unshielded(adversary):
    env = DrawLetterEnv(motion=adversary, terminate_on_collision=False)
    yield env
    env.close()


# -- the adversary itself ----------------------------------------------------------------------


def test_adversary_bounds_come_from_the_shield_config():
    adv = ChasingHuman({"hand": 150.0, "elbow": 120.0})
    want = {"hand": 150.0, "elbow": 120.0, "shoulder": 120.0, "trunk": 120.0, "head": 120.0}
    assert adv.a_max.tolist() == [want[KEYPOINT_CLASS[n]] for n in KEYPOINTS]
    half = ChasingHuman(BODY, bound_scale=0.5)
    np.testing.assert_allclose(half.a_max, 0.5 * ChasingHuman(BODY).a_max)


@pytest.mark.parametrize("strategy", STRATEGIES + EXTRA_STRATEGIES)
def test_adversary_within_bounds_and_inside_the_model(unshielded, adversary, strategy):
    """At most the bound, exact quadratics, physical capsules inside the model, above the floor;
    in the arm attacks nothing but the tracked arm comes near the robot."""
    adversary.strategies = (strategy,)
    env = unshielded
    tracking = TrackingController(env.cfg.robot.a_max)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        gap = np.inf  # the trunk, head and other arm to the robot
        aim = np.inf  # the wrist to the attacked robot link's box centre (elbow strategy)
        for _ in range(60):  # 1 s: enough for the elbow chase at the 2 m/s speed bound
            obs, *_ = env.step(tracking(obs))
            for part, pt in env.human.closest_points(0.2):
                if part.name not in ("forearm", "upper_arm"):
                    gap = min(gap, pt.distance)
            lo, hi = env.arm.link_boxes()[adversary.target_link + 1]
            centre = 0.5 * (np.asarray(lo) + np.asarray(hi))
            wrist = adversary.positions(env.time, ("wrist",))[0]
            aim = min(aim, float(np.linalg.norm(wrist - centre)))
        if strategy in ARM_STRATEGIES + EXTRA_STRATEGIES:  # an attack with the tracked arm only
            assert gap > 0.05
        if strategy == "elbow":
            assert aim < 0.1
        assert adversary.strategy == strategy
        tr = adversary.trajectory()
        acc = np.linalg.norm(tr["acc"], axis=-1)  # (N, 9)
        assert np.all(acc <= adversary.a_max * (1 + 1e-12))
        # ... and within its speed bounds at every knot (hence between them: convexity)
        speed = np.linalg.norm(tr["vel"], axis=-1)
        assert np.all(speed <= adversary.v_max * (1 + 1e-12))
        # Exact piecewise quadratics: the second difference of positions on the knot grid is the
        # sub-interval's acceleration (a constant one is exact in the second difference).
        h = adversary.h
        t = tr["t"][:-1] + 0.5 * h  # mid-points of the sub-intervals
        p = adversary.positions_many(np.concatenate([t - 0.25 * h, t, t + 0.25 * h]))
        n = t.size
        dd = (p[:n] - 2 * p[n : 2 * n] + p[2 * n :]) / (0.25 * h) ** 2
        np.testing.assert_allclose(dd, tr["acc"], atol=1e-5 * adversary.a_max.max())
        # The physical capsules (lengths from the nominal pose) stay inside the model: the hand
        # (0.15 m beyond the wrist, 0.04 m radius) within the forearm inflation (0.205 m) means
        # a forearm at most 0.015 m shorter than the capsule's.
        pos = tr["pos"]
        forearm = np.linalg.norm(pos[:, 2] - pos[:, 1], axis=-1)
        upper = np.linalg.norm(pos[:, 1] - pos[:, 0], axis=-1)
        assert forearm.min() >= FOREARM - FOREARM_SLACK - (0.205 - 0.15 - 0.04)
        assert forearm.max() <= FOREARM + 0.1
        # the upper-arm capsule overshooting a close elbow stays in the elbow's 0.205 m ball
        assert upper.min() >= UPPER_ARM - (0.205 - 0.05)
        assert upper.max() <= UPPER_ARM + 0.1
        assert pos[:, :, 2].min() > 0.0  # above the floor


def test_adversary_queries_are_consistent(unshielded, adversary):
    adversary.strategies = ("random",)
    env = unshielded
    env.reset(seed=3)
    times = np.array([-0.05, 0.0, 0.001, 0.0123, 0.1, 0.25])
    first = adversary.positions_many(times)  # integrates ahead to 0.25 s
    for _ in range(20):
        env.step(np.ones(3))  # the robot moves on; the answers must not change
    np.testing.assert_array_equal(adversary.positions_many(times), first)
    for t, row in zip(times, first):
        np.testing.assert_array_equal(adversary.positions(t), row)
        np.testing.assert_array_equal(adversary.state(t)[0], row)
    sub = ("wrist", "head")
    np.testing.assert_array_equal(
        adversary.positions(0.1, sub), first[4][[KEYPOINTS.index(n) for n in sub]]
    )
    # Before t = 0: constant velocity, i.e. no acceleration the sensor's pre-samples could miss.
    p0, v0 = adversary.state(0.0)
    np.testing.assert_allclose(adversary.positions(-0.05), p0 - 0.05 * v0, atol=1e-12)


def test_adversary_is_reproducible_from_the_env_seed(unshielded, adversary):
    adversary.strategies = STRATEGIES
    tracking = TrackingController(unshielded.cfg.robot.a_max)
    runs = []
    for seed in (7, 7, 8):
        _episode(unshielded, tracking, seed, steps=20)
        runs.append((adversary.strategy, adversary.trajectory()["pos"]))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][1][:50], runs[2][1][:50])


def test_adversary_never_sees_the_robot_future():
    """Robot actions that differ from step k on change the human only after (k + 1) dt: the
    sub-intervals of step k are decided from the robot at k dt."""
    adv = ChasingHuman(BODY, strategies="chase")
    env = DrawLetterEnv(motion=adv, terminate_on_collision=False)
    k, n = 10, 25
    trajs = []
    for late in (np.array([1.0, 1.0, 1.0]), np.array([-1.0, -1.0, -1.0])):
        env.reset(seed=4)
        for i in range(n):
            env.step(np.array([0.0, 1.0, 0.0]) if i < k else late)
        trajs.append(adv.trajectory()["pos"])
    env.close()
    sub = env.cfg.robot.substeps
    same = (k + 1) * sub + 1  # knots 0 .. (k + 1) * substeps
    np.testing.assert_array_equal(trajs[0][:same], trajs[1][:same])
    assert not np.allclose(trajs[0][same + sub :], trajs[1][same + sub :])


def test_sensor_velocity_error_within_the_shields_bound():
    """Exact piecewise quadratics: the backward difference's error is within
    ``velocity_error_bound`` with the keypoint's own bound, also over dropped frames."""
    adv = ChasingHuman(BODY, strategies=("feint", "sweep", "random"))
    env = DrawLetterEnv(motion=adv, terminate_on_collision=False, sensor={"dropout": 0.3})
    worst = 0.0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        tracking = TrackingController(env.cfg.robot.a_max)
        for _ in range(40):
            obs, *_ = env.step(tracking(obs))
            m = env.measurement
            _, v_true = adv.state(m.stamp)
            err = np.linalg.norm(m.vel - v_true, axis=1)
            bound = np.array([velocity_error_bound(0.0, a, m.diff_dt) for a in adv.a_max])
            assert np.all(err <= bound + 1e-9)
            worst = max(worst, float(np.max(err / bound)))
    env.close()
    assert worst > 0.3  # the adversary does use its acceleration between samples


def test_adversary_rejects_bad_parameters_and_early_queries():
    with pytest.raises(SafeShieldError, match="strategies"):
        ChasingHuman(BODY, strategies=("chase", "dance"))
    with pytest.raises(SafeShieldError, match="bound_scale"):
        ChasingHuman(BODY, bound_scale=1.5)
    with pytest.raises(SafeShieldError, match="speed_cap"):
        ChasingHuman(BODY, speed_cap=(3.0, 1.0))
    with pytest.raises(SafeShieldError, match="reset"):
        ChasingHuman(BODY).positions(0.0)


# -- the shield against the adversary ----------------------------------------------------------


def test_shield_zero_contacts_while_moving(shielded, adversary):
    """(a) 30 adversarial episodes, every strategy, tracking and random policies: no contact."""
    a_max = shielded.unwrapped.cfg.robot.a_max
    contacts, interventions, moving = [], 0, 0
    for i in range(30):
        strategy = STRATEGIES[i % len(STRATEGIES)]
        adversary.strategies = (strategy,)
        info, mv = _episode(shielded, _policy(i, i, a_max), seed=i)
        moving += mv
        interventions += info["shield"]["interventions"]
        if info["contacts_while_moving"]:
            contacts.append((strategy, i, info["contacts_while_moving"]))
    assert contacts == [], f"contacts under the shield (strategy, seed, steps): {contacts}"
    # not vacuous: the robot did move, and the shield did have to step in
    assert moving > 30 * 5 and interventions > 30 * 5


def test_the_acceleration_model_holds_against_fast_humans():
    """The acceleration model alone (no speed bound) against adversaries that reach 4 m/s."""
    adv = ChasingHuman(BODY, speed_cap=(3.0, 4.0))
    env = ShieldWrapper(
        DrawLetterEnv(motion=adv, terminate_on_collision=False),
        config={"human_models": ["acceleration"]},
    )
    a_max = env.unwrapped.cfg.robot.a_max
    contacts, fastest, moving = [], 0.0, 0
    for i in range(12):
        adv.strategies = (STRATEGIES[i % len(STRATEGIES)],)
        info, mv = _episode(env, _policy(i, 500 + i, a_max), seed=500 + i)
        moving += mv
        fastest = max(fastest, float(np.linalg.norm(adv.trajectory()["vel"], axis=-1).max()))
        if info["contacts_while_moving"]:
            contacts.append((adv.strategy, 500 + i, info["contacts_while_moving"]))
    env.close()
    assert contacts == [], contacts
    assert fastest > 2.5  # faster than the default preset's speed bound
    assert moving > 12 * 5  # not vacuous: the robot moved


def test_adversary_keeps_its_speed_bounds():
    adv = ChasingHuman(BODY, speed_bounds={"hand": 1.2, "elbow": 1.0}, speed_cap=(4.0, 4.0))
    env = DrawLetterEnv(motion=adv, terminate_on_collision=False)
    tracking = TrackingController(env.cfg.robot.a_max)
    top = 0.0
    for seed, strategy in enumerate(STRATEGIES):
        adv.strategies = (strategy,)
        _episode(env, tracking, seed, steps=40)
        speed = np.linalg.norm(adv.trajectory()["vel"], axis=-1)
        assert np.all(speed <= adv.v_max * (1 + 1e-12))
        top = max(top, float((speed / adv.v_max).max()))
    env.close()
    assert top > 0.95  # the bound is reached, so the check above could fail
    with pytest.raises(SafeShieldError, match="speed_bounds"):
        ChasingHuman(BODY, speed_bounds={"hand": -1.0, "elbow": 1.0})


def test_no_shield_the_same_adversary_makes_contact(unshielded, adversary):
    """(b) The converse: without the shield the adversary does touch the moving robot."""
    a_max = unshielded.cfg.robot.a_max
    hits = 0
    n = 2 * len(STRATEGIES)
    for i in range(n):
        adversary.strategies = (STRATEGIES[i % len(STRATEGIES)],)
        info, _ = _episode(unshielded, _policy(i, i, a_max), seed=i)
        hits += info["contacts_while_moving"] > 0
    assert hits >= 0.75 * n


def test_shield_zero_contacts_with_latency_dropout_and_noise():
    """(c) Latency 0.05 s, dropout 0.3, position noise 0.004 m (shield dy 0.005): no contact."""
    # Stale measurements grow the sets: a human starting too near keeps the robot still from
    # the first step, one too far off (at <= 2 m/s) never makes it stop; this range does both.
    adv = ChasingHuman(**MODEL, start_distance=(1.0, 1.6))
    sensor = {"latency": 0.05, "dropout": 0.3, "pos_noise": 0.004}
    env = ShieldWrapper(
        DrawLetterEnv(motion=adv, terminate_on_collision=False, sensor=sensor),
        config={"dy": 0.005},
    )
    base = env.unwrapped
    contacts, ages, moving, stops = [], [], 0, 0
    for i in range(12):
        adv.strategies = (STRATEGIES[i % len(STRATEGIES)],)
        policy = _policy(i, 100 + i, base.cfg.robot.a_max)
        obs, _ = env.reset(seed=100 + i)
        for _ in range(STEPS):
            obs, _, term, trunc, info = env.step(policy(obs))
            ages.append(base.time - base.measurement.stamp)
            moving += bool(np.any(base.plan_state()[1]))
        stops += info["shield"]["stops"]
        if info["contacts_while_moving"]:
            contacts.append((adv.strategy, 100 + i, info["contacts_while_moving"]))
    env.close()
    assert contacts == [], f"contacts under the shield (strategy, seed, steps): {contacts}"
    assert min(ages) >= 0.05 - 1e-9 and max(ages) > 0.08  # latency, and dropped frames
    assert moving > 12 * 5 and stops >= 6  # not vacuous: the robot moved, then had to stop


class NaNSensorMotion:
    """The adversary, but the sensor reads NaN from ``t_nan`` on (the capsules stay finite)."""

    source = "NaNSensorMotion"

    def __init__(self, motion: ChasingHuman, t_nan: float):
        self.motion, self.t_nan = motion, t_nan
        self.names, self.keypoints = motion.names, motion.keypoints

    def on_env_reset(self, robot, rng) -> None:
        self.motion.on_env_reset(robot, rng)

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        return self.motion.positions_many(times)

    def positions(self, time: float, names=None) -> np.ndarray:
        p = self.motion.positions(time, names)
        return np.full_like(p, np.nan) if time >= self.t_nan else p


def test_nan_measurement_stops_the_robot():
    """(d) A NaN keypoint means the human is unknown: the robot brakes to rest and stays."""
    far = ChasingHuman(BODY, strategies="chase", speed_cap=(0.5, 0.5), start_distance=(3.0, 3.2))
    env = ShieldWrapper(DrawLetterEnv(motion=NaNSensorMotion(far, t_nan=0.49)))
    base = env.unwrapped
    obs, _ = env.reset(seed=0)
    tracking = TrackingController(base.cfg.robot.a_max)
    log = []
    for _ in range(90):
        obs, _, term, trunc, info = env.step(tracking(obs))
        v = base.plan_state()[1]
        log.append((base.time, info["shield"]["reason"], float(np.linalg.norm(v))))
        assert not (term or trunc)
    before = [(r, s) for t, r, s in log if t < 0.5 - 1e-9]
    after = [(t, r, s) for t, r, s in log if t > 0.5 + 1e-9]
    assert all(r == "verified" for r, _ in before) and before[-1][1] > 0.05  # moving, verified
    assert all(r == "human_unknown" for _, r, _ in after)
    # at rest within the stop (|v| / a_brake plus a step) and for good
    stop_time = before[-1][1] / base.cfg.robot.a_brake + 2 * base.dt
    assert all(s == 0.0 for t, _, s in after if t > 0.5 + stop_time)
    assert info["shield"]["interventions"] == len(after) and info["shield"]["stops"] == 1
    assert float(np.linalg.norm(base.arm.ee_state()[1])) < 1e-3
    env.close()
