"""The velocity and combined human models: sound under their bounds, tight where they should be,
combinable per body part, and configured with errors that name the field."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.errors import ConfigError
from safeshield_env.geometry import point_segment_distance
from safeshield_env.human.sensor import Measurement
from safeshield_env.shield.config import HUMAN_MODELS, ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy, combined_distance, velocity_ball

ARM_NAMES = ("shoulder", "elbow", "wrist")
SPEEDS = {"hand": 2.0, "elbow": 1.5, "shoulder": 1.0}


def config(models, **kw) -> ShieldConfig:
    return ShieldConfig.load(
        "paper",
        human_models=models,
        max_speed=SPEEDS,
        reachable={"hand": 50.0, "elbow": 40.0},
        **kw,
    )


def trajectory(rng, y0, v0, dy, dv, a_max, v_max, t_end, n=400, bang=False):
    """A true keypoint path consistent with the measurement (within dy, dv) and both bounds:
    piecewise-constant accelerations |a| <= a_max, scaled down where the step would end above
    v_max (the speed along a step is convex in time, so it stays below v_max within the step
    too). ``bang``: start at the edge of
    the position error, at the largest consistent speed, and accelerate fully, all along one
    direction: the farthest any such path goes."""
    h = t_end / n
    e = rng.normal(size=3)
    e /= np.linalg.norm(e)
    if bang:
        y = y0 + dy * e
        v = e * min(np.linalg.norm(v0) + dv, v_max)
    else:
        y = y0 + dy * e * rng.random()
        f = rng.normal(size=3)
        v = v0 + dv * f / np.linalg.norm(f) * rng.random()
        if np.linalg.norm(v) > v_max:
            v *= v_max / np.linalg.norm(v)
    ts, ys = [0.0], [y.copy()]
    for k in range(n):
        if bang:
            a = e * a_max
        else:
            a = rng.normal(size=3)
            a *= a_max * rng.random() / np.linalg.norm(a)
        if np.linalg.norm(v + a * h) > v_max:
            # largest c in [0, 1] with |v + c a h| <= v_max (|v| <= v_max already)
            qa, qb, qc = (a @ a) * h * h, 2 * (v @ a) * h, v @ v - v_max * v_max
            a = a * min(max((-qb + np.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa), 0.0), 1.0)
        y = y + v * h + 0.5 * a * h * h
        v = v + a * h
        ts.append((k + 1) * h)
        ys.append(y.copy())
    return np.array(ts), np.array(ys)


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 10_000),
    st.sampled_from(["velocity", "combined"]),
    st.floats(0.0, 0.01),
    st.floats(0.0, 0.2),
    st.booleans(),
)
@pytest.mark.slow  # seconds: left out of `make test-fast`
def test_centred_models_contain_every_consistent_path(seed, model, dy, ta, bang):
    rng = np.random.default_rng(seed)
    cfg = config([model], dy=dy, dv=0.4)
    occ = HumanOccupancy(cfg)
    pos = rng.normal(size=(3, 3))
    vel = rng.normal(size=(3, 3)) * rng.uniform(0.0, 1.0)
    m = Measurement(0.0, ARM_NAMES, pos, vel, 1 / 60)
    tb = ta + 1 / 60
    balls = occ.joint_interval_balls(m, ta, tb, model)
    for j, row in enumerate(occ.rows(m.names)):  # occ.joints order
        v_max, a_max = occ.speed[j], occ.accel[j]
        ts, ys = trajectory(rng, pos[row], vel[row], dy, 0.4, a_max, v_max, tb, bang=bang)
        inside = ts >= ta
        d = np.linalg.norm(ys[inside] - balls.center[j], axis=-1)
        assert np.all(d <= balls.radius[j] + 1e-9)


def test_combined_is_tight_and_inside_the_velocity_model():
    """The bang-bang path reaches the combined set's edge (so the containment test can fail),
    and the combined set never exceeds the velocity model's."""
    rng = np.random.default_rng(1)
    y0, v0 = np.zeros(3), np.array([0.3, 0.0, 0.0])
    ts, ys = trajectory(rng, y0, v0, 0.0, 0.2, 50.0, 2.0, 0.1, n=4000, bang=True)
    reach = np.linalg.norm(ys[-1] - y0)
    bound = combined_distance(0.5, 50.0, 2.0, 0.1)
    assert reach <= bound + 1e-9 and reach > bound - 2e-3
    t = np.linspace(0.0, 0.3, 50)
    assert np.all(combined_distance(0.5, 50.0, 2.0, t) <= 2.0 * t + 1e-12)
    # below v_max the ramp, above it the straight line at v_max
    assert combined_distance(0.5, 50.0, 2.0, 0.01) == pytest.approx(0.5 * 0.01 + 25.0 * 1e-4)
    t_star = (2.0 - 0.5) / 50.0
    d_star = 0.5 * t_star + 25.0 * t_star**2
    assert combined_distance(0.5, 50.0, 2.0, 0.1) == pytest.approx(d_star + 2.0 * (0.1 - t_star))
    # a start above v_max counts as v_max
    assert combined_distance(5.0, 50.0, 2.0, 0.1) == pytest.approx(0.2)
    ball = velocity_ball(y0, 0.01, 2.0, 0.1)
    assert float(ball.radius) == pytest.approx(0.21) and np.allclose(ball.center, y0)


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(HUMAN_MODELS))
def test_part_capsules_contain_consistent_segments_for_every_model(seed, model):
    rng = np.random.default_rng(seed)
    cfg = config([model], model="body")
    occ = HumanOccupancy(cfg)
    names = occ.joints
    pos = rng.normal(size=(len(names), 3))
    vel = 0.5 * rng.normal(size=(len(names), 3))
    m = Measurement(0.0, names, pos, vel, 1 / 60)
    ta, tb = 0.05, 0.05 + 1 / 60
    caps = occ.capsules(m, ta, tb, model)
    balls = occ.joint_interval_balls(m, ta, tb, model)
    u = rng.normal(size=(20,) + balls.center.shape)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    pts = balls.center + u * (balls.radius[..., None] * rng.random((20, len(names), 1)))
    lam = np.linspace(0, 1, 11)[:, None]
    for p in range(len(cfg.parts)):
        i, j = occ.part_joints[p]
        for k in range(20):
            seg = pts[k, i] + lam * (pts[k, j] - pts[k, i])
            d = point_segment_distance(seg, caps.a[p], caps.b[p]) + occ.part_inflation[p]
            assert np.all(d <= caps.radius[p] + 1e-9)


