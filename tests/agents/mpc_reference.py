"""The tracking MPC's previous solver, LAPACK per step: the reference of the compiled kernel.

:class:`LapackTrackingMPC` solves the same problem as :class:`policies.mpc.TrackingMPC` (same
constructor, cost terms and gains) with the implementation the kernel replaced: per backward step
one LAPACK ``posv`` on ``P22 + R/h^2`` and the update ``y -> A^T y blkdiag(A, 1)`` as one
precomputed (42, 42) matrix with the symmetrisation of ``P`` folded in; the forward pass is one
banded triangular solve (``dtbtrs``) of the block-bidiagonal system ``z_{r+1} - Acl_r z_r = b_r``.
Tests compare the two on random problems (tests/agents/test_mpc.py); it is no part of the package.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import lapack

from policies.mpc import TrackingMPC
from policies.mpc_kernels import OK, check_inputs
from safeshield_env.errors import SafeShieldError


class LapackTrackingMPC(TrackingMPC):
    """:class:`~policies.mpc.TrackingMPC` with the LAPACK solver (same arguments)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # vec(A^T Y blkdiag(A, 1)) for a row-major (6, 7) Y, with the P block symmetrised.
        a7 = np.eye(7)
        a7[:6, :6] = self.A
        mv = np.kron(self.A.T, a7.T)
        perm = np.arange(42).reshape(6, 7)
        swap = perm.copy()
        swap[:, :6] = perm[:, :6].T
        self._Mv = 0.5 * (mv + mv[swap.ravel()])
        self._banded: dict[int, dict[str, np.ndarray]] = {}

    def _band(self, n: int) -> dict[str, np.ndarray]:
        b = self._banded.get(n)
        if b is None:
            # Banded storage (lower, kd = 11) of the block-bidiagonal forward system
            # z_{r+1} - Acl_r z_r = b_r; the diagonal is 1, the sub-diagonal blocks are -Acl_r.
            ab = np.zeros((12, 6 * n), order="F")
            ab[0] = 1.0
            rr, aa, bb = np.meshgrid(np.arange(1, n), np.arange(6), np.arange(6), indexing="ij")
            rows = (6 + aa - bb).ravel()
            cols = (6 * (rr - 1) + bb).ravel()
            b = {"J": np.empty((n, 3, 7)), "ab": ab, "rows": rows, "cols": cols}
            self._banded[n] = b
        return b

    def _solve(
        self, xi: np.ndarray, s: np.ndarray, steps: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        status, where = check_inputs(xi, s, self.n_states, steps, pos, vel)
        if status != OK:
            self._raise(status, where, (xi, s, steps))
        n = len(s)
        yc = self._Ys[s]
        idx, qvs, tvs = self._via_rows(s, steps, pos, vel)
        tit = self._Tinv.T
        for i, qv, tv in zip(idx, qvs, tvs):
            qz = tit @ qv @ self._Tinv
            yc[i, :, :6] = 0.5 * (qz + qz.T)
            yc[i, :, 6] = tit @ (qv @ tv)
        buf = self._band(n)
        jbuf = buf["J"]
        rh, mv, posv = self._Rh, self._Mv, lapack.dposv
        self._last = None
        y = yc[n - 1]
        for r in range(n - 1, -1, -1):
            # y = [P_{r+1} | q_{r+1}] in z coordinates; J = (P22 + R/h^2)^-1 [P21 P22 q2].
            _, jr, info = posv(y[3:, 3:6] + rh, y[3:])
            if info != 0:
                raise SafeShieldError(
                    f"MPC: B^T P B + R not positive definite at step {r} "
                    f"(LAPACK info {info}); check R and the covariances"
                )
            jbuf[r] = jr
            if r:
                y = yc[r - 1] + (mv @ (y - y[:, 3:6] @ jr).ravel()).reshape(6, 7)
        # Forward pass: z_{r+1} = A z_r + [0; dv_r], dv_r = Jq_r - JP_r A z_r, solved at once as
        # the block-bidiagonal system (banded triangular).
        jpa = jbuf[:, :, :6] @ self.A  # (n, 3, 6)
        z0 = self._T @ xi
        rhs = np.zeros((n, 6))
        rhs[:, 3:] = jbuf[:, :, 6]
        acl0 = self.A.copy()
        acl0[3:] -= jpa[0]
        rhs[0] += acl0 @ z0
        ab = buf["ab"]
        if n > 1:
            neg_acl = np.broadcast_to(-self.A, (n - 1, 6, 6)).copy()
            neg_acl[:, 3:] += jpa[1:]
            ab[buf["rows"], buf["cols"]] = neg_acl.ravel()
        z, info = lapack.dtbtrs(ab, rhs.reshape(-1, 1), uplo="L")
        if info != 0:
            raise SafeShieldError(f"MPC: forward pass failed (LAPACK info {info})")
        zz = np.empty((n + 1, 6))
        zz[0] = z0
        zz[1:] = z.reshape(n, 6)
        traj = zz @ self._Tinv.T
        inputs = np.diff(traj[:, 3:], axis=0) / self.dt
        # The solution in the kernel's layout, for the inherited gains().
        work = np.empty((n, 28))
        work[:, :21] = jbuf.reshape(n, 21)
        work[:, 21:27] = self.means[s]
        work[idx, 21:27] = tvs
        self._last = work
        return inputs[0].copy(), traj, inputs


__all__ = ["LapackTrackingMPC"]
