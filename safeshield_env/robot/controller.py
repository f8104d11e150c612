"""The task-space controller that moves the arm, shared by the env (to execute) and the shield
(to predict): one deterministic numba kernel, no PyBullet.

One control step maps the current joints ``q`` and the commanded EE position at the step's end
``x_cmd`` (with the EE orientation held at ``R_target``) to ``q_next``, by a fixed number of
damped-least-squares iterations, each from the current iterate ``q_c`` (``q_c = q`` first)::

    e     = [x_cmd - p(q_c),  1/2 sum_c R(q_c)[:, c] x R_target[:, c]]     (6-D pose error)
    g     = k_null (q_rest - q_c)                                          (posture pull)
    dq    = J^T (J J^T + lambda^2 I)^-1 e  +  (g - J^T (J J^T + eps I)^-1 J g)
    q_c  <- clip(q_c + dq, lower, upper)

and then, if a joint would move faster than its limit, the whole step ``q_c - q`` is scaled
down to the largest multiple with ``|q_next - q| <= qdot_max dt`` on every joint (the direction
is kept, so a limited arm lags along its path instead of leaving it).

The second term of ``dq`` is the posture pull projected onto the null space of ``J`` (``eps``
tiny, so the projection is exact up to ``eps / sigma^2`` yet bounded at singularities); because
it does not act in the task directions, a fixed point of the iteration tracks ``x_cmd`` exactly
(not up to the damping), and among the poses that do, the posture term keeps the arm's
self-motion at the one nearest ``q_rest``: the arm cannot drift.

How the env uses it (and so the shield predicts it):

- a command at rest (``u = 0`` and ``v = 0``) does not call the controller: ``q`` is held exactly;
- otherwise ``q_next = step(q, x_cmd)`` and the joints move on the straight line from ``q`` to
  ``q_next`` within the step (set at each physics substep);
- ``Controller.rollout`` is the same step applied to a sequence of commands (the plan);
- ``Controller.solve`` repeats the update (one iteration each, steps bounded by
  ``SOLVE_STEP`` instead of the speed limit) to convergence, for placing the arm at reset:
  a reset pose is a fixed point of the step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from safeshield_env.config import require
from safeshield_env.errors import SafeShieldError
from safeshield_env.jit import jit
from safeshield_env.robot.kinematics import ChainArrays, ee_jacobian, ee_pose, fk_frames

#: Largest joint change (rad) per iteration of ``Controller.solve``.
SOLVE_STEP = 0.2
#: Layout of the controller's parameter vector ``ControllerParams.prm``.
PRM_ITERATIONS, PRM_DAMPING2, PRM_NULL_GAIN, PRM_NULL_EPS = range(4)


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of the task-space controller.

    Attributes
    ----------
    dt : float
        Control period (s).
    iterations : int
        DLS iterations per control step (fixed: the shield runs the step for every plan step).
        One tracks the commanded EE to 0.65 mm (Panda; iiwa 1.2 mm) in a 20,000-step random
        run at 1 m/s and 10 m/s^2, two to 0.01 mm (iiwa 1.1 mm, near a corner of its box)
        at twice the cost.
    damping : float
        DLS damping ``lambda`` (m); bounds the step near singularities.
    null_gain : float
        Fraction of the posture error ``q_rest - q`` pulled back per iteration, in the null space.
    null_eps : float
        Regularisation of the null-space projector (m^2); tiny.
    velocity_scale : float
        Joint speed limits are the URDF's velocity limits times this (the robots' own defaults
        are in ``safeshield_env.robot.model.ROBOT_SPECS``).
    """

    dt: float = 1.0 / 60.0
    iterations: int = 1
    damping: float = 0.01
    null_gain: float = 0.2
    null_eps: float = 1e-9
    velocity_scale: float = 1.0

    def __post_init__(self) -> None:
        require(self.dt > 0, "dt", f"must be > 0, got {self.dt}")
        require(self.iterations >= 1, "iterations", f"must be >= 1, got {self.iterations}")
        require(self.damping > 0, "damping", f"must be > 0, got {self.damping}")
        require(0 <= self.null_gain <= 1, "null_gain", f"must be in [0, 1], got {self.null_gain}")
        require(self.null_eps > 0, "null_eps", f"must be > 0, got {self.null_eps}")
        require(
            self.velocity_scale > 0,
            "velocity_scale",
            f"must be > 0, got {self.velocity_scale}",
        )


