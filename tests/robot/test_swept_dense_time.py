"""Swept-volume enclosures of the link capsules: sound against a dense-time brute force."""

from __future__ import annotations

import dataclasses
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.geometry import point_segment_distance
from safeshield_env.robot import RobotModel
from safeshield_env.robot.model import ROBOT_SPECS

ROBOT_NAMES = sorted(ROBOT_SPECS)
#: Samples along the joint path and along each capsule axis.
TIMES = np.linspace(0.0, 1.0, 201)
ALONG = np.linspace(0.0, 1.0, 5)


def axis_points(model: RobotModel, q: np.ndarray) -> np.ndarray:
    """Points (m, len(ALONG), 3) along every link capsule's axis at joints ``q``."""
    frames = model.kinematics.frames(q)
    c = model.capsule_arrays
    local = c.a[:, None, :] * (1 - ALONG)[None, :, None] + c.b[:, None, :] * ALONG[None, :, None]
    rot, org = frames[c.frame, :, :3], frames[c.frame, :, 3]
    return np.einsum("mij,mkj->mki", rot, local) + org[:, None, :]


def worst_excess(model: RobotModel, q_a: np.ndarray, q_b: np.ndarray, enclosure) -> float:
    """Largest ``dist(p, enclosure axis) + r - enclosure radius`` over the dense samples of the
    link capsules along the straight joint path (<= 0: enclosed)."""
    r = model.capsule_arrays.radius
    worst = -np.inf
    for t in TIMES:
        p = axis_points(model, q_a + t * (q_b - q_a))
        d = point_segment_distance(p, enclosure.a[:, None, :], enclosure.b[:, None, :])
        worst = max(worst, float(np.max(d + r[:, None] - enclosure.radius[:, None])))
    return worst


def random_pair(model: RobotModel, rng: np.random.Generator, step: np.ndarray):
    q_a = rng.uniform(model.chain.lower, model.chain.upper)
    q_b = np.clip(q_a + rng.uniform(-1, 1, model.dof) * step, model.chain.lower, model.chain.upper)
    return q_a, q_b


@pytest.mark.parametrize("name", ROBOT_NAMES)
@pytest.mark.parametrize("scale", ["control_step", "0.3 rad", "2 rad"])
def test_dense_time_never_leaves_the_enclosure(name, scale):
    """FK at 201 times along the straight joint path of random steps (a full control step at
    the speed limit, and far larger): every sampled capsule axis point, inflated by the link
    radius, lies inside its enclosure."""
    model = RobotModel.load(name)
    step = {"control_step": model.controller.limits[2], "0.3 rad": 0.3, "2 rad": 2.0}[scale]
    rng = np.random.default_rng(zlib.crc32(f"{name} {scale}".encode()))
    for _ in range(12):
        q_a, q_b = random_pair(model, rng, np.broadcast_to(step, (model.dof,)))
        assert worst_excess(model, q_a, q_b, model.swept(q_a, q_b)) <= 1e-12


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_without_the_bulge_bound_the_check_fails(name):
    """The same check with the enclosure's bulge term dropped (radius = link radius + half the
    end points' travel) finds points outside for steps of up to 3 rad: the check can fail."""
    model = RobotModel.load(name)
    rng = np.random.default_rng(5)
    found = False
    for _ in range(8):
        q_a, q_b = random_pair(model, rng, np.full(model.dof, 3.0))
        enc = model.swept(q_a, q_b)
        ends = [model.capsules_at(q) for q in (q_a, q_b)]
        travel = np.maximum(np.linalg.norm(ends[1].a - ends[0].a, axis=1),
                            np.linalg.norm(ends[1].b - ends[0].b, axis=1))  # fmt: skip
        naive = type(enc)(enc.a, enc.b, model.capsule_arrays.radius + 0.5 * travel)
        found |= worst_excess(model, q_a, q_b, naive) > 1e-3
    assert found


