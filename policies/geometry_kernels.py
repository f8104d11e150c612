"""Compiled geometry for C2's per-step via-point move (numba; plain Python without).

The paper's replanning (``policies.hsmm_mpc.HSMMMPCPolicy._via_points``) checks predicted
end-effector positions at horizon steps against the human's expected capsules and moves the ones
that are too close along the normal of the arm's plane. In numpy each of those is a dozen small
array operations per point; these kernels do them in one call each:

* ``point_capsule_distances``: signed distance of each point to its row of capsules, as
  ``safeshield_env.geometry.Capsule.distance_to_points``;
* ``PaperViaPoints``: the whole per-step C2 check-and-move (expected occupancy at the
  via steps, distances, push-out) in one compiled call, with the shield kernel's own sets;
* ``ray_exit`` and ``push_out``: how far a point must move along a unit direction to
  clear a union of capsules by ``reach`` (exact exits: each inflated capsule is convex, so a
  ray leaves it once; leaving one may land in another, so exits are taken until the point is
  clear of all); ``push_out_of_arm`` adds the choice of direction (the normal of the arm's
  plane, on the side of the robot).

Arrays are float64; batches are rows: ``points (M, 3)`` against capsules ``(M, C)``.
"""

from __future__ import annotations

import math

import numpy as np

from safeshield_env.config import require
from safeshield_env.geometry import POINT_EPS2
from safeshield_env.human.motion import ARM
from safeshield_env.jit import jit
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.sets import OccupancySets


