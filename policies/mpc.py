"""Unconstrained tracking MPC by backward Riccati recursion (paper Sec. III-D).

The end effector is the double integrator ``xi = [x, xdot]``, ``xi_{r+1} = A xi_r + B u_r`` with
``A = [[I, dt I], [0, I]]``, ``B = [[dt^2/2 I], [dt I]]``. Over a horizon of N steps the cost is

    J = sum_{r=1}^{N} (xi_r - xi^_r)^T Q_r (xi_r - xi^_r) + sum_{r=0}^{N-1} u_r^T R u_r

with ``xi^_r = mu_{s_r}``, ``Q_r = Sigma_{s_r}^{-1}`` from the HSMM's predicted state sequence
``s``, except at via-point steps h where ``xi^_h = p_h`` and ``Q_h = diag(c_x I, c_xdot I)`` (the
paper replaces the state's precision there). The cost on the current state ``xi_0`` is a constant
and is left out, so the paper's horizon of ``N_p + 1`` states is ``xi_0 .. xi_N`` here.

Backward recursion, in the value-function form ``V_r(xi) = xi^T P_r xi - 2 q_r^T xi``: terminal
``P_N = Q_N, q_N = Q_N xi^_N`` (the paper's ``P_{N+1} = Q_{N+1}, d_{N+1} = 0``), then

    u_r = -(B^T P B + R)^{-1} B^T (P A xi_r - q),          (P, q = P_{r+1}, q_{r+1})
    P_r = Q_r + A^T P (A - B K_r),   q_r = Q_r xi^_r + (A - B K_r)^T q.

It equals the paper's ``u_r = K_r (xi^_r - xi_r) + f_r`` with ``K_r = (B^T P B + R)^{-1} B^T P A``
and ``f_r = -(B^T P B + R)^{-1} B^T (P (A xi^_r - xi^_{r+1}) + d_{r+1})``, ``d`` being the
linear term of the value function in the error ``xi - xi^`` (the paper typesets ``xi^_r`` where
the derivation gives ``xi^_{r+1}``); :meth:`TrackingMPC.gains` returns ``K_r`` and ``f_r``.

Speed: the recursion runs in coordinates ``z = [x - dt/2 xdot, xdot]`` where ``B = [0, dt I]``
and ``A`` is unchanged, so each step needs one 3x3 SPD solve (LAPACK ``posv``) and two small
products; per-state costs ``[Q_z | Q_z z^]`` and the map ``Y -> A^T Y blkdiag(A, 1)`` (with the
symmetrisation of ``P`` folded in) are precomputed, and the forward pass is one banded triangular
solve. A block-diagonal-per-axis shortcut is not available: ``Sigma^{-1}`` couples the axes.

Units: in SI, ``Sigma^{-1}`` of a letter's states is ~1e4 per m^2 on position, so a via-point
replacing it at one step with the paper's ``c_x = 2e-3`` moves the plan no more than ``c_x = 0``
(measured: 27.9 mm from a point 30 mm off the plan at c_x in 0..1e3, 9 mm at 1e6); the paper's
numbers were presumably in other units (Leap Motion: mm), where the same weights mean
``c_x = 2e3`` and ``R = 1e-2`` in SI.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import lapack, solve_triangular

from safeshield_env.config import require
from safeshield_env.errors import SafeShieldError

#: Default control period (s).
DT: float = 1.0 / 60.0

ViaPoints = Mapping[int, tuple[Sequence[float], Sequence[float] | None]]


class Gains(NamedTuple):
    """Feedback form of the last solution: ``u_r = K[r] (xi^_r - xi_r) + f[r] = k[r] - K[r] xi_r``.

    ``targets[r]`` is ``xi^_r`` (``targets[0] = targets[1]``: the current state has no cost).
    """

    K: np.ndarray  # (N, 3, 6)
    f: np.ndarray  # (N, 3)
    k: np.ndarray  # (N, 3)
    targets: np.ndarray  # (N + 1, 6)


def double_integrator(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``A (6, 6)``, ``B (6, 3)`` of the task-space double integrator with period ``dt``."""
    eye = np.eye(3)
    a = np.block([[eye, dt * eye], [np.zeros((3, 3)), eye]])
    b = np.vstack([0.5 * dt * dt * eye, dt * eye])
    return a, b


