"""Spheres, capsules and exact, batched segment-segment distances (pure numpy).

A capsule is the Minkowski sum of a segment ``[a, b]`` and a ball of radius ``radius``; a sphere is
the degenerate capsule with ``a == b``. All functions broadcast over leading dimensions: points
have shape ``(..., 3)``, radii and distances shape ``(...)``.

The segment distance follows the clamped closest-point scheme of Ericson (*Real-Time Collision
Detection*, 5.1.9) with explicit branches for point-like and parallel segments, so it is exact up
to rounding for crossing, parallel, collinear and degenerate segments alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Squared length (m^2) below which a segment is treated as a point: 1e-12 m.
POINT_EPS2 = 1e-24
#: Threshold on ``|d1 x d2|^2 / (|d1|^2 |d2|^2)`` (sin^2 of the angle) below which segments count
#: as parallel. With the cross-product form below the general branch stays accurate to rounding
#: down to angles ~1e-14 rad; below it the parallel branch errs by at most ~1e-14 of the lengths.
PARALLEL_EPS = 1e-28


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, y)


def closest_params(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parameters ``(s, t)`` in [0, 1] of the closest points ``p1 + s d1``, ``p2 + t d2``.

    ``d1 = q1 - p1`` and ``d2 = q2 - p2``.

    Parameters
    ----------
    p1, q1, p2, q2 : array_like, shape (..., 3)
        Segment end points; broadcast against each other.

    Returns
    -------
    s, t : ndarray, shape (...)
        A minimising pair (for parallel segments one of the many).
    """
    p1, q1, p2, q2 = (np.asarray(z, dtype=float) for z in (p1, q1, p2, q2))
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    a_ok = a > POINT_EPS2
    e_ok = e > POINT_EPS2
    safe_a = np.where(a_ok, a, 1.0)
    safe_e = np.where(e_ok, e, 1.0)
    # |d1 x d2|^2 and (d1 x d2).(d2 x r) equal a e - b^2 and b f - c e, but the cross products keep
    # their relative accuracy for nearly parallel segments, where the dot-product forms cancel.
    n = np.cross(d1, d2)
    denom = _dot(n, n)
    num = _dot(n, np.cross(d2, r))
    par = denom <= PARALLEL_EPS * a * e
    # Lines' closest point on segment 1 (s = 0 for parallel lines: any s is then as good, and
    # the clamping below moves it to the overlap when there is none).
    s = np.where(par, 0.0, np.clip(num / np.where(par, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / safe_e
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # Point-like segments: project the other segment's start (or nothing if both are points).
    s = np.where(e_ok, s, np.clip(-c / safe_a, 0.0, 1.0))
    t = np.where(e_ok, t, 0.0)
    t = np.where(a_ok, t, np.where(e_ok, np.clip(f / safe_e, 0.0, 1.0), 0.0))
    s = np.where(a_ok, s, 0.0)
    return s, t


def closest_points(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points ``(c1, c2)``, shape (..., 3), of segments ``[p1, q1]`` and ``[p2, q2]``."""
    p1, q1, p2, q2 = (np.asarray(z, dtype=float) for z in (p1, q1, p2, q2))
    s, t = closest_params(p1, q1, p2, q2)
    return p1 + (q1 - p1) * s[..., None], p2 + (q2 - p2) * t[..., None]


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Euclidean distance between segments ``[p1, q1]`` and ``[p2, q2]``, batched.

    Parameters
    ----------
    p1, q1, p2, q2 : array_like, shape (..., 3)
        Segment end points; a segment with ``p == q`` is a point.

    Returns
    -------
    ndarray, shape (...)
        Distances (0 where the segments intersect).
    """
    c1, c2 = closest_points(p1, q1, p2, q2)
    return np.linalg.norm(c1 - c2, axis=-1)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` to segments ``[a, b]``, batched over (..., 3)."""
    p, a, b = (np.asarray(z, dtype=float) for z in (p, a, b))
    d = b - a
    dd = _dot(d, d)
    s = np.clip(_dot(p - a, d) / np.where(dd > POINT_EPS2, dd, 1.0), 0.0, 1.0)
    s = np.where(dd > POINT_EPS2, s, 0.0)
    return np.linalg.norm(p - (a + d * s[..., None]), axis=-1)


@dataclass(frozen=True, eq=False)
class Capsule:
    """A batch of capsules: segments ``[a, b]`` swept by a ball of radius ``radius``.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Segment end points (``a == b`` gives a sphere).
    radius : array_like, shape (...)
        Radii, >= 0; ``inf`` stands for "everything" (an unknown obstacle).

    Notes
    -----
    Arrays are stored as float arrays broadcast to one common batch shape.
    """

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=float)
        b = np.asarray(self.b, dtype=float)
        r = np.asarray(self.radius, dtype=float)
        if a.shape[-1:] != (3,) or b.shape[-1:] != (3,):
            raise ValueError(f"capsule ends must have shape (..., 3), got {a.shape}, {b.shape}")
        shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1], r.shape)
        if np.any(r < 0):
            raise ValueError("capsule radius must be >= 0")
        object.__setattr__(self, "a", np.broadcast_to(a, shape + (3,)))
        object.__setattr__(self, "b", np.broadcast_to(b, shape + (3,)))
        object.__setattr__(self, "radius", np.broadcast_to(r, shape))

    @property
    def shape(self) -> tuple[int, ...]:
        """Batch shape."""
        return self.radius.shape

    def __getitem__(self, index: object) -> Capsule:
        """Sub-batch, indexed like the batch dimensions (``caps[k]``, ``caps[:, 0]``)."""
        return Capsule(self.a[index], self.b[index], self.radius[index])

    def __len__(self) -> int:
        if not self.shape:
            raise TypeError("len() of a single capsule")
        return self.shape[0]

    def distance_to_points(self, p: np.ndarray) -> np.ndarray:
        """Signed distance from points ``p`` (..., 3) to the capsule surface (< 0 inside)."""
        return point_segment_distance(p, self.a, self.b) - self.radius

    def clearance(self, other: Capsule) -> np.ndarray:
        """Signed gap to ``other``: segment distance minus both radii (< 0: overlapping)."""
        return capsule_clearance(self, other)

    def disjoint(self, other: Capsule) -> np.ndarray:
        """Whether the capsules are disjoint (strictly positive clearance; NaN is not)."""
        return capsules_disjoint(self, other)


@dataclass(frozen=True, eq=False)
class Sphere:
    """A batch of spheres (balls): ``center`` (..., 3) and ``radius`` (...)."""

    center: np.ndarray
    radius: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float)
        r = np.asarray(self.radius, dtype=float)
        if c.shape[-1:] != (3,):
            raise ValueError(f"sphere center must have shape (..., 3), got {c.shape}")
        if np.any(r < 0):
            raise ValueError("sphere radius must be >= 0")
        shape = np.broadcast_shapes(c.shape[:-1], r.shape)
        object.__setattr__(self, "center", np.broadcast_to(c, shape + (3,)))
        object.__setattr__(self, "radius", np.broadcast_to(r, shape))

    def as_capsule(self) -> Capsule:
        """The same set as a degenerate capsule."""
        return Capsule(self.center, self.center, self.radius)

    def contains(self, other: Sphere, tol: float = 0.0) -> np.ndarray:
        """Whether each ball of ``other`` lies inside the matching ball of ``self`` (+ ``tol``)."""
        gap = np.linalg.norm(other.center - self.center, axis=-1) + other.radius - self.radius
        return gap <= tol


def capsule_clearance(c1: Capsule, c2: Capsule) -> np.ndarray:
    """Segment distance minus both radii, batched (broadcast over the batch shapes).

    Returns ``-inf`` where a radius is infinite (an unknown obstacle overlaps everything).
    """
    d = segment_distance(c1.a, c1.b, c2.a, c2.b)
    with np.errstate(invalid="ignore"):
        gap = d - c1.radius - c2.radius
    unknown = np.isinf(c1.radius) | np.isinf(c2.radius)
    return np.where(unknown, -np.inf, gap)


def capsules_disjoint(c1: Capsule, c2: Capsule) -> np.ndarray:
    """Whether capsules are disjoint: clearance strictly > 0 (touching or NaN is not disjoint)."""
    return capsule_clearance(c1, c2) > 0.0
