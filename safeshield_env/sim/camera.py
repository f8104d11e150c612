"""A pinhole camera in numpy: the view and projection matrices ``Simulation.render`` hands
to PyBullet, the rays through its pixels, and exact image coverage of capsules.

The same ``Camera`` gives PyBullet's image and the geometry that draws on it, so sets that
PyBullet cannot show (its CPU renderer ignores alpha, so a translucent body renders opaque) are
painted onto the frame where the scene's own capsules would appear: a pixel is covered by a
capsule exactly when its ray passes within the capsule's radius of the capsule's segment.
Conventions are OpenGL's (as ``pybullet.computeViewMatrix`` / ``computeProjectionMatrixFOV``):
``fov_deg`` is the vertical field of view, pixel ``(row, col)`` has its centre at ``+0.5``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from safeshield_env.config import require


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from ``eye`` at ``target``.

    Attributes
    ----------
    eye, target, up : (x, y, z)
        Camera position, the point it looks at (world frame, m) and the up hint.
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view (degrees).
    near, far : float
        Clipping distances (m).
    """

    eye: tuple[float, float, float] = (1.75, -1.35, 1.05)
    target: tuple[float, float, float] = (0.7, 0.12, 0.35)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width: int = 800
    height: int = 600
    fov_deg: float = 45.0
    near: float = 0.05
    far: float = 6.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            v = getattr(self, name)
            require(len(v) == 3 and all(math.isfinite(c) for c in v), name, "must be 3 numbers")
        require(self.width >= 1 and self.height >= 1, "width/height", "must be >= 1 pixel")
        require(0 < self.fov_deg < 180, "fov_deg", f"must be in (0, 180), got {self.fov_deg}")
        require(0 < self.near < self.far, "near/far", f"need 0 < near < far, got {self.near}")
        f = np.subtract(self.target, self.eye)
        require(np.linalg.norm(f) > 1e-9, "target", "must differ from eye")
        require(
            np.linalg.norm(np.cross(f, self.up)) > 1e-9, "up", "must not be parallel to the view"
        )

    # -- frame -------------------------------------------------------------------------------
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit vectors ``(forward, right, up)`` of the camera in the world frame."""
        f = np.subtract(self.target, self.eye).astype(float)
        f /= np.linalg.norm(f)
        r = np.cross(f, self.up)
        r /= np.linalg.norm(r)
        return f, r, np.cross(r, f)

    @property
    def tan_half_fov(self) -> float:
        """``tan(fov / 2)`` (vertical)."""
        return math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels."""
        return self.height / (2.0 * self.tan_half_fov)

    def view_matrix(self) -> list[float]:
        """OpenGL view matrix, 16 floats column-major (PyBullet's format)."""
        f, r, u = self.axes()
        eye = np.asarray(self.eye, float)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m.T.reshape(-1).tolist()

    def projection_matrix(self) -> list[float]:
        """OpenGL perspective matrix, 16 floats column-major (PyBullet's format)."""
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = 1.0 / (self.tan_half_fov * self.width / self.height)
        m[1, 1] = 1.0 / self.tan_half_fov
        m[2, 2] = (fa + n) / (n - fa)
        m[2, 3] = 2.0 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m.T.reshape(-1).tolist()

    # -- geometry ----------------------------------------------------------------------------
    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``(..., 2)`` as ``(col, row)`` and depth along the view ``(...)``
        of world points ``(..., 3)`` (depth <= 0: behind the camera)."""
        f, r, u = self.axes()
        c = np.asarray(points, float) - np.asarray(self.eye, float)
        z = c @ f
        zs = np.where(np.abs(z) > 1e-12, z, 1e-12)
        t = self.tan_half_fov
        x = (c @ r) / (zs * t * self.width / self.height)
        y = (c @ u) / (zs * t)
        col = (x + 1.0) * 0.5 * self.width - 0.5
        row = (1.0 - y) * 0.5 * self.height - 0.5
        return np.stack([col, row], axis=-1), z

    @functools.cached_property
    def _rays(self) -> np.ndarray:
        f, r, u = self.axes()
        t = self.tan_half_fov
        y = (1.0 - 2.0 * (np.arange(self.height) + 0.5) / self.height) * t
        x = (2.0 * (np.arange(self.width) + 0.5) / self.width - 1.0) * t * self.width / self.height
        d = f + x[None, :, None] * r + y[:, None, None] * u
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        d.setflags(write=False)
        return d

    def rays(self, rows: slice = slice(None), cols: slice = slice(None)) -> np.ndarray:
        """Unit directions ``(h, w, 3)`` of the rays through the pixel centres of a window
        (computed once per camera, read-only)."""
        return self._rays[rows, cols]

    def capsule_coverage(
        self,
        a: np.ndarray,
        b: np.ndarray,
        radius: np.ndarray,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Per pixel, how centrally the capsules ``(a_i, b_i, r_i)`` cover it: ``(H, W)``.

        A pixel's value is ``max_i sqrt(1 - (d_i / r_i)^2)`` over the capsules its ray passes
        within ``r_i`` of (``d_i`` the distance of the ray's line to segment ``a_i b_i``: exact
        for a capsule in front of the camera), 0 elsewhere: 1 through the axis, falling to 0 at
        the silhouette, like the thickness of a ball. Capsules with an infinite or non-positive
        radius, or reaching behind the near plane, are left out. ``out`` accumulates (max).

        Parameters
        ----------
        a, b : array (n, 3)
            Segment ends (world frame, m).
        radius : array (n,)
            Radii (m).
        out : array (H, W), optional
            Coverage to add to (in place).
        """
        cov = np.zeros((self.height, self.width)) if out is None else out
        a = np.asarray(a, float).reshape(-1, 3)
        b = np.asarray(b, float).reshape(-1, 3)
        radius = np.asarray(radius, float).reshape(-1)
        eye = np.asarray(self.eye, float)
        (px, depth) = self.project(np.concatenate([a, b]))
        n = len(radius)
        for k in range(n):
            rk = float(radius[k])
            zk = min(depth[k], depth[n + k]) - rk
            if not (math.isfinite(rk) and rk > 0 and zk > self.near):
                continue
            pad = rk * self.focal_px / zk + 1.0  # a ball's image radius bound, in pixels
            ends = px[[k, n + k]]
            c0, r0 = np.floor(ends.min(axis=0) - pad).astype(int)
            c1, r1 = np.ceil(ends.max(axis=0) + pad).astype(int)
            c0, r0 = max(c0, 0), max(r0, 0)
            c1, r1 = min(c1, self.width - 1), min(r1, self.height - 1)
            if c0 > c1 or r0 > r1:
                continue
            window = (slice(r0, r1 + 1), slice(c0, c1 + 1))
            d = self.rays(*window)
            dist = _line_segment_distance(eye, d, a[k], b[k])
            shade = np.sqrt(np.clip(1.0 - (dist / rk) ** 2, 0.0, 1.0))
            np.maximum(cov[window], shade, out=cov[window])
        return cov


def _line_segment_distance(
    o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Distance of the lines ``o + t d`` (``d`` unit, ``(..., 3)``) to the segment ``a b``.

    With ``P = I - d d^T`` (the projection orthogonal to ``d``), ``w = a - o`` and
    ``e = b - a``, the squared distance to the point ``a + s e`` is
    ``|P w|^2 + 2 s (P w . P e) + s^2 |P e|^2``, minimised over ``s`` in [0, 1]; since ``d`` is
    a unit vector every term needs only ``d . w`` and ``d . e``.
    """
    w, e = a - o, b - a
    dw, de = d @ w, d @ e
    ww = float(w @ w) - dw * dw
    we = float(w @ e) - dw * de
    ee = float(e @ e) - de * de
    s = np.clip(-we / np.maximum(ee, 1e-18), 0.0, 1.0)
    return np.sqrt(np.maximum(ww + s * (2.0 * we + s * ee), 0.0))
