"""Forward kinematics and the EE geometric Jacobian of a serial chain (numba kernels).

The chain is packed into :class:`ChainArrays` (plain arrays), so other ``@njit`` kernels (the
shield's) can call :func:`fk_frames`, :func:`ee_pose` and :func:`ee_jacobian` directly; the
:class:`Kinematics` class is the thin Python API.

Frames: ``frames[0]`` is the base (the URDF root link, at the world origin), ``frames[i + 1]``
the child frame of movable joint ``i``; each is a ``(3, 4)`` block ``[R | p]`` (rotation, origin).
Joint ``i``'s local motion ``origin_i @ Rot(axis_i, q_i)`` is evaluated as
``A0 + sin(q) A1 + (1 - cos q) A2`` with ``A0 = R_origin``, ``A1 = R_origin K``,
``A2 = R_origin K^2`` (``K`` the axis' cross-product matrix; Rodrigues), precomputed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from safeshield_env.robot._jit import jit
from safeshield_env.robot.urdf import Chain, UrdfError


class ChainArrays(NamedTuple):
    """A serial chain as the kernels take it (``n`` movable joints).

    Attributes
    ----------
    jp : ndarray, shape (n, 3)
        Origin of joint ``i``'s frame in frame ``i`` (the frame before it).
    jr : ndarray, shape (n, 3, 3, 3)
        ``[A0, A1, A2]`` per joint (module docstring).
    ja : ndarray, shape (n, 3)
        Unit joint axes in their own frames.
    ee : ndarray, shape (3, 4)
        EE link pose ``[R | p]`` in the last frame (``n``).
    """

    jp: np.ndarray
    jr: np.ndarray
    ja: np.ndarray
    ee: np.ndarray


def pack_chain(chain: Chain) -> ChainArrays:
    """The kernel arrays of a chain whose EE moves with its last joint.

    Raises
    ------
    UrdfError
        If the EE link is not attached to the last movable joint's frame.
    """
    n = chain.dof
    if chain.ee_frame != n:
        raise UrdfError(f"{chain.urdf.path}: EE link {chain.ee_link!r} must move with the last "
                        f"movable joint {chain.joints[-1].name!r}")  # fmt: skip
    jr = np.empty((n, 3, 3, 3))
    for i in range(n):
        x, y, z = chain.axes[i]
        k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        r0 = chain.origins[i, :3, :3]
        jr[i] = (r0, r0 @ k, r0 @ k @ k)
    arrays = ChainArrays(
        jp=np.ascontiguousarray(chain.origins[:, :3, 3]),
        jr=jr,
        ja=np.ascontiguousarray(chain.axes),
        ee=np.ascontiguousarray(chain.ee_offset[:3, :4]),
    )
    for a in arrays:
        a.flags.writeable = False
    return arrays


@jit
def fk_frames(q: np.ndarray, jp: np.ndarray, jr: np.ndarray, out: np.ndarray) -> None:
    """All chain frames at joint angles ``q`` into ``out`` (shape ``(n + 1, 3, 4)``)."""
    n = jp.shape[0]
    for r in range(3):
        for c in range(4):
            out[0, r, c] = 1.0 if r == c else 0.0
    loc = np.empty((3, 3))
    for i in range(n):
        s = math.sin(q[i])
        h = math.sin(0.5 * q[i])
        vc = 2.0 * h * h  # 1 - cos q, without cancellation near 0
        for r in range(3):
            for c in range(3):
                loc[r, c] = jr[i, 0, r, c] + s * jr[i, 1, r, c] + vc * jr[i, 2, r, c]
        for r in range(3):
            p0, p1, p2 = out[i, r, 0], out[i, r, 1], out[i, r, 2]
            for c in range(3):
                out[i + 1, r, c] = p0 * loc[0, c] + p1 * loc[1, c] + p2 * loc[2, c]
            out[i + 1, r, 3] = out[i, r, 3] + p0 * jp[i, 0] + p1 * jp[i, 1] + p2 * jp[i, 2]


@jit
def ee_pose(frames: np.ndarray, ee: np.ndarray, rot: np.ndarray, pos: np.ndarray) -> None:
    """EE rotation into ``rot`` (3, 3) and position into ``pos`` (3,) from the chain frames."""
    n = frames.shape[0] - 1
    for r in range(3):
        f0, f1, f2 = frames[n, r, 0], frames[n, r, 1], frames[n, r, 2]
        for c in range(3):
            rot[r, c] = f0 * ee[0, c] + f1 * ee[1, c] + f2 * ee[2, c]
        pos[r] = frames[n, r, 3] + f0 * ee[0, 3] + f1 * ee[1, 3] + f2 * ee[2, 3]


@jit
def ee_jacobian(frames: np.ndarray, ja: np.ndarray, pos: np.ndarray, out: np.ndarray) -> None:
    """Geometric Jacobian (6, n) of the EE point ``pos``: rows 0-2 linear, 3-5 angular."""
    n = ja.shape[0]
    for i in range(n):
        f = frames[i + 1]  # joint i's axis passes through this frame's origin
        zx = f[0, 0] * ja[i, 0] + f[0, 1] * ja[i, 1] + f[0, 2] * ja[i, 2]
        zy = f[1, 0] * ja[i, 0] + f[1, 1] * ja[i, 1] + f[1, 2] * ja[i, 2]
        zz = f[2, 0] * ja[i, 0] + f[2, 1] * ja[i, 1] + f[2, 2] * ja[i, 2]
        dx, dy, dz = pos[0] - f[0, 3], pos[1] - f[1, 3], pos[2] - f[2, 3]
        out[0, i] = zy * dz - zz * dy
        out[1, i] = zz * dx - zx * dz
        out[2, i] = zx * dy - zy * dx
        out[3, i] = zx
        out[4, i] = zy
        out[5, i] = zz


class Kinematics:
    """Forward kinematics and the EE Jacobian of a :class:`~safeshield_env.robot.urdf.Chain`.

    Parameters
    ----------
    chain : Chain
        A serial chain whose EE moves with its last joint.
    """

    def __init__(self, chain: Chain):
        self.chain = chain
        self.arrays = pack_chain(chain)
        self.dof = chain.dof

    def _q(self, q: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self.dof,):
            raise ValueError(f"joint angles must have shape ({self.dof},), got {q.shape}")
        return q

    def frames(self, q: np.ndarray) -> np.ndarray:
        """Chain frames ``(n + 1, 3, 4)`` at ``q`` (module docstring)."""
        out = np.empty((self.dof + 1, 3, 4))
        fk_frames(self._q(q), self.arrays.jp, self.arrays.jr, out)
        return out

    def ee_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """EE position (3,) and rotation (3, 3) at ``q``."""
        rot, pos = np.empty((3, 3)), np.empty(3)
        ee_pose(self.frames(q), self.arrays.ee, rot, pos)
        return pos, rot

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """EE geometric Jacobian ``(6, n)`` at ``q`` (linear rows first, then angular)."""
        frames = self.frames(q)
        rot, pos = np.empty((3, 3)), np.empty(3)
        ee_pose(frames, self.arrays.ee, rot, pos)
        out = np.empty((6, self.dof))
        ee_jacobian(frames, self.arrays.ja, pos, out)
        return out

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """World pose (4, 4) of every URDF link (fixed and frozen joints included) at ``q``."""
        frames = self.frames(q)
        out = {}
        for name, (f, offset) in self.chain.attached.items():
            t = np.eye(4)
            t[:3, :] = frames[f]
            out[name] = t @ offset
        return out