@jit
def _point_segment(px, py, pz, a, b, point_eps2):
    """Distance from a point to the segment ``[a, b]`` (geometry.point_segment_distance)."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    dd = dx * dx + dy * dy + dz * dz
    s = 0.0
    if dd > point_eps2:
        s = ((px - a[0]) * dx + (py - a[1]) * dy + (pz - a[2]) * dz) / dd
        s = min(max(s, 0.0), 1.0)
    wx, wy, wz = px - (a[0] + dx * s), py - (a[1] + dy * s), pz - (a[2] + dz * s)
    return math.sqrt(wx * wx + wy * wy + wz * wz)


@jit
def _points_capsules(points, a, b, radius, point_eps2, out):
    for m in range(points.shape[0]):
        px, py, pz = points[m, 0], points[m, 1], points[m, 2]
        for c in range(radius.shape[1]):
            out[m, c] = _point_segment(px, py, pz, a[m, c], b[m, c], point_eps2) - radius[m, c]


def point_capsule_distances(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: np.ndarray
) -> np.ndarray:
    """Signed distance of ``points[m]`` to capsules ``(a, b, radius)[m, c]`` (< 0 inside).

    Parameters
    ----------
    points : array (M, 3)
    a, b : arrays (M, C, 3)
        Segment ends.
    radius : array (M, C)

    Returns
    -------
    ndarray (M, C)
        ``Capsule(a, b, radius).distance_to_points(points[:, None, :])``.
    """
    points, a, b, radius = _floats(points, a, b, radius)
    out = np.empty(radius.shape)
    _points_capsules(points, a, b, radius, POINT_EPS2, out)
    return out


@jit
def ray_exit(p, d, a, b, r):
    """Largest ``lam`` with ``p + lam d`` on the capsule ``(a, b, r)`` (``d`` unit, ``p`` inside):
    the last exit over its cylinder and its two end balls (the capsule is their convex union)."""
    best = 0.0
    for c in (a, b):
        wx, wy, wz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
        bb = d[0] * wx + d[1] * wy + d[2] * wz
        disc = bb * bb - ((wx * wx + wy * wy + wz * wz) - r * r)
        if disc >= 0.0:
            best = max(best, -bb + math.sqrt(disc))
    ex, ey, ez = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(ex * ex + ey * ey + ez * ez)
    if length > 1e-12:
        ex, ey, ez = ex / length, ey / length, ez / length
        qx, qy, qz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
        qe = qx * ex + qy * ey + qz * ez
        wx, wy, wz = qx - qe * ex, qy - qe * ey, qz - qe * ez
        de = d[0] * ex + d[1] * ey + d[2] * ez
        dx, dy, dz = d[0] - de * ex, d[1] - de * ey, d[2] - de * ez
        aa = dx * dx + dy * dy + dz * dz
        bb = wx * dx + wy * dy + wz * dz
        cc = (wx * wx + wy * wy + wz * wz) - r * r
        if aa > 1e-18 and bb * bb - aa * cc >= 0.0:
            lam = (-bb + math.sqrt(bb * bb - aa * cc)) / aa
            foot = (qx + lam * d[0]) * ex + (qy + lam * d[1]) * ey + (qz + lam * d[2]) * ez
            if 0.0 <= foot <= length:
                best = max(best, lam)
    return best


@jit
def _push_out(p, d, a, b, radius, reach, point_eps2):
    """``lam`` with ``p + lam d`` at least ``reach`` from every capsule, or NaN."""
    nc = radius.shape[0]
    lam = 0.0
    q = np.empty(3)
    for _ in range(2 * nc + 1):
        for i in range(3):
            q[i] = p[i] + lam * d[i]
        clear = True
        new = lam
        for k in range(nc):
            if _point_segment(q[0], q[1], q[2], a[k], b[k], point_eps2) - radius[k] < reach:
                clear = False
                new = max(new, ray_exit(p, d, a[k], b[k], radius[k] + reach))
        if clear:
            return lam
        lam = new + 1e-9  # step off the surface
    return np.nan


def push_out(
    p: np.ndarray,
    d: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    radius: np.ndarray,
    reach: float,
) -> float | None:
    """Distance ``lam >= 0`` along the unit direction ``d`` after which ``p + lam d`` is at
    least ``reach`` from every capsule ``(a, b, radius) (C,)``; None if ``2 C + 1`` rounds of
    exits do not get it clear."""
    p, d, a, b, radius = _floats(p, d, a, b, radius)
    lam = _push_out(p, d, a, b, radius, float(reach), POINT_EPS2)
    return None if math.isnan(lam) else float(lam)


@jit
def _arm_direction(p, x_now, a, b):
    """Unit normal of the arm's plane (forearm ``a[0] -> b[0]`` = elbow -> wrist, upper arm
    from ``a[1]`` = shoulder) on the side of ``x_now``; NaN for a straight arm through ``p``."""
    wrist, elbow, shoulder = b[0], a[0], a[1]
    ux, uy, uz = elbow[0] - shoulder[0], elbow[1] - shoulder[1], elbow[2] - shoulder[2]
    vx, vy, vz = wrist[0] - elbow[0], wrist[1] - elbow[1], wrist[2] - elbow[2]
    nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn < 1e-9:  # straight arm: the plane containing the arm and the point
        ax, ay, az = wrist[0] - shoulder[0], wrist[1] - shoulder[1], wrist[2] - shoulder[2]
        ox, oy, oz = p[0] - shoulder[0], p[1] - shoulder[1], p[2] - shoulder[2]
        dot = ox * ax + oy * ay + oz * az
        den = max(ax * ax + ay * ay + az * az, 1e-12)
        nx, ny, nz = ox - ax * dot / den, oy - ay * dot / den, oz - az * dot / den
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if nn < 1e-9:
            return np.nan, np.nan, np.nan
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    side = (x_now[0] - elbow[0]) * nx + (x_now[1] - elbow[1]) * ny + (x_now[2] - elbow[2]) * nz
    if side >= 0.0:
        return nx, ny, nz
    return -nx, -ny, -nz


@jit
def _push_out_of_arm(p, x_now, a, b, radius, reach, point_eps2, out):
    dx, dy, dz = _arm_direction(p, x_now, a, b)
    if math.isnan(dx):
        return False
    d = np.empty(3)
    d[0], d[1], d[2] = dx, dy, dz
    lam = _push_out(p, d, a, b, radius, reach, point_eps2)
    if math.isnan(lam):
        return False
    for i in range(3):
        out[i] = p[i] + lam * d[i]
    return True


def push_out_of_arm(
    p: np.ndarray,
    x_now: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    radius: np.ndarray,
    reach: float,
) -> np.ndarray | None:
    """``p`` moved along the normal of the arm's plane, on the side of ``x_now``, until it is
    ``reach`` clear of every part capsule; None when that fails (the C2 via-point move).

    The capsules ``(a, b, radius) (P,)`` are the arm's parts: forearm first (``a[0]`` elbow,
    ``b[0]`` wrist), then the upper arm (``a[1]`` shoulder), as
    [`HumanOccupancy`][safeshield_env.shield.occupancy.HumanOccupancy] orders them for the arm
    model.
    """
    p, x_now, a, b, radius = _floats(p, x_now, a, b, radius)
    out = np.empty(3)
    ok = _push_out_of_arm(p, x_now, a, b, radius, float(reach), POINT_EPS2, out)
    return out if ok else None


@jit
def _paper_via_points(pts, x_now, ca, cb, cr, reach, point_eps2, out):
    """C2's move for the EE points ``pts[j]`` (M, 3), in one call.

    ``(ca, cb, cr)[j]`` (M, P) are the arm parts' expected-occupancy capsules over point
    ``j``'s interval ([`OccupancySets`][safeshield_env.shield.sets.OccupancySets], the shield's own
    compiled sets); a point closer than ``reach`` to a part is moved as ``push_out_of_arm``
    moves it, into ``out[j]``. Returns a bool per point (moved).
    """
    m = pts.shape[0]
    moved = np.zeros(m, dtype=np.bool_)
    for j in range(m):
        hit = False
        for p in range(cr.shape[1]):
            d = _point_segment(pts[j, 0], pts[j, 1], pts[j, 2], ca[j, p], cb[j, p], point_eps2)
            hit = hit or d - cr[j, p] < reach
        if hit:
            moved[j] = _push_out_of_arm(
                pts[j], x_now, ca[j], cb[j], cr[j], reach, point_eps2, out[j]
            )
    return moved


class PaperViaPoints:
    """C2's via-point placement, compiled: ``_paper_via_points`` for one human model.

    Parameters
    ----------
    occupancy : HumanOccupancy
        The *expected* occupancy of the tracked arm (acceleration model; forearm first, as
        ``push_out_of_arm`` needs).
    """

    def __init__(self, occupancy: HumanOccupancy):
        require(
            occupancy.kind == "expected" and occupancy.config.model == "arm",
            "occupancy",
            f"C2 plans around the tracked arm's expected occupancy, got the "
            f"{occupancy.kind} one of model {occupancy.config.model!r}",
        )
        self.occupancy = occupancy
        self._sets = OccupancySets(occupancy, models=("acceleration",))
        self._rows = occupancy.rows(ARM)

    def move(
        self,
        points: np.ndarray,
        x_now: np.ndarray,
        pos: np.ndarray,
        vel: np.ndarray,
        ta: np.ndarray,
        tb: np.ndarray,
        diff_dt: float,
        reach: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Moved points (M, 3) and which were moved (M,) bool.

        ``points`` are EE-ball centres at the times ``[ta, tb]`` (M,) s after the measurement
        ``pos, vel`` (3, 3) of the arm (``safeshield_env.human.motion.ARM`` rows);
        ``x_now`` is the ball's centre now (the side to move towards).
        """
        pts, x_now, pos, vel, ta, tb = _floats(points, x_now, pos, vel, ta, tb)
        out = pts.copy()
        caps = self._sets.capsules(pos, vel, self._rows, ta, tb, diff_dt)
        if caps is None:  # the human is unknown: nothing to plan around
            return out, np.zeros(len(pts), dtype=bool)
        moved = _paper_via_points(
            pts, x_now, caps.a, caps.b, caps.radius, float(reach), POINT_EPS2, out
        )
        return out, moved


def _floats(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    return tuple(np.ascontiguousarray(x, dtype=np.float64) for x in arrays)


__all__ = [
    "PaperViaPoints",
    "point_capsule_distances",
    "push_out",
    "push_out_of_arm",
    "ray_exit",
]