@pytest.mark.parametrize("name", ROBOT_NAMES)
@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    step=st.floats(1e-6, 1.5),
    frac=st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7),
)
def test_swept_enclosure_property(name, seed, step, frac):
    model = RobotModel.load(name)
    rng = np.random.default_rng(seed)
    q_a, q_b = random_pair(model, rng, step * np.asarray(frac))
    assert worst_excess(model, q_a, q_b, model.swept(q_a, q_b)) <= 1e-12


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_no_motion_gives_the_link_capsules(name):
    model = RobotModel.load(name)
    q = model.home
    caps = model.capsules_at(q)
    poses = model.kinematics.link_poses(q)
    for j, cap in enumerate(model.capsules):
        pose = poses[cap.links[0]] @ np.linalg.inv(model.chain.attached[cap.links[0]][1])
        np.testing.assert_allclose(caps.a[j], pose[:3, :3] @ cap.a + pose[:3, 3], atol=1e-15)
        np.testing.assert_allclose(caps.b[j], pose[:3, :3] @ cap.b + pose[:3, 3], atol=1e-15)
    np.testing.assert_array_equal(caps.radius, model.capsule_arrays.radius)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_motion_bounds_hold_at_random_configurations(name):
    """rho (distance from each joint's axis) and L (from its origin) bound every capsule end."""
    model = RobotModel.load(name)
    c = model.capsule_arrays
    rng = np.random.default_rng(6)
    for _ in range(200):
        q = rng.uniform(model.chain.lower, model.chain.upper)
        frames = model.kinematics.frames(q)
        for j in range(len(c.frame)):
            f = frames[c.frame[j]]
            for end in (c.a[j], c.b[j]):
                p = f[:, :3] @ end + f[:, 3]
                for i in range(c.frame[j]):
                    o = frames[i + 1, :, 3]
                    z = frames[i + 1, :, :3] @ model.chain_arrays.ja[i]
                    w = p - o
                    assert np.linalg.norm(w - (w @ z) * z) <= c.rho[j, i] + 1e-12
                    assert np.linalg.norm(w) <= c.lever[j, i] + 1e-12


def test_realistic_step_enclosure_is_tight():
    """For a control step at 1 m/s the bulge bound is sub-millimetre: the enclosure is the
    link capsule stretched over its two end positions plus < 1 mm."""
    model = RobotModel.load("panda")
    ctl = model.controller
    q_a = ctl.solve(np.array([0.5, 0.0, 0.4]))
    q_b = ctl.step(q_a, np.array([0.5, 1.0 / 60.0, 0.4]))
    enc = model.swept(q_a, q_b)
    ends = [model.capsules_at(q) for q in (q_a, q_b)]
    travel = np.maximum(np.linalg.norm(ends[1].a - ends[0].a, axis=1),
                        np.linalg.norm(ends[1].b - ends[0].b, axis=1))  # fmt: skip
    extra = enc.radius - model.capsule_arrays.radius
    assert np.all(extra <= 0.5 * travel + 1e-3)
    assert travel.max() > 0.015  # the EE links did move about 17 mm


@pytest.mark.parametrize(
    "name, iterations, outside",
    [("panda", None, False), ("iiwa", None, False), ("panda", 2, False), ("panda", None, True)],
)
@pytest.mark.slow  # seconds: left out of `make test-fast`
def test_predict_plan_is_rollout_then_swept(name, iterations, outside):
    """The fused plan kernel gives bit for bit what the controller's rollout and the swept
    enclosure of each interval give separately (also where it cannot reuse the controller's
    frames: two iterations, or a start outside the joint limits)."""
    model = RobotModel.load(name)
    if iterations is not None:
        cfg = dataclasses.replace(model.spec.controller, iterations=iterations)
        model = RobotModel.load(name, cfg)
    ctl = model.controller
    q0 = ctl.solve(np.array([0.5, 0.0, 0.4]))
    if outside:
        q0[3] = model.chain.upper[3] + 0.01
    t = np.arange(1, 7) / 60.0
    xs = model.kinematics.ee_pose(q0)[0] + np.outer(t - 5.0 * t**2, [0.0, 1.0, 0.3])
    qs, enc = model.predict_plan(q0, xs)
    np.testing.assert_array_equal(qs, ctl.rollout(q0, xs))
    starts = np.vstack([q0, qs[:-1]])
    for k in range(len(xs)):
        ref = model.swept(starts[k], qs[k])
        for got, want in ((enc.a[k], ref.a), (enc.b[k], ref.b), (enc.radius[k], ref.radius)):
            np.testing.assert_array_equal(got, want)
