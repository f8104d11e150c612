"""``robot.control: dynamic``: the arm driven through PyBullet's physics along the verified joint
path, the shield's tracking bound and settle interval, and the online check that fires when the
bound fails."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from policies.scripted import RandomPolicy, TrackingController
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.errors import ConfigError
from safeshield_env.human.sensor import Measurement
from safeshield_env.robot.command import ExactInput
from safeshield_env.robot.config import DYNAMIC_TRACKING, RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.reach.stop import fail_safe_stop
from safeshield_env.robot.tracking import TrackingBoundExceeded, inflated, link_displacement
from safeshield_env.shield import ShieldWrapper
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.verifier import Verifier
from safeshield_env.sim.arm import TRACKING_POLE, tracking_gains
from safeshield_env.sim.robot import MOVING_JOINT_SPEED
from safeshield_env.testing import model_bounds
from safeshield_env.testing.adversary import STRATEGIES, ChasingHuman


def test_tracking_figures_resolve_per_control_mode():
    assert RobotConfig().tracking() == (0.0, 0.0)
    assert RobotConfig(name="iiwa", control="dynamic").tracking() == DYNAMIC_TRACKING["iiwa"]
    assert RobotConfig(control="dynamic", tracking_bound=0.02).tracking() == (
        0.02,
        DYNAMIC_TRACKING["panda"][1],
    )
    with pytest.raises(ConfigError, match="tracking_bound"):
        RobotConfig(tracking_bound=-1.0)


def test_inflated_model_grows_every_capsule_and_leaves_the_original():
    model = RobotModel.load("panda")
    big = inflated(model, 0.01)
    np.testing.assert_allclose(
        big.capsule_arrays.radius, model.capsule_arrays.radius + 0.01, rtol=0, atol=1e-15
    )
    assert inflated(model, 0.0) is model
    q = model.home.copy()
    a, b = big.capsules_at(q), model.capsules_at(q)
    np.testing.assert_array_equal(a.a, b.a)
    assert link_displacement(model, q, q) == 0.0
    q2 = q.copy()
    q2[0] += 0.01  # the base joint: every link swings about the z axis
    assert 0.0 < link_displacement(model, q2, q) < 0.01 * 1.2


def _error_map(h: float, kp: float, kd: float, gain: float = 1.0) -> np.ndarray:
    """One semi-implicit physics step of the tracking error under ``qdd = -gain (kp e + kd ed)``
    (``gain``: the true acceleration per unit of commanded, 1 for an exact model)."""
    return np.array(
        [[1.0 - gain * h * h * kp, h - gain * h * h * kd], [-gain * h * kp, 1.0 - gain * h * kd]]
    )


@pytest.mark.parametrize("substeps", [2, 4, 8])
def test_tracking_gains_place_both_poles(substeps):
    """The gains put both roots of the discrete error dynamics at TRACKING_POLE, and the roots
    stay in the unit circle for a model error up to the 1.73 its docstring claims."""
    h = (1.0 / 60.0) / substeps
    kp, kd = tracking_gains(h)
    roots = np.linalg.eigvals(_error_map(h, kp, kd))
    np.testing.assert_allclose(np.abs(roots), TRACKING_POLE, atol=1e-6)
    assert max(abs(np.linalg.eigvals(_error_map(h, kp, kd, 1.72)))) < 1.0
    assert max(abs(np.linalg.eigvals(_error_map(h, kp, kd, 1.74)))) > 1.0
    with pytest.raises(ValueError, match="pole"):
        tracking_gains(h, 1.0)


def test_arm_settles_within_the_settle_time():
    """After a full-speed stop the arm's joints fall below the contact monitor's speed well
    inside the robot's settle_time (the settle interval the shield checks)."""
    env = DrawLetterEnv(
        human_motion=None, robot={"control": "dynamic"}, terminate_on_collision=False
    )
    env.reset(seed=0)
    for _ in range(8):
        env.step(np.array([1.0, 1.0, 0.0]))
    _, v = env.plan_state()
    r = env.cfg.robot
    for u in fail_safe_stop(v, r.a_brake, env.dt):
        env.step(ExactInput.of(u, r.a_max))
    settle = r.tracking()[1]
    speeds, flagged = [], False
    for _ in range(int(settle / env.dt) + 3):
        _, _, _, _, info = env.step(np.zeros(3))
        speeds.append(env.tracking.speed)
        flagged |= info["tracking_bound_exceeded"]
    assert speeds[0] > MOVING_JOINT_SPEED  # it was still moving when the path came to rest
    after = [s for k, s in enumerate(speeds, 1) if k * env.dt > settle]
    assert after and max(after) <= MOVING_JOINT_SPEED and not flagged
    env.close()


def _still(pos: np.ndarray) -> Measurement:
    """A still human: every keypoint of the default model at ``pos``, at rest, stamped at 0."""
    names = (
        "shoulder", "elbow", "wrist", "other_shoulder", "other_elbow", "other_wrist",
        "pelvis", "neck", "head",
    )  # fmt: skip
    p = np.tile(np.asarray(pos, dtype=float), (len(names), 1))
    return Measurement(0.0, names, p, np.zeros_like(p), 1.0 / 60.0)


