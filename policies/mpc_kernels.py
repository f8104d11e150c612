"""Compiled kernels of the tracking MPC ([`policies.mpc.TrackingMPC`][]): the Riccati solve
and the feedback gains (numba; plain Python without numba). The numerical method is described in
``policies.mpc``; the LAPACK reference they are tested against is
``tests/agents/mpc_reference.py``.
"""

from __future__ import annotations

import math

import numpy as np

from safeshield_env.jit import jit

# Kernel arguments are few plain arrays: numba's dispatcher costs ~0.2 us per argument (more on
# a busy machine), as much as a tenth of the whole solve. Layouts:
#   model (K, 6, 8): per state [Q_z | Q_z z^ | mu] (z coordinates, see the module docstring)
#   prm (12,): [c_x, c_xdot, dt, (R / dt^2) row-major (9)]
#   work (N, 28): row r = [J_r (3, 7) row-major | xi^_{r+1} (6) | via-point row or -1]
# with J_r = (P22 + R/h^2)^-1 [P21 P22 q2] of step r.

#: Input status codes of ``check_inputs`` and ``riccati_kernel``.
OK, BAD_XI, BAD_SEQ, BAD_STEP, TWICE, BAD_POS, BAD_VEL, NOT_PD = range(8)
_TGT, _SLOT = 21, 27  # column offsets in ``work``


@jit
def check_inputs(xi, seq, n_states, via_idx, via_pos, via_vel):
    """``(status, index)`` of the first bad input (status ``OK`` when all are valid):
    ``xi`` finite, ``seq`` in ``0..K-1``, via-point steps in ``1..N`` and distinct, positions
    finite, velocity rows all finite or all NaN (no velocity target); ``via_vel`` may have no
    rows (no velocities at all)."""
    for i in range(6):
        if not math.isfinite(xi[i]):
            return BAD_XI, i
    n = seq.shape[0]
    for r in range(n):
        if seq[r] < 0 or seq[r] >= n_states:
            return BAD_SEQ, r
    for j in range(via_idx.shape[0]):
        if via_idx[j] < 1 or via_idx[j] > n:
            return BAD_STEP, j
        for i in range(j):
            if via_idx[i] == via_idx[j]:
                return TWICE, j
        for i in range(3):
            if not math.isfinite(via_pos[j, i]):
                return BAD_POS, j
        if via_vel.shape[0]:
            nan = 0
            for i in range(3):
                if math.isnan(via_vel[j, i]):
                    nan += 1
                elif not math.isfinite(via_vel[j, i]):
                    return BAD_VEL, j
            if 0 < nan < 3:
                return BAD_VEL, j
    return OK, 0


@jit
def _add_stage_cost(y, r, seq, model, work, via_pos, via_vel, prm):
    """``y += [Q_z | Q_z z^]`` of predicted state ``xi_{r+1}``: the state's precomputed block,
    or at a via-point ``T^-T diag(c_x I, c_v I) T^-1`` and ``T^-T Q [p, v]`` written out
    (``T^-1 = [[I, h/2 I], [0, I]]``; ``c_v = 0`` when the via-point has no velocity)."""
    j = int(work[r, _SLOT])
    if j < 0:
        yr = model[seq[r]]
        for i in range(6):
            for c in range(7):
                y[i, c] += yr[i, c]
        return
    c_x, hh = prm[0], 0.5 * prm[2]
    has_v = via_vel.shape[0] > 0 and not math.isnan(via_vel[j, 0])
    cv = prm[1] if has_v else 0.0
    cxh = c_x * hh
    for i in range(3):
        p = via_pos[j, i]
        y[i, i] += c_x
        y[i, 3 + i] += cxh
        y[3 + i, i] += cxh
        y[3 + i, 3 + i] += cxh * hh + cv
        y[i, 6] += c_x * p
        y[3 + i, 6] += cxh * p + (cv * via_vel[j, i] if has_v else 0.0)


