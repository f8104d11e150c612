"""Capsules that enclose the links' collision geometry, fitted to the URDF's meshes.

PyBullet collides with the convex hull of each collision mesh, inflated by its collision margin
(``PYBULLET_MARGIN``, measured). A capsule is convex, so a capsule whose radius is at least the
largest distance of any mesh vertex from its segment, plus the margin, encloses that shape. The
fit (``fit_capsule``) chooses the segment to make the capsule small (principal axes, then
Nelder-Mead on the segment's end points minimising the volume) and then *sets* the radius to that
largest distance, so the enclosure is exact whatever the optimiser found.

Primitives are turned into points with radii ("balls") that enclose them: a box into its 8
corners; a cylinder into the corners of the circumscribed 32-gon prism; a sphere into one ball.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from safeshield_env.geometry import point_segment_distance
from safeshield_env.jit import jit
from safeshield_env.robot.urdf import Chain, Geometry, UrdfError

#: PyBullet's collision margin around URDF meshes (m): its closest-point distances to a mesh are
#: those to the convex hull minus 0.001 (probed on all Panda links, tests/test_robot_capsules.py).
PYBULLET_MARGIN = 0.001
#: Sides of the polygon whose prism encloses a cylinder.
CYLINDER_SIDES = 32


def load_mesh_vertices(path: str | Path) -> np.ndarray:
    """Vertices (N, 3) of an ``.obj`` (``v`` lines) or ``.stl`` (binary or ASCII) mesh.

    Raises
    ------
    UrdfError
        Unreadable file, unknown extension, or no/malformed vertices (naming the file and line).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UrdfError(f"cannot read mesh {path}: {exc.strerror}") from None
    suffix = path.suffix.lower()
    if suffix == ".obj":
        verts = _parse_text(path, data, b"v")
    elif suffix == ".stl":
        n = struct.unpack_from("<I", data, 80)[0] if len(data) >= 84 else -1
        if len(data) == 84 + 50 * n:  # binary: header, count, 50 bytes per triangle
            rec = np.frombuffer(data, dtype=np.uint8, count=50 * n, offset=84).reshape(n, 50)
            verts = rec[:, 12:48].copy().view("<f4").reshape(-1, 3).astype(float)
        else:
            verts = _parse_text(path, data, b"vertex")
    else:
        raise UrdfError(f"mesh {path}: unsupported format {suffix!r} (use .obj or .stl)")
    if verts.shape[0] == 0:
        raise UrdfError(f"mesh {path} has no vertices")
    if not np.all(np.isfinite(verts)):
        raise UrdfError(f"mesh {path} has non-finite vertex coordinates")
    return verts


def _parse_text(path: Path, data: bytes, key: bytes) -> np.ndarray:
    """The 3 numbers after ``key`` on every line that starts with it."""
    out = []
    for k, line in enumerate(data.splitlines(), 1):
        parts = line.split()
        if parts and parts[0] == key:
            try:
                out.append([float(s) for s in parts[1:4]])
            except ValueError:
                bad = line[:80].decode(errors="replace")
                raise UrdfError(f"mesh {path} line {k}: bad vertex {bad!r}") from None
            if len(out[-1]) != 3:
                raise UrdfError(f"mesh {path} line {k}: a vertex needs 3 coordinates")
    return np.array(out, dtype=float).reshape(-1, 3)


def geometry_balls(geo: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) in the link frame and radii (N,) whose balls' hull encloses ``geo``."""
    if geo.kind == "mesh":
        assert geo.filename is not None
        local = load_mesh_vertices(geo.filename) * geo.scale
    elif geo.kind == "box":
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        local = signs * (0.5 * geo.size)
    elif geo.kind == "cylinder":
        ang = 2 * math.pi * np.arange(CYLINDER_SIDES) / CYLINDER_SIDES
        rc = geo.radius / math.cos(math.pi / CYLINDER_SIDES)  # the polygon encloses the circle
        ring = np.stack([rc * np.cos(ang), rc * np.sin(ang), np.zeros_like(ang)], axis=1)
        h = np.array([0.0, 0.0, 0.5 * geo.length])
        local = np.concatenate([ring - h, ring + h])
    else:  # sphere
        pts = geo.origin[:3, 3][None, :]
        return pts, np.array([geo.radius])
    pts = local @ geo.origin[:3, :3].T + geo.origin[:3, 3]
    return pts, np.zeros(len(pts))