@pytest.mark.parametrize("robot_model", ["links", "ee"])
def test_bound_and_settle_interval_enter_the_verdict(robot_model):
    model = RobotModel.load("panda")
    cfg = ShieldConfig.load("default", robot_reach=robot_model)
    q = model.home.copy()
    x = model.kinematics.ee_pose(q)[0]
    u = np.array([3.0, 0.0, 0.0])

    def verdicts(**kw):
        ver = Verifier(cfg, 1 / 60, 10.0, robot=model, **kw)
        out = []
        for d in np.linspace(0.3, 2.5, 45):
            m = _still(x + np.array([0.0, d, 0.0]))
            v = ver.verify(x, np.zeros(3), u, m, 0.0, q=q)
            e = ver.explain(x, np.zeros(3), u, m, 0.0, q=q)
            assert v.verified == e.verified  # the compiled kernel agrees with the reference
            out.append(v.verified)
        return np.array(out)

    plain = verdicts()
    assert plain.any() and not plain.all()
    # a bound or a settle interval can only take verdicts away, and does at some distance
    for kw in ({"tracking_bound": 0.05}, {"settle_time": 0.5}):
        worse = verdicts(**kw)
        assert not np.any(worse & ~plain)
        assert np.any(plain & ~worse)


def test_shield_accepts_dynamic_control_and_reports_the_error():
    env = ShieldWrapper(DrawLetterEnv(human_motion=None, robot={"control": "dynamic"}))
    env.reset(seed=0)
    assert env.verifier.tracking_bound == DYNAMIC_TRACKING["panda"][0]
    assert env.verifier.settle_time == DYNAMIC_TRACKING["panda"][1]
    errors = []
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([1.0, -1.0, 1.0]))
        errors.append(info["shield"]["tracking_error"])
        assert info["shield"]["tracking_error"] == info["link_tracking_error"]
        assert not info["tracking_bound_exceeded"]
    assert max(errors) > 0.0  # the arm lags its path: it has dynamics
    env.close()


def test_kinematic_control_has_no_tracking_error():
    env = DrawLetterEnv(human_motion=None)
    env.reset(seed=0)
    for _ in range(10):
        _, _, _, _, info = env.step(np.ones(3))
        assert info["link_tracking_error"] == 0.0 and not info["tracking_bound_exceeded"]
    env.close()


def test_flag_and_warning_fire_when_the_bound_fails():
    # a bound far below what the arm can track: the guarantee is void, and the env says so
    env = ShieldWrapper(
        DrawLetterEnv(human_motion=None, robot={"control": "dynamic", "tracking_bound": 1e-6})
    )
    env.reset(seed=0)
    with pytest.warns(TrackingBoundExceeded, match="tracking_bound exceeded"):
        flags = [env.step(np.ones(3))[4] for _ in range(5)]
    assert any(i["tracking_bound_exceeded"] for i in flags)
    assert any(i["shield"]["tracking_bound_exceeded"] for i in flags)
    env.close()


def test_flag_fires_on_motion_after_the_settle_time():
    # settle time 0: any motion of the arm once its path rests breaks the promise
    env = DrawLetterEnv(human_motion=None, robot={"control": "dynamic", "settle_time": 0.0})
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.ones(3))
    r = env.cfg.robot
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        while np.any(env.plan_state()[1]):  # brake to rest, then hold
            v = env.plan_state()[1]
            u = -v / max(np.linalg.norm(v) / (r.a_brake * env.dt), 1.0) / env.dt
            env.step(ExactInput.of(u, r.a_max))
        flags = [env.step(np.zeros(3))[4]["tracking_bound_exceeded"] for _ in range(3)]
    assert any(flags)
    assert any(issubclass(w.category, TrackingBoundExceeded) for w in caught)
    env.close()


@pytest.mark.slow  # shielded episodes against a chaser, ~5 s per robot: `make test` only
@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_montecarlo_dynamic_control(robot):
    """A small version of ``benchmarks/shield_montecarlo.py --control dynamic``: chasing
    adversaries at the default shield's bounds; shielded 0 contacts while moving (and the
    robot moved, and the tracking bound held), unshielded contacts."""
    preset = ShieldConfig.load("default")
    adv = ChasingHuman(**model_bounds(preset))
    kw = {"motion": adv, "terminate_on_collision": False}
    kw["robot"] = {"name": robot, "control": "dynamic"}
    shielded = ShieldWrapper(DrawLetterEnv(**kw), config=preset)
    unshielded = DrawLetterEnv(**kw)
    a_max = shielded.unwrapped.cfg.robot.a_max
    hits = {"shielded": 0, "unshielded": 0}
    moved = exceeded = 0
    for i, strategy in enumerate(STRATEGIES[:4] * 2):
        adv.strategies = (strategy,)
        policy = TrackingController(a_max) if i < 4 else RandomPolicy(seed=i)
        for name, env in (("shielded", shielded), ("unshielded", unshielded)):
            obs, info = env.reset(seed=1000 + i)
            for _ in range(60):
                q = env.unwrapped.arm.q.copy()
                obs, _, _, _, info = env.step(policy(obs))
                if name == "shielded":
                    moved += bool(np.any(env.unwrapped.arm.q != q))
                    exceeded += info["tracking_bound_exceeded"]
            hits[name] += info["contacts_while_moving"]
    assert hits["shielded"] == 0
    assert hits["unshielded"] > 0
    assert moved > 0
    assert exceeded == 0
    shielded.close()
    unshielded.close()