@jit
def riccati_kernel(xi, seq, model, prm, via_idx, via_pos, via_vel, work, traj, inputs):  # noqa: C901
    """Backward Riccati recursion and forward pass of ``TrackingMPC.solve_arrays``.

    ``xi (6,)``, ``seq (N,)`` states, ``model``, ``prm`` and ``work`` as laid out above;
    via-points ``via_idx (M,)`` (steps), ``via_pos (M, 3)``, ``via_vel (M, 3)`` or ``(0, 3)``.
    Writes ``work`` and the outputs ``traj (N + 1, 6)``, ``inputs (N, 3)``. Returns ``(status,
    index)``: ``check_inputs``'s, or ``(NOT_PD, r)`` when ``B^T P B + R`` is not positive
    definite at step r (outputs invalid then).
    """
    status, where = check_inputs(xi, seq, model.shape[0], via_idx, via_pos, via_vel)
    if status != OK:
        return status, where
    n = seq.shape[0]
    h = prm[2]
    for r in range(n):
        work[r, _SLOT] = -1.0
        for i in range(6):
            work[r, _TGT + i] = model[seq[r], i, 7]
    for j in range(via_idx.shape[0]):
        r = via_idx[j] - 1
        work[r, _SLOT] = j
        for i in range(3):
            work[r, _TGT + i] = via_pos[j, i]
        if via_vel.shape[0] and not math.isnan(via_vel[j, 0]):
            for i in range(3):
                work[r, _TGT + 3 + i] = via_vel[j, i]
    y = np.zeros((6, 7))  # [P_{r+1} | q_{r+1}]
    m = np.empty((6, 7))
    w = np.empty((3, 7))
    _add_stage_cost(y, n - 1, seq, model, work, via_pos, via_vel, prm)
    for r in range(n - 1, -1, -1):
        # J_r = S^-1 y[3:], S = P22 + R/h^2 = L L^T (S is symmetric: so is P).
        s00 = y[3, 3] + prm[3]
        if not s00 > 0.0:
            return NOT_PD, r
        i00 = 1.0 / math.sqrt(s00)  # reciprocals: divisions dominate a step otherwise
        l10 = (y[4, 3] + prm[6]) * i00
        l20 = (y[5, 3] + prm[9]) * i00
        d1 = y[4, 4] + prm[7] - l10 * l10
        if not d1 > 0.0:
            return NOT_PD, r
        i11 = 1.0 / math.sqrt(d1)
        l21 = (y[5, 4] + prm[10] - l20 * l10) * i11
        d2 = y[5, 5] + prm[11] - l20 * l20 - l21 * l21
        if not d2 > 0.0:
            return NOT_PD, r
        i22 = 1.0 / math.sqrt(d2)
        jr = work[r]
        for c in range(7):  # W = L^-1 y[3:], J_r = L^-T W
            w0 = y[3, c] * i00
            w1 = (y[4, c] - l10 * w0) * i11
            w2 = (y[5, c] - l20 * w0 - l21 * w1) * i22
            w[0, c], w[1, c], w[2, c] = w0, w1, w2
            x2 = w2 * i22
            x1 = (w1 - l21 * x2) * i11
            jr[c] = (w0 - l10 * x1 - l20 * x2) * i00
            jr[7 + c] = x1
            jr[14 + c] = x2
        if r == 0:
            break
        # m = y - y[:, 3:6] J_r = y - W^T W: [P - P B (.)^-1 B^T P | q - ...], its P block
        # symmetric by form; then y = [A^T m_P A | A^T m_q] plus the stage cost of xi_r.
        for i in range(6):
            for c in range(i, 7):
                v = y[i, c] - (w[0, i] * w[0, c] + w[1, i] * w[1, c] + w[2, i] * w[2, c])
                m[i, c] = v
                if c < 6:
                    m[c, i] = v
        for i in range(3):
            for k in range(3):
                s11, s12, s21 = m[i, k], m[i, 3 + k], m[3 + i, k]
                y[i, k] = s11
                y[i, 3 + k] = h * s11 + s12
                y[3 + i, k] = h * s11 + s21
                y[3 + i, 3 + k] = h * h * s11 + h * (s12 + s21) + m[3 + i, 3 + k]  # symmetric
            y[i, 6] = m[i, 6]
            y[3 + i, 6] = h * m[i, 6] + m[3 + i, 6]
        _add_stage_cost(y, r - 1, seq, model, work, via_pos, via_vel, prm)
    # Forward pass: z_{r+1} = A z_r + [0; dv_r], dv_r = Jq_r - JP_r A z_r, u_r = dv_r / h.
    hh = 0.5 * h
    z = np.empty(6)
    for i in range(3):
        z[i] = xi[i] - hh * xi[3 + i]
        z[3 + i] = xi[3 + i]
    for i in range(6):
        traj[0, i] = xi[i]
    for r in range(n):
        jr = work[r]
        for i in range(3):
            z[i] += h * z[3 + i]
        dv0, dv1, dv2 = jr[6], jr[13], jr[20]
        for c in range(6):
            dv0 -= jr[c] * z[c]
            dv1 -= jr[7 + c] * z[c]
            dv2 -= jr[14 + c] * z[c]
        z[3] += dv0
        z[4] += dv1
        z[5] += dv2
        inputs[r, 0], inputs[r, 1], inputs[r, 2] = dv0 / h, dv1 / h, dv2 / h
        for i in range(3):
            traj[r + 1, i] = z[i] + hh * z[3 + i]
            traj[r + 1, 3 + i] = z[3 + i]
    return OK, 0


@jit
def gains_kernel(work, h, K, f, k):
    """Paper-form gains of the solve in ``work``: ``K_r = [JP_x, h/2 JP_x + JP_v] / h``
    (``JP_r A T / h`` written out), ``k_r = Jq_r / h``, ``f_r = k_r - K_r xi^_r`` with
    ``xi^_0 = xi^_1``; into ``K (N, 3, 6)``, ``f (N, 3)``, ``k (N, 3)``."""
    for r in range(K.shape[0]):
        t = work[r - 1 if r else 0, _TGT : _TGT + 6]
        jr = work[r]
        for a in range(3):
            acc = 0.0
            for i in range(3):
                kx = jr[7 * a + i] / h
                kv = (0.5 * h * jr[7 * a + i] + jr[7 * a + 3 + i]) / h
                K[r, a, i] = kx
                K[r, a, 3 + i] = kv
                acc += kx * t[i] + kv * t[3 + i]
            k[r, a] = jr[7 * a + 6] / h
            f[r, a] = k[r, a] - acc
