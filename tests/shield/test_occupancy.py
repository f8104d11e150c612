"""Occupancy sets: config, reachable balls, interval enclosure, body capsules, Prop. 1, the stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.errors import ConfigError
from safeshield_env.geometry import Sphere, point_segment_distance
from safeshield_env.human.sensor import Measurement, velocity_error_bound
from safeshield_env.robot.reach.stop import fail_safe_stop, plan_capsules, robot_capsule, rollout
from safeshield_env.shield.config import BODY_PARTS, ShieldConfig
from safeshield_env.shield.occupancy import (
    HumanOccupancy,
    enclosing_sphere,
    interval_ball,
    reachable_ball,
)

ARM_NAMES = ("shoulder", "elbow", "wrist")
BODY_NAMES = ARM_NAMES + ("other_shoulder", "other_elbow", "other_wrist", "pelvis", "neck", "head")

coord = st.floats(-2.0, 2.0, allow_nan=False)
vec = st.tuples(coord, coord, coord).map(np.array)
small_vec = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3).map(np.array)


def measurement(names=ARM_NAMES, seed=0, stamp=0.0, diff_dt=1 / 60) -> Measurement:
    rng = np.random.default_rng(seed)
    n = len(names)
    pos, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    return Measurement(stamp, tuple(names), pos, vel, diff_dt)


# ------------------------------------------------------------------------------ config


def test_paper_config_holds_table_one():
    cfg = ShieldConfig.load("paper")
    assert cfg.reachable.hand == 189.0 and cfg.reachable.elbow == 163.0
    assert cfg.expected.hand == 10.0 and cfg.expected.elbow == 5.0
    assert cfg.reachable.of("shoulder") == 163.0  # null = the elbow's
    assert cfg.inflation.forearm == 0.205 and cfg.inflation.upper_arm == 0.08
    assert cfg.model == "arm" and cfg.dv == "auto"
    assert [p.name for p in cfg.parts] == ["forearm", "upper_arm"]


def test_config_overrides_and_errors_name_the_field():
    cfg = ShieldConfig.load("paper", model="body", inflation={"torso": 0.3}, dv=0.5)
    assert cfg.model == "body" and cfg.inflation.torso == 0.3 and cfg.inflation.forearm == 0.205
    assert cfg.dv == 0.5 and len(cfg.parts) == len(BODY_PARTS)
    with pytest.raises(ConfigError, match="shield.reachable.hand"):
        ShieldConfig.load("paper", reachable={"hand": -1.0})
    with pytest.raises(ConfigError, match="shield.model"):
        ShieldConfig.load("paper", model="legs")
    with pytest.raises(ConfigError, match="shield.dv"):
        ShieldConfig.load("paper", dv="sometimes")
    with pytest.raises(ConfigError, match="dy_max"):
        ShieldConfig.from_dict({"dy_max": 0.1})
    with pytest.raises(ConfigError, match="unknown shield config"):
        ShieldConfig.load("no_such_config")


# ------------------------------------------------------------------------------ reachable sets


def test_reachable_ball_formula():
    b = reachable_ball(np.array([1.0, 0, 0]), np.array([0, 2.0, 0]), 0.01, 0.5, 10.0, 0.1)
    assert np.allclose(b.center, [1.0, 0.2, 0])
    assert math.isclose(float(b.radius), 0.01 + 0.05 + 0.05)


@settings(max_examples=300, deadline=None)
@given(
    vec,
    small_vec,
    st.floats(0.0, 0.1),
    st.floats(0.0, 3.0),
    st.floats(0.0, 200.0),
    st.floats(0.0, 0.5),
    st.floats(0.0, 0.2),
)
def test_interval_ball_encloses_every_intermediate_ball(y0, v0, dy, dv, a, ta, length):
    tb = ta + length
    enc = interval_ball(y0, v0, dy, dv, a, ta, tb)
    ts = np.linspace(ta, tb, 257)
    balls = reachable_ball(y0, v0, dy, dv, a, ts)
    inside = Sphere(np.broadcast_to(enc.center, balls.center.shape), enc.radius).contains(
        balls, tol=1e-9
    )
    assert np.all(inside)
    # It is the smallest sphere around the end balls: both end balls touch it (or one is it).
    r = float(enc.radius)
    assert (
        r
        <= max(float(balls.radius[0]), float(balls.radius[-1]))
        + np.linalg.norm(v0) * length
        + 1e-12
    )


def test_concave_radius_would_break_the_enclosure():
    """Why accelerations must be >= 0: with a concave radius the end balls' sphere is too small."""
    y0, v0 = np.zeros(3), np.zeros(3)
    enc = interval_ball(y0, v0, 0.0, 1.0, -2.0, 0.0, 1.0)  # r(t) = t - t^2: 0 at both ends
    mid = reachable_ball(y0, v0, 0.0, 1.0, -2.0, 0.5)
    assert float(enc.radius) == 0.0 and float(mid.radius) == 0.25
    assert not bool(enc.contains(mid))
    with pytest.raises(ConfigError):
        ShieldConfig.load("paper", expected={"hand": -2.0, "elbow": 5.0})


