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
from safeshield_env.sim.robot import MOVING_JOINT_SPEED, reference_ramp, stop_profile
from safeshield_env.testing import model_bounds
from safeshield_env.testing.adversary import STRATEGIES, ChasingHuman


def test_tracking_figures_resolve_per_control_mode():
    assert RobotConfig().tracking() == (0.0, 0.0)
    assert RobotConfig(name="iiwa", control="dynamic").tracking() == tuple(
        DYNAMIC_TRACKING["iiwa"][:2]
    )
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


def _ramp_run(substeps: int, velocities: np.ndarray) -> tuple[np.ndarray, ...]:
    """The torque loop's reference (``reference_ramp``) and the verified path at every physics
    step for a path of one velocity per control step (rows of ``velocities``, from rest):
    ``(path, ref, vel, acc)`` at each physics step's start."""
    h = (1.0 / 60.0) / substeps
    r = reference_ramp(substeps, h)
    q, v_prev, dv_prev = np.zeros(velocities.shape[1]), np.zeros(velocities.shape[1]), 0.0
    out = ([], [], [], [])
    for v in velocities:
        dv = v - v_prev
        for s in range(substeps):
            p = q + v * h * s
            out[0].append(p)
            out[1].append(p + r.offset_now[s] * dv + r.offset_prev[s] * dv_prev)
            out[2].append(v + r.vel_now[s] * dv + r.vel_prev[s] * dv_prev)
            out[3].append(r.acc_now[s] * dv + r.acc_prev[s] * dv_prev)
        q, v_prev, dv_prev = q + v * h * substeps, v, dv
    return tuple(np.array(x) for x in out)


@pytest.mark.parametrize("substeps", [1, 2, 4, 8])
def test_reference_is_velocity_continuous_and_rejoins_the_path(substeps):
    """The smoothed reference integrates consistently (semi-implicitly, as the arm does), is
    the path at rest and two control steps after a velocity change, gives a constant-
    acceleration path exactly its acceleration, and needs at most (3n - 1) / (2n) of the
    path's average acceleration for one velocity change (n times it, unsmoothed)."""
    h = (1.0 / 60.0) / substeps
    rng = np.random.default_rng(0)
    v = np.vstack([rng.normal(size=(6, 3)), np.repeat(rng.normal(size=(1, 3)), 3, axis=0)])
    v = np.vstack([v, np.zeros((3, 3))])  # then rest
    path, ref, vel, acc = _ramp_run(substeps, v)
    np.testing.assert_allclose(vel[1:], vel[:-1] + h * acc[:-1], atol=1e-12)
    np.testing.assert_allclose(ref[1:], ref[:-1] + h * vel[1:], atol=1e-12)
    n = substeps
    # two control steps after the last change of velocity (and at rest) it is the path
    for k in (8, 11):
        np.testing.assert_allclose(ref[k * n : (k + 1) * n], path[k * n : (k + 1) * n], atol=1e-12)
    assert np.all(acc[-n:] == 0.0) and np.all(vel[-n:] == 0.0)
    # a path of constant acceleration a: the reference accelerates at a (after the first step)
    a = np.array([0.3, -0.2, 0.1])
    _, _, _, acc_c = _ramp_run(substeps, a * (1.0 / 60.0) * np.arange(1, 7)[:, None])
    np.testing.assert_allclose(acc_c[n:], np.tile(a, (5 * n, 1)), rtol=1e-9)
    # one velocity change: peak acceleration (3n - 1) / (2n) times the average's
    _, _, _, acc_1 = _ramp_run(substeps, np.array([[1.0], [1.0], [1.0]]))
    assert np.max(np.abs(acc_1)) * (1.0 / 60.0) == pytest.approx((3 * n - 1) / (2 * n))


@pytest.mark.parametrize("action", [(1.0, 1.0, 0.0), (1.0, -1.0, 1.0), (-1.0, 1.0, 1.0)])
def test_full_acceleration_stays_within_the_effort_limits(action):
    """Full acceleration, then full reversal from reset seed 0: the Panda's torque law never
    asks more than the URDF's effort limits (with the velocity change of each control step
    made at once, 13-23 of these 96 physics steps saturated), and the arm stays within 2 mm
    of its verified path."""
    env = DrawLetterEnv(
        human_motion=None,
        robot={"control": "dynamic", "tracking_bound": 1e3, "settle_time": 1e3},
        terminate_on_collision=False,
    )
    env.reset(seed=0)
    before, worst = env.arm.saturations, 0.0
    for a in (np.array(action),) * 12 + (-np.array(action),) * 12:
        env.step(a)
        worst = max(worst, env.tracking.step_error)
    assert env.arm.saturations == before
    assert 0.0 < worst < 0.002
    env.close()