@dataclass(frozen=True, eq=False)
class LinkCapsule:
    """A capsule rigidly attached to one chain frame, enclosing some links' collision shapes.

    Attributes
    ----------
    name : str
        Label (the link name, or e.g. ``panda_fingers`` for a group).
    links : tuple of str
        The URDF links it encloses.
    frame : int
        Chain frame it moves with (0 = base; see ``safeshield_env.robot.kinematics``).
    a, b : ndarray, shape (3,)
        Segment end points in that frame.
    radius : float
        Radius (m), PyBullet's margin included.
    points : ndarray, shape (N, 3)
        The enclosed collision vertices (ball centres) in that frame, for checks and reports.
    point_radii : ndarray, shape (N,)
        Their ball radii (0 for mesh vertices).
    """

    name: str
    links: tuple[str, ...]
    frame: int
    a: np.ndarray
    b: np.ndarray
    radius: float
    points: np.ndarray
    point_radii: np.ndarray

    @property
    def length(self) -> float:
        """Segment length (m)."""
        return float(np.linalg.norm(self.b - self.a))

    @property
    def volume(self) -> float:
        """Capsule volume (m^3)."""
        r = self.radius
        return math.pi * r * r * self.length + 4.0 / 3.0 * math.pi * r**3


def capsule_volume(a: np.ndarray, b: np.ndarray, r: float) -> float:
    """Volume of the capsule ``[a, b]`` with radius ``r``."""
    return math.pi * r * r * float(np.linalg.norm(b - a)) + 4.0 / 3.0 * math.pi * r**3