@settings(max_examples=200, deadline=None)
@given(vec, vec, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_enclosing_sphere_contains_both(c1, c2, r1, r2):
    s1, s2 = Sphere(c1, r1), Sphere(c2, r2)
    enc = enclosing_sphere(s1, s2)
    assert bool(enc.contains(s1, tol=1e-9)) and bool(enc.contains(s2, tol=1e-9))
    d = np.linalg.norm(c2 - c1)
    assert float(enc.radius) <= max(r1, r2, (d + r1 + r2) / 2) + 1e-12


# ------------------------------------------------------------------------------ body capsules


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 10_000),
    st.floats(0.0, 0.2),
    st.sampled_from(["arm", "body"]),
    st.sampled_from(["auto", 0.3]),
)
def test_part_capsules_contain_every_consistent_body_segment(seed, ta, model, dv):
    """Random true joints inside their reachable balls at random t in [ta, tb]: the segment
    between them, inflated, stays inside the part's capsule."""
    cfg = ShieldConfig.load("paper", model=model, dv=dv)
    occ = HumanOccupancy(cfg, "reachable")
    names = ARM_NAMES if model == "arm" else BODY_NAMES
    m = measurement(names, seed)
    tb = ta + 1 / 60
    caps = occ.capsules(m, ta, tb)
    assert caps.shape == (len(cfg.parts),)
    rng = np.random.default_rng(seed)
    ts = rng.uniform(ta, tb, 20)
    balls = occ.joint_balls(m, ts)  # (20, J)
    # Points anywhere in each joint's ball (at its surface half the time).
    u = rng.normal(size=balls.center.shape)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    shape = balls.radius.shape
    rad = balls.radius * np.where(rng.random(shape) < 0.5, 1.0, rng.random(shape))
    pts = balls.center + u * rad[..., None]
    lam = np.linspace(0, 1, 11)
    for p, part in enumerate(cfg.parts):
        i, j = occ.part_joints[p]
        seg = pts[:, i, None, :] + lam[:, None] * (pts[:, j, None, :] - pts[:, i, None, :])
        # Every point within the inflation of the segment: the farthest is segment + inflation.
        d = point_segment_distance(seg, caps.a[p], caps.b[p]) + occ.part_inflation[p]
        assert np.all(d <= caps.radius[p] + 1e-9), part.name


def test_missing_keypoint_for_body_model_is_a_clear_error():
    occ = HumanOccupancy(ShieldConfig.load("paper", model="body"))
    with pytest.raises(ConfigError, match="other_elbow"):
        occ.capsules(measurement(ARM_NAMES), 0.0, 0.1)
    # The arm model needs only the arm and ignores extra keypoints.
    arm = HumanOccupancy(ShieldConfig.load("paper"))
    assert arm.capsules(measurement(BODY_NAMES), 0.0, 0.1).shape == (2,)


