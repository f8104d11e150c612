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
the derivation gives ``xi^_{r+1}``); [`TrackingMPC.gains`][policies.mpc.TrackingMPC.gains] returns
``K_r`` and ``f_r``.

Speed: the recursion runs in coordinates ``z = [x - dt/2 xdot, xdot]`` where ``B = [0, dt I]``
and ``A`` is unchanged, so each step needs one 3x3 SPD solve and a few products with A's
identity blocks; per-state costs ``[Q_z | Q_z z^]`` are precomputed once. Backward and forward
pass run in one compiled kernel (``policies.mpc_kernels.riccati_kernel``; plain Python
without numba) with the 3x3 Cholesky factorisation, ``A^T P A`` and the symmetrisation of ``P``
written out, into scratch kept per horizon length. The previous implementation (LAPACK ``posv``
per step and a banded triangular forward solve) is kept as ``tests/agents/mpc_reference.py``, the
reference the kernel is tested against. A block-diagonal-per-axis shortcut is not available:
``Sigma^{-1}`` couples the axes.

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
from scipy.linalg import solve_triangular

from policies.mpc_kernels import (
    _TGT,
    BAD_POS,
    BAD_SEQ,
    BAD_STEP,
    BAD_VEL,
    BAD_XI,
    NOT_PD,
    OK,
    TWICE,
    check_inputs,
    gains_kernel,
    riccati_kernel,
)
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
        # The kernel's arrays (layouts above riccati_kernel).
        self._model = np.concatenate([self._Ys, means[:, :, None]], axis=2)
        self._prm = np.concatenate([[c_x, c_xdot, h], self._Rh.ravel()])
        self._work: dict[int, np.ndarray] = {}  # per horizon length, reused
        self._no_steps = np.zeros(0, np.int64)
        self._no_pos = np.zeros((0, 3))
        self._last: np.ndarray | None = None

    @classmethod
    def from_hsmm(cls, hsmm: Any, **kwargs: Any) -> TrackingMPC:
        """Build from a fitted [`policies.hsmm.HSMM`][] (its means and covariances)."""
        return cls(hsmm.means_, hsmm.covariances_, **kwargs)

    @property
    def n_states(self) -> int:
        """Number of HSMM states K."""
        return int(self.means.shape[0])

    # --- weights -----------------------------------------------------------------------------

    @property
    def c_x(self) -> float:
        """Via-point position weight (may be changed between solves)."""
        return float(self._prm[0])

    @c_x.setter
    def c_x(self, value: float) -> None:
        require(math.isfinite(value) and value >= 0, "c_x", f"must be >= 0, got {value}")
        self._prm[0] = value

    @property
    def c_xdot(self) -> float:
        """Via-point velocity weight (may be changed between solves)."""
        return float(self._prm[1])

    @c_xdot.setter
    def c_xdot(self, value: float) -> None:
        require(math.isfinite(value) and value >= 0, "c_xdot", f"must be >= 0, got {value}")
        self._prm[1] = value

    # --- input checks ------------------------------------------------------------------------

    def _arrays(
        self, xi: Any, seq: Any, steps: Any, positions: Any, velocities: Any
    ) -> tuple[np.ndarray, ...]:
        """Inputs as the kernel's arrays; shapes and dtypes checked here, values by the kernel
        (``check_inputs``)."""
        x = np.asarray(xi, dtype=float)
        if x.shape != (6,):
            raise SafeShieldError(f"xi: expected 6 finite numbers [x, xdot], got {xi!r}")
        s = np.asarray(seq)
        if s.ndim != 1 or s.size < 1 or s.dtype.kind not in "iu":
            raise SafeShieldError(f"seq: expected a non-empty 1-D integer array, got {seq!r}")
        if steps is None:
            return x, s, self._no_steps, self._no_pos, self._no_pos
        st = np.asarray(steps)
        if st.ndim != 1 or (st.size and st.dtype.kind not in "iu"):
            raise SafeShieldError(f"via_steps: expected a 1-D integer array, got {steps!r}")
        m = st.size
        p = np.asarray(positions, dtype=float)
        if p.shape != (m, 3):
            raise SafeShieldError(f"via_positions: shape {p.shape}, expected ({m}, 3)")
        v = self._no_pos if velocities is None else np.asarray(velocities, dtype=float)
        if velocities is not None and v.shape != (m, 3):
            raise SafeShieldError(f"via_velocities: shape {v.shape}, expected ({m}, 3)")
        return x, s, st.astype(np.int64, copy=False), p, v

    def _raise(self, status: int, where: int, args: tuple[np.ndarray, ...]) -> None:
        """The error of a kernel status (see ``check_inputs``)."""
        x, s, steps = args[:3]
        n = len(s)
        step = steps[where] if status in (BAD_STEP, TWICE, BAD_POS, BAD_VEL) else None
        msg = {
            BAD_XI: f"xi: expected 6 finite numbers [x, xdot], got {x!r}",
            BAD_SEQ: f"seq: states must be in 0..{self.n_states - 1}, got {s[where]} at {where}",
            BAD_STEP: f"via_points: step {step} must be an integer in 1..{n}",
            TWICE: f"via_points: step {step} given twice",
            BAD_POS: f"via_points[{step}]: position must be 3 finite numbers",
            BAD_VEL: f"via_points[{step}]: velocity must be 3 finite numbers (or 3 NaN: none)",
            NOT_PD: f"MPC: B^T P B + R not positive definite at step {where}; "
            "check R and the covariances",
        }[status]
        raise SafeShieldError(msg)

    def _checked(self, *args: Any) -> tuple[np.ndarray, ...]:
        """``_arrays`` with every value checked (the paths without the solve kernel)."""
        arr = self._arrays(*args)
        status, where = check_inputs(arr[0], arr[1], self.n_states, *arr[2:])
        if status != OK:
            self._raise(status, where, arr)
        return arr

    def _via_arrays(
        self, via_points: ViaPoints | None
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """``{h: (position, velocity or None)}`` as the arrays of
        [`solve_arrays`][policies.mpc.TrackingMPC.solve_arrays]."""
        if not via_points:
            return None, None, None
        m = len(via_points)
        steps = np.empty(m, np.int64)
        pos = np.empty((m, 3))
        vel = None
        for j, (step, val) in enumerate(via_points.items()):
            if not isinstance(step, (int, np.integer)) or isinstance(step, bool):
                raise SafeShieldError(f"via_points: step {step!r} must be an integer")
            try:
                p, v = val
            except (TypeError, ValueError):
                raise SafeShieldError(
                    f"via_points[{step}]: expected (position, velocity or None)"
                ) from None
            steps[j] = step
            p = np.asarray(p, float)
            if p.shape != (3,):
                raise SafeShieldError(f"via_points[{step}]: position must be 3 finite numbers")
            pos[j] = p
            if v is not None:
                v = np.asarray(v, float)
                if v.shape != (3,) or not np.all(np.isfinite(v)):
                    raise SafeShieldError(f"via_points[{step}]: velocity must be 3 finite numbers")
                if vel is None:
                    vel = np.full((m, 3), np.nan)
                vel[j] = v
        return steps, pos, vel

    # --- cost terms --------------------------------------------------------------------------

    def _via_rows(
        self, seq: np.ndarray, steps: np.ndarray, positions: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Checked via-points as indices ``steps - 1``, weights ``Q (M, 6, 6)`` and targets
        ``(M, 6)`` (the state's mean velocity, weight 0, where no velocity is given)."""
        idx = steps - 1
        target = self.means[seq[idx]]
        target[:, :3] = positions
        has_v = np.zeros(len(idx), bool)
        if len(velocities):
            has_v = ~np.isnan(velocities[:, 0])
            target[has_v, 3:] = velocities[has_v]
        w = np.empty((len(idx), 6))
        w[:, :3] = self.c_x
        w[:, 3:] = np.where(has_v, self.c_xdot, 0.0)[:, None]
        return idx, w[:, :, None] * np.eye(6), target

    def targets(
        self, seq: Sequence[int], via_points: ViaPoints | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cost targets ``xi^ (N, 6)`` and weights ``Q (N, 6, 6)`` of states ``xi_1..xi_N``."""
        _, s, *via = self._checked(np.zeros(6), seq, *self._via_arrays(via_points))
        idx, qv, tv = self._via_rows(s, *via)
        xh = self.means[s]
        q = self.precisions[s]
        xh[idx], q[idx] = tv, qv
        return xh, q

    def cost(
        self,
        xi: np.ndarray,
        inputs: np.ndarray,
        seq: Sequence[int],
        via_points: ViaPoints | None = None,
    ) -> float:
        """The MPC cost ``J`` of applying ``inputs (N, 3)`` from ``xi``."""
        xi, s, *_ = self._checked(xi, seq, None, None, None)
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

        See Also
        --------
        solve_arrays : the same with the via-points as arrays (no mapping to convert).
        """
        return self.solve_arrays(xi, seq, *self._via_arrays(via_points))

    def solve_arrays(
        self,
        xi: np.ndarray,
        seq: np.ndarray,
        via_steps: np.ndarray | None = None,
        via_positions: np.ndarray | None = None,
        via_velocities: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """[`solve`][policies.mpc.TrackingMPC.solve] with the via-points as arrays: the policy's
        per-step call.

        Parameters
        ----------
        xi : array (6,)
            Current state ``[x, xdot]``.
        seq : int array (N,)
            HSMM state of each predicted state ``xi_1..xi_N``.
        via_steps : int array (M,), optional
            Distinct steps ``h`` in ``1..N`` (None: no via-points).
        via_positions : array (M, 3)
            Position target of each.
        via_velocities : array (M, 3), optional
            Velocity target of each (weight ``c_xdot``); a row of NaN, or None for all, means
            none (weight 0).

        Returns
        -------
        u0, traj, inputs
            As in [`solve`][policies.mpc.TrackingMPC.solve].
        """
        args = self._arrays(xi, seq, via_steps, via_positions, via_velocities)
        return self._solve(*args)

    def _solve(
        self, xi: np.ndarray, s: np.ndarray, steps: np.ndarray, pos: np.ndarray, vel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kernel call on the arrays of ``_arrays``."""
        n = len(s)
        work = self._work.get(n)
        if work is None:
            work = self._work[n] = np.empty((n, 28))
        traj = np.empty((n + 1, 6))
        inputs = np.empty((n, 3))
        self._last = None  # the scratch is overwritten even if the solve fails
        status, where = riccati_kernel(
            xi, s, self._model, self._prm, steps, pos, vel, work, traj, inputs
        )
        if status != OK:
            self._raise(status, where, (xi, s, steps))
        self._last = work
        return inputs[0].copy(), traj, inputs

    def gains(self) -> Gains:
        """Feedback gains ``K_r``, feedforward ``f_r`` (paper form) of the last solve."""
        if self._last is None:
            raise SafeShieldError("gains(): call solve() first")
        work = self._last
        n = len(work)
        K, f, k = np.empty((n, 3, 6)), np.empty((n, 3)), np.empty((n, 3))
        gains_kernel(work, self.dt, K, f, k)
        xh = work[:, _TGT : _TGT + 6]
        return Gains(K, f, k, np.concatenate([xh[:1], xh]))
