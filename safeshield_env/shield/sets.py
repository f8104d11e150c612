"""The shield's human occupancy sets for planners: the public, planner-facing API.

A planner that wants to stay clear of what the shield would reject (C2's via-points around the
expected occupancy, C3's detours around the reachable one, [`policies.replanning`][]) needs
the human's sets over future time intervals, computed by the *same compiled code* the verifier
runs, and a fast distance check against them. This module gives both without exposing the
verifier kernel's packed array layout (``safeshield_env.shield.verifier_kernels`` is the shield's
internal; only this package imports it):

- [`OccupancySets`][safeshield_env.shield.sets.OccupancySets]: per interval ``[ta[h], tb[h]]`` after
  a measurement, one capsule per body part (the part's two joints' sets, joined and inflated as
  [HumanOccupancy.capsules][safeshield_env.shield.occupancy.HumanOccupancy.capsules]
  builds them); of the part's usable models the one of smallest radius, optionally moved along
  the measured velocity. A batch over intervals in one compiled call.
- ``segment_distance``: the verifier's segment-segment distance, a compiled scalar function
  planners call inside their own numba kernels (or from Python).

Both are planning aids: whatever a planner proposes is still verified by the shield.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safeshield_env.geometry import Capsule
from safeshield_env.jit import jit
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.verifier_kernels import (
    OK,
    P_DY,
    human_params,
    human_state,
    interval_sets,
    pack_human,
    seg_dist,
)

#: The occupancy models by bit, as ``OccupancySets`` takes them in ``models``.
MODEL_BITS: dict[str, int] = {"acceleration": 1, "velocity": 2, "combined": 4}

#: Distance between the segments ``[A, B]`` and ``[C, D]`` given as 12 scalars
#: ``(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz)``; compiled, callable inside numba kernels.
segment_distance = seg_dist


@jit
def _part_capsules(pos, vel, rows, hf, hi, hw, prm, ta, tb, shift, diff_dt, mask, ra, rb, rr):
    """Per interval ``h`` and part ``p``: the capsule of the part's smallest usable model
    (usable: the part has it, ``mask`` allows it and the measurement supports it), moved by
    ``shift[h]`` times the joints' measured velocities. False if the human is unknown or a part
    has no usable model."""
    status, avail = human_state(pos, vel, rows, hf, hi, hw, prm, diff_dt)
    use = avail & mask
    if status != OK or use == 0:
        return False
    nj, np_ = hi[0], hi[1]
    c0, r0 = 8 * nj, 17 * nj
    for h in range(tb.shape[0]):
        interval_sets(hf, hi, hw, prm[P_DY], ta[h], tb[h], use)
        for p in range(np_):
            i0, i1 = hi[2 + 2 * p], hi[3 + 2 * p]
            best, pick = np.inf, -1
            for mi in range(3):
                if hi[2 + 2 * np_ + 3 * p + mi] and (use >> mi) & 1:
                    r = max(hw[r0 + mi * nj + i0], hw[r0 + mi * nj + i1])
                    if r < best:
                        best, pick = r, mi
            if pick < 0:
                return False
            rr[h, p] = best + hf[2 * nj + p]
            for i in range(3):
                ra[h, p, i] = hw[c0 + 3 * (pick * nj + i0) + i]
                rb[h, p, i] = hw[c0 + 3 * (pick * nj + i1) + i]
                if shift[h] != 0.0:
                    ra[h, p, i] += shift[h] * hw[3 * nj + 3 * i0 + i]
                    rb[h, p, i] += shift[h] * hw[3 * nj + 3 * i1 + i]
    return True


class OccupancySets:
    """One human model's part capsules over time intervals, by the verifier's compiled code.

    Parameters
    ----------
    occupancy : HumanOccupancy
        The model (reachable for the shield's sets, expected for planning around the likely
        motion); its parts, joints, models and bounds.
    models : sequence of str, optional
        The occupancy models the sets may use (keys of ``MODEL_BITS``); default all the
        occupancy's parts have. Per part the smallest usable one is taken (the shield accepts
        a robot capsule that misses any one of them).

    Examples
    --------
    >>> import numpy as np
    >>> from safeshield_env.shield import ShieldConfig
    >>> from safeshield_env.shield.occupancy import HumanOccupancy
    >>> occ = HumanOccupancy(ShieldConfig.load("default"), "reachable")
    >>> sets = OccupancySets(occ)
    >>> n = len(occ.joints)
    >>> pos, vel = np.tile([1.0, 0.0, 1.0], (n, 1)), np.zeros((n, 3))
    >>> caps = sets.capsules(pos, vel, np.arange(n), [0.0], [0.1], diff_dt=1 / 60)
    >>> caps.radius.shape == (1, len(occ.parts))
    True
    """

    def __init__(self, occupancy: HumanOccupancy, models: Sequence[str] | None = None):
        self.occupancy = occupancy
        unknown = sorted(set(models or ()) - set(MODEL_BITS))
        if unknown:
            raise ValueError(f"models: unknown {unknown}; known: {list(MODEL_BITS)}")
        self.mask = sum(MODEL_BITS[m] for m in models) if models else 7
        self._hf, self._hi, self._hw = pack_human(occupancy)
        self._prm = human_params(occupancy)
        self.n_parts = len(occupancy.part_inflation)

    def capsules(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        rows: np.ndarray,
        ta: Sequence[float] | np.ndarray,
        tb: Sequence[float] | np.ndarray,
        diff_dt: float,
        shift: Sequence[float] | np.ndarray | None = None,
    ) -> Capsule | None:
        """The part capsules over each interval ``[ta[h], tb[h]]`` (s after the measurement).

        Parameters
        ----------
        pos, vel : arrays (K, 3)
            The measured keypoint positions and velocities.
        rows : int array (J,)
            Row of ``pos`` of each of the occupancy's joints
            ([HumanOccupancy.rows][safeshield_env.shield.occupancy.HumanOccupancy.rows]).
        ta, tb : arrays (H,)
            Interval ends.
        diff_dt : float
            The measurement's finite-difference period (the velocity bound ``dv`` from it).
        shift : array (H,), optional
            Move interval ``h``'s capsules by ``shift[h]`` times the joints' measured velocity
            (extrapolating the human, as C3 does); default none.

        Returns
        -------
        Capsule or None
            ``a, b`` (H, P, 3) and ``radius`` (H, P); None when the human is unknown (no or
            non-finite measurement): then the shield stops the robot anyway.
        """
        tb = np.ascontiguousarray(np.atleast_1d(np.asarray(tb, dtype=float)))
        ta = np.ascontiguousarray(np.broadcast_to(np.asarray(ta, dtype=float), tb.shape))
        sh = np.zeros(tb.shape) if shift is None else np.asarray(shift, dtype=float)
        sh = np.ascontiguousarray(np.broadcast_to(sh, tb.shape))
        h = len(tb)
        ra, rb = np.empty((h, self.n_parts, 3)), np.empty((h, self.n_parts, 3))
        rr = np.empty((h, self.n_parts))
        ok = _part_capsules(
            np.ascontiguousarray(pos, dtype=float), np.ascontiguousarray(vel, dtype=float),
            np.ascontiguousarray(rows, dtype=np.int64), self._hf, self._hi, self._hw,
            self._prm, ta, tb, sh, float(diff_dt), self.mask, ra, rb, rr,
        )  # fmt: skip
        return Capsule(ra, rb, rr) if ok else None