def test_nan_keypoint_means_everything_and_unused_nan_is_ignored():
    cfg = ShieldConfig.load("paper")
    occ = HumanOccupancy(cfg)
    m = measurement(BODY_NAMES)
    m.pos[BODY_NAMES.index("head")] = np.nan  # not used by the arm model
    assert np.all(np.isfinite(occ.capsules(m, 0.0, 0.1).radius))
    m.vel[BODY_NAMES.index("elbow"), 1] = np.nan
    caps = occ.capsules(m, [0.0, 0.1], [0.1, 0.2])
    assert caps.shape == (2, 2) and np.all(np.isinf(caps.radius))
    bad_dt = measurement(ARM_NAMES, diff_dt=0.0)
    assert np.all(np.isinf(occ.capsules(bad_dt, 0.0, 0.1).radius))


def test_dv_auto_uses_the_sensor_bound_per_class():
    cfg = ShieldConfig.load("paper", model="body")
    occ = HumanOccupancy(cfg, "reachable")
    dv = occ.velocity_bound(1 / 30)
    for name, bound in zip(occ.joints, dv, strict=True):
        a = 189.0 if name.endswith("wrist") else 163.0
        assert math.isclose(bound, velocity_error_bound(cfg.dy, a, 1 / 30))
    exp = HumanOccupancy(cfg, "expected").velocity_bound(1 / 30)
    assert np.all(exp < dv)


def test_expected_joint_sets_inside_reachable_and_stale_sets_grow():
    cfg = ShieldConfig.load("paper")
    m = measurement(ARM_NAMES, seed=3)
    m.vel[:] = 0.0  # a still human: sets are nested in time
    reach, exp = HumanOccupancy(cfg, "reachable"), HumanOccupancy(cfg, "expected")
    r = reach.joint_interval_balls(m, 0.05, 0.07)
    e = exp.joint_interval_balls(m, 0.05, 0.07)
    assert np.all(r.contains(e, tol=1e-12))
    older = reach.joint_interval_balls(m, 0.15, 0.17)
    assert np.all(older.contains(r, tol=1e-12)) and np.all(older.radius > r.radius)


def test_occupancy_times_must_start_at_the_stamp():
    occ = HumanOccupancy(ShieldConfig.load("paper"))
    with pytest.raises(ValueError, match="stamp"):
        occ.capsules(measurement(), -0.1, 0.1)
    with pytest.raises(ValueError, match="stamp"):
        occ.capsules(measurement(), 0.2, 0.1)


# ------------------------------------------------------------------------------ robot


@settings(max_examples=300, deadline=None)
@given(vec, small_vec, st.tuples(*[st.floats(-30.0, 30.0)] * 3).map(np.array),
       st.floats(1e-3, 0.5), st.floats(0.0, 0.3))  # fmt: skip
def test_prop1_capsule_bounds_the_swept_sphere(s0, v0, a, t, r):
    cap = robot_capsule(s0, v0, a, t, r)
    taus = np.linspace(0.0, t, 513)
    centres = s0 + v0 * taus[:, None] + 0.5 * a * taus[:, None] ** 2
    d = point_segment_distance(centres, cap.a, cap.b)
    # The whole sphere around every centre is inside: distance + r <= capsule radius.
    assert np.all(d + r <= cap.radius + 1e-9)
    # The bound is tight: the midpoint deviates from the chord point by exactly |a| t^2 / 8.
    chord_mid = 0.5 * (cap.a + cap.b)
    assert math.isclose(
        float(np.linalg.norm(centres[256] - chord_mid)), np.linalg.norm(a) * t * t / 8, abs_tol=1e-9
    )