def test_saturated_torque_keeps_the_acceleration_direction():
    """Where the law's torque exceeds a limit, its acceleration part is scaled as a whole into
    the limits (not clipped per joint)."""
    env = DrawLetterEnv(human_motion=None, robot={"control": "dynamic"})
    env.reset(seed=0)
    arm = env.arm
    q, qd = arm._current()
    rng = np.random.default_rng(3)
    qdd = list(rng.normal(size=arm._n) * 500.0) + arm._fingers  # far beyond the limits
    zero = [0.0] * len(q)
    tau = np.array(arm.physics.inverse_dynamics(arm.physics_body, q, qd, qdd)[: arm._n])
    tau0 = np.array(arm.physics.inverse_dynamics(arm.physics_body, q, qd, zero)[: arm._n])
    tau, tau0 = tau + arm.damping * qd[: arm._n], tau0 + arm.damping * qd[: arm._n]
    assert np.max(np.abs(tau) / arm.max_torque) > 1.0
    scaled = np.array(arm._scaled(tau.tolist(), q, qd))
    ratio = np.abs(scaled) / arm.max_torque
    assert np.max(ratio) == pytest.approx(1.0)  # as much of the acceleration as the limits allow
    alpha = (scaled - tau0) / (tau - tau0)
    np.testing.assert_allclose(alpha, alpha[0], rtol=1e-9)  # one factor for every joint
    assert 0.0 < alpha[0] < 1.0
    env.close()


def _full_speed_stop(robot: str = "panda") -> tuple[DrawLetterEnv, float]:
    """A dynamic env after full acceleration and the fail-safe stop to rest; and the arm's
    largest joint speed over the stop's last control step (it moves while its path does)."""
    env = DrawLetterEnv(
        human_motion=None, robot={"name": robot, "control": "dynamic"}, terminate_on_collision=False
    )
    env.reset(seed=0)
    for _ in range(8):
        env.step(np.array([1.0, 1.0, 0.0]))
    _, v = env.plan_state()
    r = env.cfg.robot
    speeds = []
    check = env.tracking.check

    def spy(*args):
        ok = check(*args)
        speeds.append(env.tracking.speed)
        return ok

    env.tracking.check = spy
    for u in fail_safe_stop(v, r.a_brake, env.dt):
        speeds.clear()
        env.step(ExactInput.of(u, r.a_max))
    env.tracking.check = check
    return env, max(speeds)


def test_arm_settles_within_the_settle_time():
    """After a full-speed stop the arm's joints fall below the contact monitor's speed well
    inside the robot's settle_time (the settle interval the shield checks)."""
    env, speed = _full_speed_stop()
    assert speed > MOVING_JOINT_SPEED  # it was moving over the path's last moving step
    settle = env.cfg.robot.tracking()[1]
    speeds, flagged = [], False
    for _ in range(int(settle / env.dt) + 3):
        _, _, _, _, info = env.step(np.zeros(3))
        speeds.append(env.tracking.speed)
        flagged |= info["tracking_bound_exceeded"]
    after = [s for k, s in enumerate(speeds, 1) if k * env.dt > settle]
    assert after and max(after) <= MOVING_JOINT_SPEED and not flagged
    env.close()


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_arm_is_still_when_its_path_comes_to_rest(robot):
    """The last step of a stop brings the arm from its measured state to the path's end at rest
    (``SimRobot._stop_at_end``), and the first resting step stops whatever is left
    (``SimRobot._stop``): after a full-speed stop the arm moves faster than the contact
    monitor's speed on at most the first physics step of the resting path (the settle time;
    along the ramp, Panda and iiwa moved for up to 2 control steps after every stop, then
    stopping on the path from the ramp's reference, 2-6 physics steps)."""
    env, speed = _full_speed_stop(robot)
    assert speed > MOVING_JOINT_SPEED
    h = env.dt / env.cfg.robot.substeps
    rest_motion = []
    for _ in range(3):
        env.step(np.zeros(3))
        rest_motion.append(env.tracking.step_rest_motion)
        assert env.tracking.speed <= MOVING_JOINT_SPEED
    assert rest_motion[0] <= h + 1e-12 and rest_motion[1:] == [0.0, 0.0]
    env.close()


def test_reference_stops_on_the_resting_path():
    """Where the path comes to rest the reference stops on it after m physics steps (2 to
    substeps, not along the ramp's two control steps), integrating as the arm does."""
    h = (1.0 / 60.0) / 4
    rng = np.random.default_rng(1)
    r0, w0 = rng.normal(size=7), rng.normal(size=7)
    rest = r0 + 0.001 * rng.normal(size=7)
    for m in (2, 3, 4):
        ref, vel, acc = stop_profile(r0, w0, rest, h, m, 4)
        np.testing.assert_allclose(vel[1:], vel[:-1] + h * acc[:-1], atol=1e-9)
        np.testing.assert_allclose(ref[1:], ref[:-1] + h * vel[1:], atol=1e-12)
        # on the rest point from step m - 1 (semi-implicit: the last velocity brings it there)
        np.testing.assert_allclose(ref[m - 1], rest, atol=1e-12)
        assert np.all(ref[m:] == rest) and np.all(vel[m:] == 0.0) and np.all(acc[m:] == 0.0)
        np.testing.assert_allclose(vel[m - 1] + h * acc[m - 1], 0.0, atol=1e-9)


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
    # settle time 0: any motion of the arm once its path rests breaks the promise (the arm
    # stops with its path now, so it is pushed once at rest: its joints given a velocity)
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
        flags = [env.step(np.zeros(3))[4]["tracking_bound_exceeded"] for _ in range(2)]
        assert not any(flags)  # still when its path rests
        arm = env.arm
        q, _ = arm.joint_state()
        arm.physics.reset_joints(arm.physics_body, arm.joints, q.tolist(), [0.05] * len(q))
        arm._state = None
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
