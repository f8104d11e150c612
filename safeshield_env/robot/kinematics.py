"""Forward kinematics and the EE geometric Jacobian of a serial chain (numba kernels).

The chain is packed into ``ChainArrays`` (plain arrays), so other ``@njit`` kernels (the
shield's) can call ``fk_frames``, ``ee_pose`` and ``ee_jacobian`` directly; the
``Kinematics`` class is the thin Python API.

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

from safeshield_env.jit import jit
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
    """All chain frames at joint angles ``q`` into ``out`` (shape ``(n + 1, 3, 4)``).

    The running frame is kept in scalars (reading it back from ``out`` while writing ``out``
    would make the compiler reload it after every store) and no array views are taken (each
    costs a reference-count update, as much as a joint's arithmetic)."""
    n = jp.shape[0]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    for r in range(3):
        for c in range(4):
            out[0, r, c] = 1.0 if r == c else 0.0
    for i in range(n):
        s = math.sin(q[i])
        v = 1.0 - math.cos(q[i])  # absolute error ~1e-16: enough (it multiplies K^2)
        l00 = jr[i, 0, 0, 0] + s * jr[i, 1, 0, 0] + v * jr[i, 2, 0, 0]
        l01 = jr[i, 0, 0, 1] + s * jr[i, 1, 0, 1] + v * jr[i, 2, 0, 1]
        l02 = jr[i, 0, 0, 2] + s * jr[i, 1, 0, 2] + v * jr[i, 2, 0, 2]
        l10 = jr[i, 0, 1, 0] + s * jr[i, 1, 1, 0] + v * jr[i, 2, 1, 0]
        l11 = jr[i, 0, 1, 1] + s * jr[i, 1, 1, 1] + v * jr[i, 2, 1, 1]
        l12 = jr[i, 0, 1, 2] + s * jr[i, 1, 1, 2] + v * jr[i, 2, 1, 2]
        l20 = jr[i, 0, 2, 0] + s * jr[i, 1, 2, 0] + v * jr[i, 2, 2, 0]
        l21 = jr[i, 0, 2, 1] + s * jr[i, 1, 2, 1] + v * jr[i, 2, 2, 1]
        l22 = jr[i, 0, 2, 2] + s * jr[i, 1, 2, 2] + v * jr[i, 2, 2, 2]
        t0, t1, t2 = jp[i, 0], jp[i, 1], jp[i, 2]
        p0 += r00 * t0 + r01 * t1 + r02 * t2
        p1 += r10 * t0 + r11 * t1 + r12 * t2
        p2 += r20 * t0 + r21 * t1 + r22 * t2
        r00, r01, r02 = (r00 * l00 + r01 * l10 + r02 * l20, r00 * l01 + r01 * l11 + r02 * l21,
                         r00 * l02 + r01 * l12 + r02 * l22)  # fmt: skip
        r10, r11, r12 = (r10 * l00 + r11 * l10 + r12 * l20, r10 * l01 + r11 * l11 + r12 * l21,
                         r10 * l02 + r11 * l12 + r12 * l22)  # fmt: skip
        r20, r21, r22 = (r20 * l00 + r21 * l10 + r22 * l20, r20 * l01 + r21 * l11 + r22 * l21,
                         r20 * l02 + r21 * l12 + r22 * l22)  # fmt: skip
        k = i + 1
        out[k, 0, 0], out[k, 0, 1], out[k, 0, 2], out[k, 0, 3] = r00, r01, r02, p0
        out[k, 1, 0], out[k, 1, 1], out[k, 1, 2], out[k, 1, 3] = r10, r11, r12, p1
        out[k, 2, 0], out[k, 2, 1], out[k, 2, 2], out[k, 2, 3] = r20, r21, r22, p2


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
        k = i + 1  # joint i's axis passes through frame i + 1's origin
        a0, a1, a2 = ja[i, 0], ja[i, 1], ja[i, 2]
        zx = frames[k, 0, 0] * a0 + frames[k, 0, 1] * a1 + frames[k, 0, 2] * a2
        zy = frames[k, 1, 0] * a0 + frames[k, 1, 1] * a1 + frames[k, 1, 2] * a2
        zz = frames[k, 2, 0] * a0 + frames[k, 2, 1] * a1 + frames[k, 2, 2] * a2
        dx, dy, dz = pos[0] - frames[k, 0, 3], pos[1] - frames[k, 1, 3], pos[2] - frames[k, 2, 3]
        out[0, i] = zy * dz - zz * dy
        out[1, i] = zz * dx - zx * dz
        out[2, i] = zx * dy - zy * dx
        out[3, i] = zx
        out[4, i] = zy
        out[5, i] = zz


class Kinematics:
    """Forward kinematics and the EE Jacobian of a ``safeshield_env.robot.urdf.Chain``.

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