class ControllerParams(NamedTuple):
    """Everything ``controller_step`` reads besides the joints and the command.

    Attributes
    ----------
    r_target : ndarray, shape (3, 3)
        EE orientation held fixed.
    jp, jr, ja, ee : ndarray
        The chain (``safeshield_env.robot.kinematics.ChainArrays``).
    limits : ndarray, shape (3, n)
        Lower and upper position limits, and the largest joint change per step
        ``qdot_max dt`` (``inf`` for none).
    q_rest : ndarray, shape (n,)
        Posture target.
    prm : ndarray, shape (4,)
        Iterations, damping^2, null-space gain, null-space regularisation
        (indices ``PRM_ITERATIONS`` ...).
    """

    r_target: np.ndarray
    jp: np.ndarray
    jr: np.ndarray
    ja: np.ndarray
    ee: np.ndarray
    limits: np.ndarray
    q_rest: np.ndarray
    prm: np.ndarray


@jit
def _chol_solve(
    a: np.ndarray, shift: float, b: np.ndarray, lo: np.ndarray, inv: np.ndarray, out: np.ndarray
) -> None:
    """``out = (a + shift I)^-1 b`` for a symmetric positive (semi)definite 6x6 ``a`` stored
    row-major in a flat array (Cholesky into the flat scratch ``lo``, reciprocal diagonal in
    ``inv``: divisions are the slow part of so small a solve)."""
    for i in range(6):
        for j in range(i + 1):
            s = a[6 * i + j]
            if i == j:
                s += shift
            for k in range(j):
                s -= lo[6 * i + k] * lo[6 * j + k]
            if i == j:
                d = math.sqrt(s) if s > 0.0 else 1e-150
                lo[6 * i + i] = d
                inv[i] = 1.0 / d
            else:
                lo[6 * i + j] = s * inv[j]
    for i in range(6):  # L y = b
        s = b[i]
        for k in range(i):
            s -= lo[6 * i + k] * out[k]
        out[i] = s * inv[i]
    for i in range(5, -1, -1):  # L^T x = y
        s = out[i]
        for k in range(i + 1, 6):
            s -= lo[6 * k + i] * out[k]
        out[i] = s * inv[i]


