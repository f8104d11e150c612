"""Segment distances and capsule tests against brute-force dense sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.geometry import (
    Capsule,
    Sphere,
    capsule_clearance,
    capsules_disjoint,
    closest_params,
    closest_points,
    point_segment_distance,
    segment_distance,
)
from safeshield_env.shield.verifier_kernels import seg_dist as _seg_dist

N_GRID = 201
GRID = np.linspace(0.0, 1.0, N_GRID)

coord = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)
scale = st.floats(-3.0, 3.0, allow_nan=False)
tiny = st.floats(-1e-7, 1e-7, allow_nan=False)


@st.composite
def segment_pairs(draw: st.DrawFn) -> tuple[np.ndarray, ...]:
    """General, parallel, anti-parallel, collinear, near-parallel, crossing and point segments."""
    kind = draw(
        st.sampled_from(
            ["general", "parallel", "collinear", "near_parallel", "crossing", "point", "points"]
        )
    )
    p1, q1, p2, q2 = (draw(point) for _ in range(4))
    d1 = q1 - p1
    if kind == "parallel":
        q2 = p2 + draw(scale) * d1
    elif kind == "collinear":
        p2 = p1 + draw(scale) * d1
        q2 = p2 + draw(scale) * d1
    elif kind == "near_parallel":
        q2 = p2 + draw(scale) * d1 + np.array([draw(tiny), draw(tiny), draw(tiny)])
    elif kind == "crossing":
        x = p1 + draw(st.floats(0.0, 1.0)) * d1  # common point of both segments
        d2 = q2 - p2
        p2 = x - draw(st.floats(0.0, 1.0)) * d2
        q2 = p2 + d2
    elif kind == "point":
        if draw(st.booleans()):
            q1 = p1.copy()
        else:
            q2 = p2.copy()
    elif kind == "points":
        q1 = p1.copy()
        q2 = p2.copy()
    if draw(st.booleans()):  # direction must not matter
        p1, q1 = q1, p1
    return p1, q1, p2, q2


def brute_force(p1, q1, p2, q2) -> float:
    a = p1 + GRID[:, None] * (q1 - p1)
    b = p2 + GRID[:, None] * (q2 - p2)
    return float(np.min(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)))


@pytest.mark.slow  # seconds: left out of `make test-fast`
@settings(max_examples=400, deadline=None)
@given(segment_pairs())
def test_segment_distance_matches_dense_sampling(seg):
    p1, q1, p2, q2 = seg
    d = float(segment_distance(p1, q1, p2, q2))
    bf = brute_force(p1, q1, p2, q2)
    # The exact minimum is <= every sampled distance and within half a grid cell of the best.
    slack = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / (2 * (N_GRID - 1))
    assert d <= bf + 1e-9
    assert d >= bf - slack - 1e-9
    # The closest points lie on the segments and realise the distance.
    s, t = closest_params(p1, q1, p2, q2)
    assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
    c1, c2 = closest_points(p1, q1, p2, q2)
    assert np.isclose(np.linalg.norm(c1 - c2), d, atol=1e-12)
    # Symmetric, and the compiled scalar twin used by the verifier agrees.
    assert np.isclose(float(segment_distance(p2, q2, p1, q1)), d, atol=1e-9)
    assert np.isclose(_seg_dist(*p1, *q1, *p2, *q2), d, atol=1e-9)


def test_crossing_and_parallel_cases_exact():
    o = np.zeros(3)
    ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    assert segment_distance(-ex, ex, -ey, ey) == 0.0  # crossing at the origin
    assert np.isclose(segment_distance(o, ex, ey, ey + ex), 1.0)  # parallel, overlapping
    assert np.isclose(segment_distance(o, ex, ey + 3 * ex, ey + 2 * ex), np.hypot(1, 1))
    assert np.isclose(segment_distance(o, ex, 2 * ex, 3 * ex), 1.0)  # collinear, apart
    assert segment_distance(o, 2 * ex, ex, 3 * ex) == 0.0  # collinear, overlapping
    assert np.isclose(segment_distance(ey, ey, o, ex), 1.0)  # point to segment
    assert np.isclose(segment_distance(ey, ey, 2 * ey, 2 * ey), 1.0)  # point to point
    assert np.isclose(segment_distance(o, ex, 0.5 * ex + ey, 0.5 * ex + 2 * ey), 1.0)  # T shape


def test_batched_broadcasting_matches_loop():
    rng = np.random.default_rng(0)
    p1, q1 = rng.normal(size=(2, 4, 1, 3))
    p2, q2 = rng.normal(size=(2, 1, 5, 3))
    d = segment_distance(p1, q1, p2, q2)
    assert d.shape == (4, 5)
    for i in range(4):
        for j in range(5):
            assert np.isclose(d[i, j], segment_distance(p1[i, 0], q1[i, 0], p2[0, j], q2[0, j]))


@settings(max_examples=200, deadline=None)
@given(point, point, point)
def test_point_segment_distance_matches_sampling(p, a, b):
    d = float(point_segment_distance(p, a, b))
    samples = a + GRID[:, None] * (b - a)
    bf = float(np.min(np.linalg.norm(samples - p, axis=-1)))
    assert d <= bf + 1e-9
    assert d >= bf - np.linalg.norm(b - a) / (2 * (N_GRID - 1)) - 1e-9
    assert np.isclose(d, float(segment_distance(p, p, a, b)), atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(segment_pairs(), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_capsule_disjointness_against_sampled_surfaces(seg, r1, r2):
    p1, q1, p2, q2 = seg
    c1, c2 = Capsule(p1, q1, r1), Capsule(p2, q2, r2)
    gap = float(capsule_clearance(c1, c2))
    bf = brute_force(p1, q1, p2, q2) - r1 - r2
    slack = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / (2 * (N_GRID - 1))
    assert bf - slack - 1e-9 <= gap <= bf + 1e-9
    assert bool(capsules_disjoint(c1, c2)) == (gap > 0)
    if gap > 1e-9:
        # No sampled point of one capsule's axis comes within both radii of the other's.
        assert bf > 0


def test_capsule_batches_infinite_and_nan():
    caps = Capsule(np.zeros((2, 3)), np.ones((2, 3)), [0.1, np.inf])
    ee = Capsule([5.0, 5, 5], [6.0, 6, 6], 0.1)
    gap = ee.clearance(caps)
    assert gap.shape == (2,)
    assert gap[0] > 0 and gap[1] == -np.inf  # inf radius = everything
    assert list(ee.disjoint(caps)) == [True, False]
    nan_cap = Capsule([np.nan, 0, 0], [0.0, 0, 0], 0.1)
    assert not bool(capsules_disjoint(ee, nan_cap))  # NaN geometry is never "disjoint"
    assert caps[1].radius == np.inf and len(caps) == 2


def test_sphere_is_degenerate_capsule_and_containment():
    s = Sphere([0.0, 0, 0], 1.0)
    c = s.as_capsule()
    assert np.allclose(c.a, c.b) and c.radius == 1.0
    assert np.isclose(float(c.distance_to_points(np.array([3.0, 0, 0]))), 2.0)
    assert bool(s.contains(Sphere([0.5, 0, 0], 0.5)))
    assert not bool(s.contains(Sphere([0.5, 0, 0], 0.51)))


def test_invalid_shapes_and_radii_rejected():
    with pytest.raises(ValueError, match="shape"):
        Capsule(np.zeros(2), np.zeros(2), 0.1)
    with pytest.raises(ValueError, match="radius"):
        Capsule(np.zeros(3), np.zeros(3), -0.1)
    with pytest.raises(ValueError, match="radius"):
        Sphere(np.zeros(3), -1.0)