@settings(max_examples=300, deadline=None)
@given(
    st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.array)
    | st.sampled_from([np.array([1e-12, 0, 0]), np.array([0, -1e-200, 0])]),
    st.floats(0.5, 30.0),
    st.sampled_from([1 / 60, 1 / 120, 0.05]),
)
def test_fail_safe_stop_reaches_exact_rest_within_the_brake_limit(v, a_brake, dt):
    inputs = fail_safe_stop(v, a_brake, dt)
    if not np.any(v):
        assert inputs.shape == (0, 3)
        return
    top = np.max(np.abs(v))
    speed = top * np.linalg.norm(v / top)  # a tiny v must not underflow to "at rest"
    mags = np.linalg.norm(inputs, axis=1)
    assert np.all(mags <= a_brake * (1 + 1e-12))
    assert np.allclose(mags[:-1], a_brake)
    # Along -v only, and minimal: one step fewer would not have stopped.
    assert np.allclose(np.cross(inputs, v), 0.0, atol=1e-9)
    assert np.all(inputs @ v <= 0)
    assert (len(inputs) - 1) * a_brake * dt < speed
    xs, vs = rollout(np.zeros(3), v, inputs, dt)
    assert np.linalg.norm(vs[-1]) <= 1e-11 * max(1.0, speed)
    assert np.all(vs @ v >= -1e-12)  # never reverses
    # Every step's capsule is a Prop.-1 capsule of the executed step.
    caps = plan_capsules(np.zeros(3), v, inputs, dt, 0.1)
    assert np.allclose(caps.a[1:], caps.b[:-1]) and np.allclose(caps.b[-1], xs[-1])


def test_fail_safe_stop_rejects_bad_arguments():
    assert fail_safe_stop(np.zeros(3), 10.0, 0.1).shape == (0, 3)
    with pytest.raises(ValueError):
        fail_safe_stop(np.array([np.nan, 0, 0]), 10.0, 0.1)
    with pytest.raises(ValueError):
        fail_safe_stop(np.ones(3), 0.0, 0.1)
    with pytest.raises(ValueError, match="steps"):
        fail_safe_stop(np.array([1e4, 0, 0]), 1.0, 0.01, max_steps=100)


def test_reachable_balls_hold_the_truth_for_the_real_sensor():
    """End to end with the sensor model (noise ball dy, backward-difference velocity, dropout,
    latency) on a smooth motion whose accelerations stay below the bounds: every true keypoint
    stays inside its reachable balls, so ``dv: auto`` is a sound velocity bound."""
    from safeshield_env.human.motion import HumanMotion
    from safeshield_env.human.sensor import Sensor, SensorConfig

    t = np.linspace(0.0, 6.0, 6001)
    rng = np.random.default_rng(4)
    keypoints = {}
    for name in ARM_NAMES:
        amp, omega, phase = rng.uniform(0.05, 0.12, 3), rng.uniform(10.0, 20.0, 3), rng.random(3)
        # |a| <= |amp omega^2| < 0.12 * 400 * sqrt(3) ~ 83 m/s^2, under the elbow's 163.
        keypoints[name] = rng.normal(size=3) + amp * np.sin(omega * t[:, None] + 6.3 * phase)
    motion = HumanMotion(t, keypoints)
    dy = 0.005
    sensor = Sensor(motion, SensorConfig(60.0, dy, latency=0.02, dropout=0.3), rng)
    occ = HumanOccupancy(ShieldConfig.load("paper", dy=dy), "reachable")
    taus = np.linspace(0.0, 0.1, 41)
    checked = 0
    for now in np.arange(0.1, 5.5, 1 / 60):
        m = sensor.advance(float(now))
        balls = occ.joint_balls(m, taus)  # (41, J)
        truth = np.stack([motion.positions(m.stamp + tau, occ.joints) for tau in taus])
        gap = np.linalg.norm(truth - balls.center, axis=-1) - balls.radius
        assert np.all(gap <= 1e-9), float(gap.max())
        checked += 1
    assert checked > 300