@jit
def controller_scratch(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Scratch arrays for ``controller_step`` with ``n`` joints: frames ``(n + 1, 3, 4)``,
    Jacobian ``(6, n)``, EE rotation ``(3, 3)``, flat. The caller allocates them once
    (allocating, or reshaping, inside kernels this small costs as much as the arithmetic)."""
    return np.empty((n + 1, 3, 4)), np.empty((6, n)), np.empty((3, 3)), np.empty(105 + n)


@jit
def controller_step(
    q: np.ndarray,
    x_cmd: np.ndarray,
    params: ControllerParams,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    out: np.ndarray,
) -> None:
    """One control step (module docstring) from joints ``q`` toward the commanded EE position
    ``x_cmd`` into ``out`` (n,). ``scratch``: ``controller_scratch``; on return its frames
    (``scratch[0]``) are those of the last iteration's start (``q`` itself for one iteration
    and ``q`` within its limits). The position limits hold for ``q`` within them."""
    r_target, jp, jr, ja, ee, limits, q_rest, prm = params
    n = q.shape[0]
    iterations = int(prm[PRM_ITERATIONS])
    damping2 = prm[PRM_DAMPING2]
    gain = prm[PRM_NULL_GAIN]
    eps = prm[PRM_NULL_EPS]
    frames, jac, rot, flat = scratch
    pos = flat[0:3]
    jjt = flat[3:39]
    lo = flat[39:75]
    err, jg, y, z, inv = flat[75:81], flat[81:87], flat[87:93], flat[93:99], flat[99:105]
    g = flat[105 : 105 + n]
    for i in range(n):
        out[i] = min(max(q[i], limits[0, i]), limits[1, i])
    for _ in range(iterations):
        fk_frames(out, jp, jr, frames)
        ee_pose(frames, ee, rot, pos)
        ee_jacobian(frames, ja, pos, jac)
        for r in range(3):
            err[r] = x_cmd[r] - pos[r]
        ex, ey, ez = 0.0, 0.0, 0.0
        for c in range(3):
            ax, ay, az = rot[0, c], rot[1, c], rot[2, c]
            bx, by, bz = r_target[0, c], r_target[1, c], r_target[2, c]
            ex += ay * bz - az * by
            ey += az * bx - ax * bz
            ez += ax * by - ay * bx
        err[3], err[4], err[5] = 0.5 * ex, 0.5 * ey, 0.5 * ez
        for k in range(n):
            g[k] = gain * (q_rest[k] - out[k])
        for r in range(6):
            s = 0.0
            for k in range(n):
                s += jac[r, k] * g[k]
            jg[r] = s
            for c in range(r + 1):
                s = 0.0
                for k in range(n):
                    s += jac[r, k] * jac[c, k]
                jjt[6 * r + c] = s
                jjt[6 * c + r] = s
        _chol_solve(jjt, eps, jg, lo, inv, y)
        _chol_solve(jjt, damping2, err, lo, inv, z)
        for k in range(n):
            s = g[k]
            for r in range(6):
                s += jac[r, k] * (z[r] - y[r])
            out[k] = min(max(out[k] + s, limits[0, k]), limits[1, k])
    # Speed limit: scale the whole step (its direction kept, so a limited arm lags along the
    # path instead of leaving it); q and q + dq are within the position limits, so is q + c dq.
    c = 1.0
    for k in range(n):
        dk = abs(out[k] - q[k])
        if dk * c > limits[2, k]:
            c = limits[2, k] / dk
    if c < 1.0:
        for k in range(n):
            out[k] = q[k] + c * (out[k] - q[k])


@jit
def controller_rollout(
    q0: np.ndarray,
    x_cmds: np.ndarray,
    params: ControllerParams,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    out: np.ndarray,
) -> None:
    """``controller_step`` applied to each row of ``x_cmds`` (K, 3) into ``out`` (K, n)."""
    q = q0
    for k in range(x_cmds.shape[0]):
        controller_step(q, x_cmds[k], params, scratch, out[k])
        q = out[k]


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only contiguous float copy (every kernel call then has the same array types)."""
    out = np.array(a, dtype=float, order="C")
    out.flags.writeable = False
    return out