def test_velocity_model_needs_no_velocity_estimate():
    occ = HumanOccupancy(config(["velocity"]))
    m = Measurement(0.0, ARM_NAMES, np.zeros((3, 3)), np.full((3, 3), np.nan), 0.0)
    assert np.all(np.isfinite(occ.capsules(m, 0.0, 0.1, "velocity").radius))
    occ = HumanOccupancy(config(["acceleration", "velocity"]))
    assert np.all(np.isinf(occ.capsules(m, 0.0, 0.1, "acceleration").radius))


def test_models_per_part_and_config_errors():
    cfg = config({"forearm": ["velocity", "acceleration"], "upper_arm": ["combined"]})
    occ = HumanOccupancy(cfg)
    assert occ.part_models.tolist() == [[True, True, False], [False, False, True]]
    assert cfg.used_models() == HUMAN_MODELS
    m = Measurement(0.0, ARM_NAMES, np.zeros((3, 3)), np.zeros((3, 3)), 1 / 60)
    assert set(occ.model_capsules(m, 0.0, 0.1)) == set(HUMAN_MODELS)
    assert cfg.bounds()["hand"] == {"a_max": 50.0, "v_max": 2.0}
    assert ShieldConfig.load("paper").bounds()["hand"] == {"a_max": 189.0}
    with pytest.raises(ConfigError, match="max_speed"):
        ShieldConfig.load("paper", human_models=["velocity"])
    with pytest.raises(ConfigError, match="human_models.*unknown models"):
        ShieldConfig.load("paper", human_models=["teleport"])
    with pytest.raises(ConfigError, match="human_models.*upper_arm"):
        ShieldConfig.load("paper", human_models={"forearm": ["acceleration"]})
    with pytest.raises(ConfigError, match="human_models.*torso"):
        ShieldConfig.load(
            "paper", human_models={"forearm": ["acceleration"], "torso": ["velocity"]}
        )
    with pytest.raises(ConfigError, match="robot_reach"):
        ShieldConfig.load("paper", robot_reach="wrist")
    with pytest.raises(ValueError, match="expected occupancy"):
        HumanOccupancy(cfg, "expected").capsules(m, 0.0, 0.1, "velocity")
