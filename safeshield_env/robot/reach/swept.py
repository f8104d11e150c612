r"""Sound capsules around the volume a link capsule sweeps while the joints move on a straight
line, ``q(s) = q_a + s (q_b - q_a)``, ``s`` in [0, 1] (one control step of the env).

Construction, for a link capsule (axis ``A``-``B`` fixed in chain frame ``f``, radius ``r``), with
``d_i = |q_b,i - q_a,i|``, ``rho_i`` a configuration-independent bound on the distance from
joint ``i``'s axis to any axis point of the capsule and ``L_i`` one on its distance from joint
``i``'s origin (``motion_bounds``; both 0 for joints that do not move the capsule)::

    D  = sum_i d_i rho_i                                     (speed bound of any axis point)
    M  = sum_i d_i (2 S_i L_i + T_i),  S_i = sum_{k<i} d_k,  T_i = sum_{k>=i} d_k rho_k
    K  = min(2 D, M / 2)
    A0, B0, A1, B1: the axis ends at q_a and q_b;  dA = A1 - A0,  dB = B1 - B0
    M_A = (A0 + A1) / 2,  M_B = (B0 + B1) / 2,  u = (M_B - M_A) / |M_B - M_A|
    e  = max(|dA . u|, |dB . u|) / 2,   w = max(|dA - (dA . u) u|, |dB - (dB . u) u|)
    enclosure: segment [M_A - e u, M_B + e u], radius r + g, where
    g  = K / 4 + w^2 / (4 K)  if w <= K,  else  w / 2      (= max_s s (1-s) K + |s - 1/2| w)

Proof. Let ``p(s)`` be an axis point (fixed link-frame coordinates) and ``o_i``, ``z_i`` joint
``i``'s origin and unit axis. (1) ``p' = sum_i dq_i z_i x (p - o_i)``, so ``|p'| <= D``; the
chord error ``p(s) - [(1-s) p(0) + s p(1)] = (1-s) (p(s) - p(0)) + s (p(s) - p(1))`` is then at
most ``2 s (1-s) D``. (2) ``p'' = sum_i dq_i [z_i' x (p - o_i) + z_i x (p' - o_i')]`` with
``|z_i'| <= S_i``, ``|p - o_i| <= L_i`` and ``p' - o_i' = sum_{k<i} dq_k z_k x (p - o_i) +
sum_{k>=i} dq_k z_k x (p - o_k)``, so ``|p''| <= M``; applied to the chord error's component
along its own direction, the interpolation-error bound gives at most ``s (1-s) M / 2``. So the
chord error is at most ``s (1-s) K``. (3) The chord point of the axis point with parameter
``l`` is ``m_l + (s - 1/2) w_l``, ``m_l = (1-l) M_A + l M_B``, ``w_l = (1-l) dA + l dB``; the
part of ``(s - 1/2) w_l`` along ``u`` is at most ``e`` long, so adding it to ``m_l`` stays on the
extended segment, and the rest is at most ``|s - 1/2| w`` long. (4) Every axis point is thus
within ``s (1-s) K + |s - 1/2| w <= g`` of the segment, and every point of the link capsule
within ``r + g``. If ``|M_B - M_A|`` is below 1e-12 m, the segment is ``[M_A, M_B]`` with
``e = 0`` and ``w = max(|dA|, |dB|)``; step (3) then holds without ``u``. []

``K`` is second order in the step (``M ~ |dq|^2``), so for a control step the enclosure is the
link capsule stretched over its two end positions plus a sub-millimetre bound on the bulge.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from safeshield_env.jit import jit
from safeshield_env.robot.capsules import LinkCapsule
from safeshield_env.robot.kinematics import ChainArrays, fk_frames


class CapsuleArrays(NamedTuple):
    """The link capsules as the kernels take them (``m`` capsules, ``n`` joints).

    Attributes
    ----------
    frame : ndarray of int64, shape (m,)
        Chain frame of each capsule.
    a, b : ndarray, shape (m, 3)
        Segment ends in that frame.
    radius : ndarray, shape (m,)
        Radii (m).
    rho, lever : ndarray, shape (m, n)
        Motion bounds (``motion_bounds``), one row per capsule.
    """

    frame: np.ndarray
    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    rho: np.ndarray
    lever: np.ndarray


#: Shorter segments between the interval's midpoints count as points (m).
DEGENERATE_LENGTH = 1e-12


def motion_bounds(
    chain: ChainArrays, capsules: Sequence[LinkCapsule]
) -> tuple[np.ndarray, np.ndarray]:
    """Configuration-independent lever arms ``rho`` and ``L`` (m, n) of joints on capsules.

    ``rho[j, i]`` bounds the distance from joint ``i``'s axis to any axis point of capsule
    ``j``, ``L[j, i]`` the distance from joint ``i``'s origin (the origin of frame ``i + 1``):
    the exact distance for a capsule on joint ``i``'s own frame; otherwise the distance of the
    next joint's origin from the axis (resp. origin) plus the lengths of the chain offsets after
    it plus the farther capsule end from its frame's origin (triangle inequality). Zero for
    joints that do not move the capsule.
    """
    n, m = chain.jp.shape[0], len(capsules)
    rho, lever = np.zeros((m, n)), np.zeros((m, n))
    offsets = np.linalg.norm(chain.jp, axis=1)
    for j, cap in enumerate(capsules):
        f = cap.frame
        ends = np.stack([cap.a, cap.b])
        reach = float(np.linalg.norm(ends, axis=1).max())
        for i in range(f):
            z = chain.ja[i]
            if f == i + 1:
                perp = ends - np.outer(ends @ z, z)
                rho[j, i] = float(np.linalg.norm(perp, axis=1).max())
                lever[j, i] = reach
            else:
                nxt = chain.jp[i + 1]
                tail = float(offsets[i + 2 : f].sum()) + reach
                rho[j, i] = float(np.linalg.norm(nxt - (nxt @ z) * z)) + tail
                lever[j, i] = float(offsets[i + 1]) + tail
    return rho, lever


@jit
def _to_world(frames: np.ndarray, f: int, pts: np.ndarray, j: int) -> tuple[float, float, float]:
    """``frames[f]`` applied to ``pts[j]``, as scalars (no views, no stores)."""
    x, y, z = pts[j, 0], pts[j, 1], pts[j, 2]
    return (
        frames[f, 0, 0] * x + frames[f, 0, 1] * y + frames[f, 0, 2] * z + frames[f, 0, 3],
        frames[f, 1, 0] * x + frames[f, 1, 1] * y + frames[f, 1, 2] * z + frames[f, 1, 3],
        frames[f, 2, 0] * x + frames[f, 2, 1] * y + frames[f, 2, 2] * z + frames[f, 2, 3],
    )


@jit
def swept_scratch(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch arrays for ``swept_capsules`` with ``n`` joints: the frames at both ends
    ``(n + 1, 3, 4)`` twice, and the flat one ``swept_from_frames`` needs (the caller
    allocates them once)."""
    return np.empty((n + 1, 3, 4)), np.empty((n + 1, 3, 4)), np.empty(2 * n)