class Controller:
    """Python API of the controller for one chain (what
    [`RobotModel`][safeshield_env.robot.RobotModel] builds).

    Parameters
    ----------
    chain : ChainArrays
        Packed kinematics.
    lower, upper, velocity : ndarray, shape (n,)
        Joint position limits and URDF velocity limits.
    q_rest : ndarray, shape (n,)
        Rest posture (the home pose).
    r_target : ndarray, shape (3, 3)
        EE orientation held fixed.
    config : ControllerConfig
        Gains and limits.
    """

    def __init__(
        self,
        chain: ChainArrays,
        lower: np.ndarray,
        upper: np.ndarray,
        velocity: np.ndarray,
        q_rest: np.ndarray,
        r_target: np.ndarray,
        config: ControllerConfig | None = None,
    ):
        self.config = config or ControllerConfig()
        c = self.config
        self.chain = ChainArrays(*(_frozen(a) for a in chain))
        self.n = n = len(q_rest)
        step = np.asarray(velocity, dtype=float) * c.velocity_scale * c.dt
        #: (3, n): lower, upper, and the largest joint change per step ``qdot_max dt``.
        self.limits = _frozen(np.stack([lower, upper, step]))
        #: (3, n): the same with ``SOLVE_STEP`` instead of the speed limit (for
        #: ``solve``: bounded steps converge from far away, whatever the speed limit).
        self.limits_solve = _frozen(np.stack([lower, upper, np.full(n, SOLVE_STEP)]))
        self.q_rest = _frozen(q_rest)
        self.r_target = _frozen(r_target)
        prm = np.zeros(4)
        prm[PRM_ITERATIONS] = c.iterations
        prm[PRM_DAMPING2] = c.damping**2
        prm[PRM_NULL_GAIN] = c.null_gain
        prm[PRM_NULL_EPS] = c.null_eps
        self.prm = _frozen(prm)
        #: What the kernels take (``ControllerParams``).
        self.params = ControllerParams(self.r_target, *self.chain, self.limits, self.q_rest,
                                       self.prm)  # fmt: skip
        prm[PRM_ITERATIONS] = 1
        #: ``solve``'s: one iteration per update, bounded steps instead of speed limits.
        self.params_solve = self.params._replace(limits=self.limits_solve, prm=_frozen(prm))

    def step(self, q: np.ndarray, x_cmd: np.ndarray) -> np.ndarray:
        """``q_next`` (n,) for the commanded EE position ``x_cmd`` (3,) at the step's end."""
        out = np.empty(self.n)
        q = np.ascontiguousarray(q, dtype=float)
        x = np.ascontiguousarray(x_cmd, dtype=float)
        controller_step(q, x, self.params, controller_scratch(self.n), out)
        return out

    def rollout(self, q0: np.ndarray, x_cmds: np.ndarray) -> np.ndarray:
        """Joints (K, n) after each of the K commanded EE positions ``x_cmds`` (K, 3)."""
        x = np.ascontiguousarray(x_cmds, dtype=float).reshape(-1, 3)
        out = np.empty((len(x), self.n))
        q = np.ascontiguousarray(q0, dtype=float)
        controller_rollout(q, x, self.params, controller_scratch(self.n), out)
        return out

    def solve(
        self,
        x: np.ndarray,
        q_seed: np.ndarray | None = None,
        tol: float = 1e-10,
        max_steps: int = 2000,
    ) -> np.ndarray:
        """Joints placing the EE at ``x`` with orientation ``r_target``, iterated to convergence.

        The update is the controller's with a step bound of ``SOLVE_STEP`` instead of the
        speed limit, from ``q_seed`` (default the rest posture), until the joints change by
        less than ``tol`` (rad) in a step.

        Raises
        ------
        SafeShieldError
            If it has not converged after ``max_steps`` steps or the EE misses ``x`` by more
            than 1e-6 m (the point is out of reach with this orientation).
        """
        x = np.ascontiguousarray(x, dtype=float)
        q = self.q_rest.copy() if q_seed is None else np.array(q_seed, dtype=float)
        out = np.empty(self.n)
        scratch = controller_scratch(self.n)
        for _ in range(max_steps):
            controller_step(q, x, self.params_solve, scratch, out)
            change = float(np.max(np.abs(out - q)))
            q, out = out, q
            if change < tol:
                break
        else:
            raise SafeShieldError(
                f"controller.solve: no convergence to EE {x.tolist()} after {max_steps} steps "
                f"(last joint change {change:.2e} rad)"
            )
        frames = np.empty((self.n + 1, 3, 4))
        rot, pos = np.empty((3, 3)), np.empty(3)
        fk_frames(q, self.chain.jp, self.chain.jr, frames)
        ee_pose(frames, self.chain.ee, rot, pos)
        miss = float(np.linalg.norm(pos - x))
        if miss > 1e-6:
            raise SafeShieldError(
                f"controller.solve: EE {x.tolist()} is out of reach with the held orientation "
                f"(closest {pos.round(4).tolist()}, {miss:.4f} m away)"
            )
        return q