@jit
def enclosing_radius(a: np.ndarray, b: np.ndarray, points: np.ndarray, radii: np.ndarray) -> float:
    """Smallest radius of the capsule ``[a, b]`` that holds every ball ``(points, radii)``."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    dd = dx * dx + dy * dy + dz * dz
    best = 0.0
    for k in range(points.shape[0]):
        wx, wy, wz = points[k, 0] - a[0], points[k, 1] - a[1], points[k, 2] - a[2]
        t = (wx * dx + wy * dy + wz * dz) / dd if dd > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        ex, ey, ez = wx - t * dx, wy - t * dy, wz - t * dz
        r = math.sqrt(ex * ex + ey * ey + ez * ez) + radii[k]
        if r > best:
            best = r
    return best


@jit
def _volume(x: np.ndarray, points: np.ndarray, radii: np.ndarray) -> float:
    """Volume of the capsule ``[x[:3], x[3:]]`` with the radius that encloses the balls."""
    a, b = x[:3], x[3:]
    r = enclosing_radius(a, b, points, radii)
    length = math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
    return math.pi * r * r * length + 4.0 / 3.0 * math.pi * r * r * r


@jit
def _nelder_mead(  # noqa: C901 - one textbook algorithm, kept in one piece
    x0: np.ndarray, step: float, points: np.ndarray, radii: np.ndarray, xatol: float, maxiter: int
) -> np.ndarray:
    """Minimise ``_volume`` from ``x0`` (Nelder-Mead, adaptive coefficients of Gao and Han
    2012, as scipy's ``adaptive=True``); stops when the simplex is within ``xatol``."""
    n = x0.shape[0]
    alpha, gamma = 1.0, 1.0 + 2.0 / n
    rho, sigma = 0.75 - 1.0 / (2.0 * n), 1.0 - 1.0 / n
    sim = np.empty((n + 1, n))
    f = np.empty(n + 1)
    for k in range(n + 1):
        sim[k] = x0
        if k > 0:
            sim[k, k - 1] += step
        f[k] = _volume(sim[k], points, radii)
    for _ in range(maxiter):
        order = np.argsort(f)
        sim, f = sim[order], f[order]
        size = 0.0
        for k in range(1, n + 1):
            size = max(size, np.max(np.abs(sim[k] - sim[0])))
        if size <= xatol:
            break
        centre = sim[:n].sum(axis=0) / n
        xr = centre + alpha * (centre - sim[n])
        fr = _volume(xr, points, radii)
        if fr < f[0]:
            xe = centre + gamma * (xr - centre)
            fe = _volume(xe, points, radii)
            if fe < fr:
                sim[n], f[n] = xe, fe
            else:
                sim[n], f[n] = xr, fr
            continue
        if fr < f[n - 1]:
            sim[n], f[n] = xr, fr
            continue
        if fr < f[n]:  # outside contraction
            xc = centre + rho * (xr - centre)
            fc = _volume(xc, points, radii)
            if fc <= fr:
                sim[n], f[n] = xc, fc
                continue
        else:  # inside contraction
            xc = centre - rho * (centre - sim[n])
            fc = _volume(xc, points, radii)
            if fc < f[n]:
                sim[n], f[n] = xc, fc
                continue
        for k in range(1, n + 1):  # shrink toward the best vertex
            sim[k] = sim[0] + sigma * (sim[k] - sim[0])
            f[k] = _volume(sim[k], points, radii)
    return sim[np.argmin(f)].copy()


def fit_capsule(
    points: np.ndarray, radii: np.ndarray | None = None, margin: float = 0.0
) -> tuple[np.ndarray, np.ndarray, float]:
    """A small capsule enclosing the balls ``(points, radii)``, inflated by ``margin``.

    Starts from each principal axis of the points (segment spanning the points' extent along it,
    shortened by the radius), refines the two end points by Nelder-Mead on the capsule's volume
    (radius = the enclosing radius of the candidate segment), restarts once from the best and
    keeps it. Deterministic.

    Returns
    -------
    a, b : ndarray, shape (3,)
        Segment end points.
    radius : float
        ``enclosing_radius(a, b, points, radii) + margin``: exact enclosure by construction.
    """
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    radii = np.zeros(len(points)) if radii is None else np.ascontiguousarray(radii, dtype=float)
    cand_pts, cand_r = points, radii
    if len(points) >= 5 and not np.any(radii):
        try:  # only the hull's vertices decide the radius: fewer points, faster search
            idx = ConvexHull(points).vertices
            cand_pts, cand_r = points[idx], radii[idx]
        except QhullError:  # flat or degenerate point set: use all points
            pass
    centre = cand_pts.mean(axis=0)
    _, _, axes = np.linalg.svd(cand_pts - centre, full_matrices=False)
    extent = max(float(np.ptp(cand_pts, axis=0).max()), 1e-6)
    tol = 1e-7 * extent
    best_x, best_v = None, math.inf
    for u in axes:
        t = (cand_pts - centre) @ u
        perp = np.linalg.norm(cand_pts - centre - np.outer(t, u), axis=1) + cand_r
        r0 = float(perp.max())
        lo, hi = float(t.min()) + r0, float(t.max()) - r0
        if lo > hi:
            lo = hi = 0.5 * (lo + hi)
        x0 = np.concatenate([centre + lo * u, centre + hi * u])
        x = _nelder_mead(x0, 0.1 * extent, cand_pts, cand_r, tol, 20000)
        v = _volume(x, cand_pts, cand_r)
        if v < best_v:
            best_x, best_v = x, v
    assert best_x is not None
    best_x = _nelder_mead(best_x, 0.02 * extent, cand_pts, cand_r, tol, 20000)
    a, b = best_x[:3].copy(), best_x[3:].copy()
    return a, b, enclosing_radius(a, b, points, radii) + margin


def link_capsule(
    chain: Chain, links: Sequence[str], name: str | None = None, margin: float = PYBULLET_MARGIN
) -> LinkCapsule:
    """Fit one capsule around the collision geometry of ``links`` (all on one chain frame).

    Raises
    ------
    UrdfError
        Unknown link, links on different frames, or no collision geometry at all.
    """
    where = chain.urdf.path
    frames, pts, rad = set(), [], []
    for link in links:
        if link not in chain.attached:
            raise UrdfError(f"{where}: capsule link {link!r} not found")
        frame, pose = chain.attached[link]
        frames.add(frame)
        for geo in chain.urdf.links[link].collisions:
            p, r = geometry_balls(geo)
            pts.append(p @ pose[:3, :3].T + pose[:3, 3])
            rad.append(r)
    if len(frames) != 1:
        raise UrdfError(f"{where}: links {list(links)} of one capsule move with different "
                        f"joints (frames {sorted(frames)})")  # fmt: skip
    if not pts:
        raise UrdfError(f"{where}: links {list(links)} have no collision geometry")
    points, radii = np.concatenate(pts), np.concatenate(rad)
    a, b, r = fit_capsule(points, radii, margin)
    return LinkCapsule(
        name=name or links[0],
        links=tuple(links),
        frame=frames.pop(),
        a=a,
        b=b,
        radius=r,
        points=points,
        point_radii=radii,
    )


@dataclass(frozen=True)
class FitReport:
    """How well a capsule fits its links: volumes and the largest gap to the geometry.

    Attributes
    ----------
    name : str
        Capsule label.
    radius, length : float
        Capsule radius (margin included) and segment length (m).
    hull_volume, capsule_volume : float
        Convex-hull volume of the enclosed vertices and the capsule's volume (m^3).
    volume_ratio : float
        ``capsule_volume / hull_volume``.
    max_gap : float
        Largest distance from a point of the capsule's surface to the hull (m), over a dense
        sample of the surface (a lower bound on the true maximum, tight to the sampling).
    min_clearance : float
        Smallest ``radius - (distance of a vertex ball from the segment)`` (m): >= 0 means
        every vertex is enclosed (equals the margin for an exact fit).
    """

    name: str
    radius: float
    length: float
    hull_volume: float
    capsule_volume: float
    volume_ratio: float
    max_gap: float
    min_clearance: float


def fit_report(cap: LinkCapsule, samples: int = 48) -> FitReport:
    """Measure ``cap`` against the convex hull of its vertices (``FitReport``)."""
    hull = ConvexHull(cap.points)
    surface = capsule_surface(cap.a, cap.b, cap.radius, samples)
    tri = cap.points[hull.simplices]
    gap = float(np.max(point_hull_distance(surface, tri, hull.equations)))
    clear = cap.radius - (
        point_segment_distance(cap.points, cap.a, cap.b) + cap.point_radii
    )  # fmt: skip
    return FitReport(
        name=cap.name,
        radius=cap.radius,
        length=cap.length,
        hull_volume=float(hull.volume),
        capsule_volume=cap.volume,
        volume_ratio=cap.volume / float(hull.volume),
        max_gap=gap,
        min_clearance=float(clear.min()),
    )


def capsule_surface(a: np.ndarray, b: np.ndarray, r: float, n: int = 48) -> np.ndarray:
    """Points on the surface of the capsule ``[a, b]``, radius ``r`` (about ``2 n^2``)."""
    d = b - a
    length = float(np.linalg.norm(d))
    w = d / length if length > 0 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(w, e1)
    phi = 2 * math.pi * np.arange(n) / n
    ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    out = [a + t * d + r * ring for t in np.linspace(0.0, 1.0, n // 2 + 1)]
    for theta in np.linspace(0.0, math.pi / 2, n // 4 + 1):  # the two hemispheres
        out.append(b + r * (math.cos(theta) * ring + math.sin(theta) * w))
        out.append(a + r * (math.cos(theta) * ring - math.sin(theta) * w))
    return np.concatenate(out)


def point_hull_distance(x: np.ndarray, tri: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Distance (M,) from points ``x`` (M, 3) to a convex hull given by its triangles
    ``tri`` (F, 3, 3) and facet planes ``planes`` (F, 4) (0 inside)."""
    inside = np.all(x @ planes[:, :3].T + planes[:, 3] <= 1e-12, axis=1)
    best = np.full(len(x), np.inf)
    for k in range(3):  # the edges (and so the vertices)
        a, b = tri[:, k], tri[:, (k + 1) % 3]
        best = np.minimum(best, point_segment_distance(x[:, None], a[None], b[None]).min(axis=1))
    # the faces' interiors: orthogonal projection inside the triangle
    n = planes[:, :3]
    h = x @ n.T + planes[:, 3]  # (M, F) signed plane distance
    proj = x[:, None, :] - h[..., None] * n[None]
    v0, v1 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    w = proj - tri[None, :, 0]
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (w * v0).sum(-1), (w * v1).sum(-1)
    den = d00 * d11 - d01 * d01
    s = (d11 * d20 - d01 * d21) / den
    t = (d00 * d21 - d01 * d20) / den
    face = (s >= 0) & (t >= 0) & (s + t <= 1)
    best = np.minimum(best, np.where(face, np.abs(h), np.inf).min(axis=1))
    return np.where(inside, 0.0, best)