def _precision(cov: np.ndarray) -> np.ndarray:
    """Inverse of an SPD matrix through its Cholesky factor, symmetrised."""
    L = np.linalg.cholesky(cov)
    li = solve_triangular(L, np.eye(len(cov)), lower=True)
    p = li.T @ li
    return 0.5 * (p + p.T)


class TrackingMPC:
    """Riccati tracking MPC over the HSMM's state sequence.

    Parameters
    ----------
    means : array (K, 6)
        State means ``mu_i`` (``[x, xdot]``).
    covariances : array (K, 6, 6)
        State covariances ``Sigma_i``; their precisions are computed once here.
    dt : float
        Control period (s).
    R : float or array (3, 3)
        Input cost (SPD); a number means ``R * I``.
    c_x, c_xdot : float
        Via-point position and velocity weights.

    Notes
    -----
    Per step: ``u0, traj, inputs = mpc.solve(xi, hsmm.predict(N), via_points)`` with
    ``via_points = {h: (position, velocity or None)}``, ``h`` in ``1..N`` indexing ``traj``.
    """

    def __init__(
        self,
        means: np.ndarray,
        covariances: np.ndarray,
        *,
        dt: float = DT,
        R: float | np.ndarray = 1e-8,
        c_x: float = 2e-3,
        c_xdot: float = 0.0,
    ) -> None:
        means = np.asarray(means, float)
        covs = np.asarray(covariances, float)
        require(
            means.ndim == 2 and means.shape[1] == 6 and np.all(np.isfinite(means)),
            "means",
            f"must be a finite (K, 6) array, got shape {means.shape}",
        )
        k = means.shape[0]
        require(
            covs.shape == (k, 6, 6) and np.all(np.isfinite(covs)),
            "covariances",
            f"must be a finite ({k}, 6, 6) array, got shape {covs.shape}",
        )
        require(math.isfinite(dt) and dt > 0, "dt", f"must be > 0, got {dt}")
        r_mat = np.asarray(R, float)
        r_mat = r_mat * np.eye(3) if r_mat.ndim == 0 else r_mat
        require(
            r_mat.shape == (3, 3) and np.all(np.isfinite(r_mat)),
            "R",
            f"must be a number or a (3, 3) matrix, got {np.shape(R)}",
        )
        r_mat = 0.5 * (r_mat + r_mat.T)
        require(bool(np.all(np.linalg.eigvalsh(r_mat) > 0)), "R", "must be positive definite")
        require(math.isfinite(c_x) and c_x >= 0, "c_x", f"must be >= 0, got {c_x}")
        require(math.isfinite(c_xdot) and c_xdot >= 0, "c_xdot", f"must be >= 0, got {c_xdot}")
        try:
            prec = np.stack([_precision(0.5 * (c + c.T)) for c in covs])
        except np.linalg.LinAlgError:
            raise SafeShieldError("covariances: not all positive definite") from None
        self.means = means
        self.precisions = prec
        self.dt = float(dt)
        self.R = r_mat
        self.c_x = float(c_x)
        self.c_xdot = float(c_xdot)
        self.A, self.B = double_integrator(self.dt)
        h = self.dt
        eye = np.eye(3)
        zero = np.zeros((3, 3))
        # z = T xi makes B = [0; h I] and leaves A unchanged.
        self._T = np.block([[eye, -0.5 * h * eye], [zero, eye]])
        self._Tinv = np.block([[eye, 0.5 * h * eye], [zero, eye]])
        # Per state: [Q_z | Q_z z^] with Q_z = T^-T Q T^-1, Q_z z^ = T^-T Q xi^.
        tit = self._Tinv.T
        qz = tit @ prec @ self._Tinv
        qz = 0.5 * (qz + np.swapaxes(qz, 1, 2))
        lin = np.einsum("ij,kjl,kl->ki", tit, prec, means)
        self._Ys = np.concatenate([qz, lin[:, :, None]], axis=2)  # (K, 6, 7)
        self._Rh = self.R / (h * h)
        # vec(A^T Y blkdiag(A, 1)) for a row-major (6, 7) Y, with the P block symmetrised.
        a7 = np.eye(7)
        a7[:6, :6] = self.A
        mv = np.kron(self.A.T, a7.T)
        perm = np.arange(42).reshape(6, 7)
        swap = perm.copy()
        swap[:, :6] = perm[:, :6].T
        self._Mv = 0.5 * (mv + mv[swap.ravel()])
        self._buffers: dict[int, dict[str, np.ndarray]] = {}
        self._last: dict[str, Any] | None = None

    @classmethod
    def from_hsmm(cls, hsmm: Any, **kwargs: Any) -> TrackingMPC:
        """Build from a fitted :class:`policies.hsmm.HSMM` (its means and covariances)."""
        return cls(hsmm.means, hsmm.covariances, **kwargs)

    @property
    def n_states(self) -> int:
        """Number of HSMM states K."""
        return int(self.means.shape[0])

    # --- cost terms --------------------------------------------------------------------------

    def _check(self, xi: np.ndarray, seq: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (6,) or not np.all(np.isfinite(xi)):
            raise SafeShieldError(f"xi: expected 6 finite numbers [x, xdot], got {xi!r}")
        s = np.asarray(seq)
        if s.ndim != 1 or s.size < 1 or not np.issubdtype(s.dtype, np.integer):
            raise SafeShieldError(f"seq: expected a non-empty 1-D integer array, got {seq!r}")
        if s.min() < 0 or s.max() >= self.n_states:
            raise SafeShieldError(
                f"seq: states must be in 0..{self.n_states - 1}, got {s.min()}..{s.max()}"
            )
        return xi, s.astype(np.intp, copy=False)

    def _via(
        self, via_points: ViaPoints | None, seq: np.ndarray
    ) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Validated via-points as ``(index, Q (6, 6), target (6,))``, index = step - 1."""
        if not via_points:
            return []
        out = []
        n = len(seq)
        for step, val in via_points.items():
            is_int = isinstance(step, (int, np.integer)) and not isinstance(step, bool)
            if not is_int or not 1 <= step <= n:
                raise SafeShieldError(f"via_points: step {step!r} must be an integer in 1..{n}")
            try:
                pos, vel = val
            except (TypeError, ValueError):
                raise SafeShieldError(
                    f"via_points[{step}]: expected (position, velocity or None)"
                ) from None
            p = np.asarray(pos, float)
            if p.shape != (3,) or not np.all(np.isfinite(p)):
                raise SafeShieldError(f"via_points[{step}]: position must be 3 finite numbers")
            if vel is None:
                v, cv = self.means[seq[step - 1], 3:], 0.0
            else:
                v, cv = np.asarray(vel, float), self.c_xdot
                if v.shape != (3,) or not np.all(np.isfinite(v)):
                    raise SafeShieldError(f"via_points[{step}]: velocity must be 3 finite numbers")
            q = np.diag([self.c_x] * 3 + [cv] * 3)
            out.append((int(step) - 1, q, np.concatenate([p, v])))
        return out

    def targets(
        self, seq: Sequence[int], via_points: ViaPoints | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cost targets ``xi^ (N, 6)`` and weights ``Q (N, 6, 6)`` of states ``xi_1..xi_N``."""
        _, s = self._check(np.zeros(6), seq)
        xh = self.means[s].copy()
        q = self.precisions[s].copy()
        for i, qv, tv in self._via(via_points, s):
            xh[i], q[i] = tv, qv
        return xh, q

    def cost(
        self,
        xi: np.ndarray,
        inputs: np.ndarray,
        seq: Sequence[int],
        via_points: ViaPoints | None = None,
    ) -> float:
        """The MPC cost ``J`` of applying ``inputs (N, 3)`` from ``xi``."""
        xi, s = self._check(xi, seq)
        u = np.asarray(inputs, float)
        if u.shape != (len(s), 3):
            raise SafeShieldError(f"inputs: shape {u.shape}, expected ({len(s)}, 3)")
        xh, q = self.targets(s, via_points)
        traj = self.rollout(xi, u)
        e = traj[1:] - xh
        return float(np.einsum("ni,nij,nj->", e, q, e) + np.einsum("ni,ij,nj->", u, self.R, u))

    def rollout(self, xi: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """States ``(N + 1, 6)`` of the double integrator from ``xi`` under ``inputs (N, 3)``."""
        x = np.empty((len(inputs) + 1, 6))
        x[0] = xi
        for r, u in enumerate(np.asarray(inputs, float)):
            x[r + 1] = self.A @ x[r] + self.B @ u
        return x

    # --- solve -------------------------------------------------------------------------------

    def _buf(self, n: int) -> dict[str, np.ndarray]:
        b = self._buffers.get(n)
        if b is None:
            # Banded storage (lower, kd = 11) of the block-bidiagonal forward system
            # z_{r+1} - Acl_r z_r = b_r; the diagonal is 1, the sub-diagonal blocks are -Acl_r.
            ab = np.zeros((12, 6 * n), order="F")
            ab[0] = 1.0
            rr, aa, bb = np.meshgrid(np.arange(1, n), np.arange(6), np.arange(6), indexing="ij")
            rows = (6 + aa - bb).ravel()
            cols = (6 * (rr - 1) + bb).ravel()
            b = {"J": np.empty((n, 3, 7)), "ab": ab, "rows": rows, "cols": cols}
            self._buffers[n] = b
        return b

    def solve(
        self,
        xi: np.ndarray,
        seq: Sequence[int],
        via_points: ViaPoints | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Optimal inputs and predicted states over the horizon ``N = len(seq)``.

        Parameters
        ----------
        xi : array (6,)
            Current state ``[x, xdot]``.
        seq : int array (N,)
            HSMM state of each predicted state ``xi_1..xi_N`` (``hsmm.predict(N)``).
        via_points : mapping, optional
            ``{h: (position (3,), velocity (3,) or None)}``, ``h`` in ``1..N``: at ``xi_h`` the
            state's precision is replaced by ``diag(c_x I, c_xdot I)`` (velocity weight 0 when
            the velocity is None).

        Returns
        -------
        u0 : ndarray (3,)
            First input (acceleration, m/s^2).
        traj : ndarray (N + 1, 6)
            Predicted states, ``traj[0] = xi``.
        inputs : ndarray (N, 3)
            Predicted inputs, ``inputs[0] = u0``.
        """
        xi, s = self._check(xi, seq)
        n = len(s)
        yc = self._Ys[s]
        vias = self._via(via_points, s)
        tit = self._Tinv.T
        for i, qv, tv in vias:
            qz = tit @ qv @ self._Tinv
            yc[i, :, :6] = 0.5 * (qz + qz.T)
            yc[i, :, 6] = tit @ (qv @ tv)
        buf = self._buf(n)
        jbuf = buf["J"]
        rh, mv, posv = self._Rh, self._Mv, lapack.dposv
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
        self._last = {"seq": s, "vias": vias, "jpa": jpa, "jq": jbuf[:, :, 6].copy()}
        return inputs[0].copy(), traj, inputs

    def gains(self) -> Gains:
        """Feedback gains ``K_r``, feedforward ``f_r`` (paper form) of the last :meth:`solve`."""
        if self._last is None:
            raise SafeShieldError("gains(): call solve() first")
        last = self._last
        h = self.dt
        k_mat = (last["jpa"] / h) @ self._T  # u = -(JP A / h) z + Jq / h, z = T xi
        k_vec = last["jq"] / h
        xh = self.means[last["seq"]].copy()
        for i, _, tv in last["vias"]:
            xh[i] = tv
        targets = np.concatenate([xh[:1], xh])
        f = k_vec - np.einsum("nij,nj->ni", k_mat, targets[:-1])
        return Gains(k_mat, f, k_vec, targets)