@jit
def swept_capsules(
    q_a: np.ndarray,
    q_b: np.ndarray,
    jp: np.ndarray,
    jr: np.ndarray,
    caps: CapsuleArrays,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray],
    out_a: np.ndarray,
    out_b: np.ndarray,
    out_r: np.ndarray,
) -> None:
    """World capsules ``[out_a, out_b]`` (m, 3), radius ``out_r`` (m,) enclosing each link
    capsule over the straight joint path from ``q_a`` to ``q_b`` (module docstring).

    ``jp, jr``: from ``safeshield_env.robot.kinematics.ChainArrays``; ``scratch``:
    ``swept_scratch``. ``q_a == q_b`` gives the link capsules at that configuration.
    """
    fa, fb, flat = scratch
    fk_frames(q_a, jp, jr, fa)
    fk_frames(q_b, jp, jr, fb)
    swept_from_frames(fa, fb, q_a, q_b, caps, flat, out_a, out_b, out_r)


@jit
def swept_from_frames(
    fa: np.ndarray,
    fb: np.ndarray,
    q_a: np.ndarray,
    q_b: np.ndarray,
    caps: CapsuleArrays,
    flat: np.ndarray,
    out_a: np.ndarray,
    out_b: np.ndarray,
    out_r: np.ndarray,
) -> None:
    """``swept_capsules`` with the chain frames at both ends given (``fa = FK(q_a)``,
    ``fb = FK(q_b)``), so consecutive intervals of a plan share them; ``flat``: the last array
    of ``swept_scratch``."""
    n = q_a.shape[0]
    d = flat[:n]
    pre = flat[n : 2 * n]
    joint_steps(q_a, q_b, d, pre)
    for j in range(caps.frame.shape[0]):
        out_a[j, 0], out_a[j, 1], out_a[j, 2], out_b[j, 0], out_b[j, 1], out_b[j, 2], out_r[j] = (
            swept_link(fa, fb, caps, j, d, pre)
        )


