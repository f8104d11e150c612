"""Compiled via-point geometry (C2) against the numpy geometry and its defining properties."""

from __future__ import annotations

import numpy as np
import pytest

from policies.geometry_kernels import point_capsule_distances, push_out, push_out_of_arm, ray_exit
from safeshield_env.geometry import Capsule


def _capsules(rng: np.random.Generator, shape: tuple[int, ...]) -> Capsule:
    a = rng.normal(0.0, 0.3, shape + (3,))
    b = a + rng.normal(0.0, 0.2, shape + (3,))
    flat = b.reshape(-1, 3)
    flat[::5] = a.reshape(-1, 3)[::5]  # some balls
    return Capsule(a, b, rng.uniform(0.0, 0.15, shape))


def _arm(rng: np.random.Generator, straight: bool = False) -> Capsule:
    shoulder = rng.normal(0.0, 0.1, 3)
    elbow = shoulder + rng.normal(0.0, 0.2, 3)
    wrist = elbow + (elbow - shoulder) if straight else elbow + rng.normal(0.0, 0.2, 3)
    radius = rng.uniform(0.05, 0.3, 2)
    return Capsule(np.stack([elbow, shoulder]), np.stack([wrist, elbow]), radius)


def test_point_capsule_distances_match_numpy():
    rng = np.random.default_rng(0)
    caps = _capsules(rng, (40, 3))
    pts = caps.a[:, 0] + rng.normal(0.0, 0.15, (40, 3))
    ref = caps.distance_to_points(pts[:, None, :])
    got = point_capsule_distances(pts, caps.a, caps.b, caps.radius)
    assert got.shape == (40, 3)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
    assert np.any(got < 0) and np.any(got > 0)
    # one shared set of capsules, broadcast without copying; an unknown human overlaps all
    shared = Capsule(caps.a[0], caps.b[0], np.array([0.1, np.inf, 0.0]))
    got = point_capsule_distances(
        pts,
        np.broadcast_to(shared.a, (40, 3, 3)),
        np.broadcast_to(shared.b, (40, 3, 3)),
        np.broadcast_to(shared.radius, (40, 3)),
    )
    np.testing.assert_allclose(got, shared.distance_to_points(pts[:, None, :]), atol=1e-14)
    assert np.all(got[:, 1] == -np.inf)


def _arm_normal(caps: Capsule, x_now: np.ndarray) -> np.ndarray:
    """Unit normal of a bent arm's plane on the side of ``x_now`` (the C2 move's direction)."""
    elbow, shoulder, wrist = caps.a[0], caps.a[1], caps.b[0]
    n = np.cross(elbow - shoulder, wrist - elbow)
    n /= np.linalg.norm(n)
    return n if float((x_now - elbow) @ n) >= 0.0 else -n


@pytest.mark.parametrize("straight", [False, True])
def test_push_out_of_arm_moves_along_the_arm_normal_until_clear(straight):
    rng = np.random.default_rng(3 + straight)
    moved = 0
    reach = 0.19 + 0.02
    for _ in range(200):
        caps = _arm(rng, straight)
        p = caps.a[0] + rng.normal(0.0, 0.2, 3)
        x_now = p + rng.normal(0.0, 0.3, 3)
        got = push_out_of_arm(p, x_now, caps.a, caps.b, caps.radius, reach)
        assert got is not None  # two convex parts: 2 C + 1 rounds of exits always suffice
        assert np.all(caps.distance_to_points(got) >= reach - 1e-12)
        step = got - p
        if np.linalg.norm(step) == 0.0:
            assert np.all(caps.distance_to_points(p) >= reach)  # clear already: not moved
            continue
        moved += 1
        if not straight:
            d = _arm_normal(caps, x_now)
            lam = float(step @ d)
            np.testing.assert_allclose(step, lam * d, atol=1e-12)  # along the normal, robot side
            assert lam > 0.0
            # the exits are exact: just short of the move the point is not yet clear
            short = p + (lam - 1e-6) * d
            assert np.any(caps.distance_to_points(short) < reach)
    assert moved > 100
    if straight:  # a point on the straight arm's axis has no plane: no move
        caps = _arm(rng, straight=True)
        on_axis = 0.5 * (caps.a[0] + caps.b[0])
        assert push_out_of_arm(on_axis, on_axis + 1.0, caps.a, caps.b, caps.radius, 0.2) is None


def test_ray_exit_lands_on_the_surface_and_push_out_clears_every_capsule():
    rng = np.random.default_rng(5)
    for _ in range(100):
        caps = _capsules(rng, (3,))
        k = int(rng.integers(3))
        r = float(caps.radius[k]) + 0.1
        p = caps.a[k] + 0.5 * (caps.b[k] - caps.a[k]) + rng.normal(0.0, 0.03, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        lam = ray_exit(p, d, caps.a[k], caps.b[k], r)
        one = Capsule(caps.a[k], caps.b[k], r)
        assert lam > 0
        assert abs(float(one.distance_to_points(p + lam * d))) < 1e-12
        assert float(one.distance_to_points(p + 1.001 * lam * d)) > 0
        out = push_out(p, d, caps.a, caps.b, caps.radius, 0.1)
        assert out is not None and out >= lam - 1e-12
        assert np.all(caps.distance_to_points(p + out * d) >= 0.1 - 1e-12)
    # already clear: no move
    far = np.array([10.0, 0.0, 0.0])
    assert push_out(far, np.array([1.0, 0, 0]), caps.a, caps.b, caps.radius, 0.1) == 0.0