@jit
def joint_steps(q_a: np.ndarray, q_b: np.ndarray, d: np.ndarray, pre: np.ndarray) -> None:
    """``d_i = |q_b,i - q_a,i|`` and ``pre_i = S_i = sum_{k<i} d_k`` (module docstring)."""
    acc = 0.0
    for i in range(q_a.shape[0]):
        d[i] = abs(q_b[i] - q_a[i])
        pre[i] = acc
        acc += d[i]


@jit
def travel_bound(caps: CapsuleArrays, j: int, d: np.ndarray) -> float:
    """``D = sum_i d_i rho_i`` of capsule ``j``: no point of it moves farther over the step."""
    big_d = 0.0
    for i in range(d.shape[0]):
        big_d += d[i] * caps.rho[j, i]
    return big_d


@jit
def swept_link(
    fa: np.ndarray, fb: np.ndarray, caps: CapsuleArrays, j: int, d: np.ndarray, pre: np.ndarray
) -> tuple[float, float, float, float, float, float, float]:
    """The enclosure of capsule ``j`` (module docstring): its ends and radius, as scalars.
    ``d``, ``pre``: ``joint_steps`` of the interval."""
    frame, cap_a, cap_b, cap_r, rho, lever = caps
    n = d.shape[0]
    f = frame[j]
    a0x, a0y, a0z = _to_world(fa, f, cap_a, j)
    a1x, a1y, a1z = _to_world(fb, f, cap_a, j)
    b0x, b0y, b0z = _to_world(fa, f, cap_b, j)
    b1x, b1y, b1z = _to_world(fb, f, cap_b, j)
    big_d = travel_bound(caps, j, d)
    big_m = 0.0
    tail = big_d  # T_i
    for i in range(n):
        big_m += d[i] * (2.0 * pre[i] * lever[j, i] + tail)
        tail -= d[i] * rho[j, i]
    k = min(2.0 * big_d, 0.5 * big_m)
    # M_A, M_B (midpoints of each end's two positions) and the ends' travel dA, dB
    cax, cay, caz = 0.5 * (a0x + a1x), 0.5 * (a0y + a1y), 0.5 * (a0z + a1z)
    cbx, cby, cbz = 0.5 * (b0x + b1x), 0.5 * (b0y + b1y), 0.5 * (b0z + b1z)
    ux, uy, uz = cbx - cax, cby - cay, cbz - caz
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    dax, day, daz = a1x - a0x, a1y - a0y, a1z - a0z
    dbx, dby, dbz = b1x - b0x, b1y - b0y, b1z - b0z
    if length > DEGENERATE_LENGTH:
        il = 1.0 / length
        ux, uy, uz = ux * il, uy * il, uz * il
        ta = dax * ux + day * uy + daz * uz
        tb = dbx * ux + dby * uy + dbz * uz
        e = 0.5 * max(abs(ta), abs(tb))
        # perpendicular parts as vectors (no cancellation in |d|^2 - t^2)
        px, py, pz = dax - ta * ux, day - ta * uy, daz - ta * uz
        w = math.sqrt(px * px + py * py + pz * pz)
        px, py, pz = dbx - tb * ux, dby - tb * uy, dbz - tb * uz
        w = max(w, math.sqrt(px * px + py * py + pz * pz))
    else:
        e = 0.0
        w = max(
            math.sqrt(dax * dax + day * day + daz * daz),
            math.sqrt(dbx * dbx + dby * dby + dbz * dbz),
        )
    if k > 0.0 and w <= k:
        g = 0.25 * k + w * w / (4.0 * k)
    else:
        g = 0.5 * w
    return (
        cax - e * ux, cay - e * uy, caz - e * uz, cbx + e * ux, cby + e * uy, cbz + e * uz,
        cap_r[j] + g,
    )  # fmt: skip
