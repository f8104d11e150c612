"""The robot's side of a short-term plan: the fail-safe stop and the Prop. 1 capsules; numpy.

A sphere of radius ``r`` under constant acceleration ``a`` for ``t`` seconds stays in the capsule
of its centre's chord with radius ``r + |a| t^2 / 8`` (``robot_capsule``, Prop. 1). The
fail-safe stop brakes along the velocity until exactly at rest (``fail_safe_stop``).
"""

from __future__ import annotations

import math

import numpy as np

from safeshield_env.geometry import Capsule

#: Default stop-length cap (control steps) of ``fail_safe_stop``.
MAX_STOP_STEPS = 10_000


def robot_capsule(
    s0: np.ndarray, v0: np.ndarray, a: np.ndarray, t: float, radius: float
) -> Capsule:
    """Capsule enclosing a sphere of ``radius`` under constant acceleration ``a`` for ``t`` s.

    Paper Prop. 1.

    The centre moves on ``s(tau) = s0 + v0 tau + a tau^2 / 2``; it deviates from the chord
    ``s(0) s(t)`` by ``|a| tau (t - tau) / 2 <= |a| t^2 / 8``. Batched over (..., 3).
    """
    s0, v0, a = (np.asarray(z, dtype=float) for z in (s0, v0, a))
    s1 = s0 + v0 * t + 0.5 * a * t * t
    return Capsule(s0, s1, radius + np.linalg.norm(a, axis=-1) * t * t / 8.0)


def fail_safe_stop(
    v: np.ndarray, a_brake: float, dt: float, max_steps: int = MAX_STOP_STEPS
) -> np.ndarray:
    """Inputs (m, 3) of the fail-safe stop from velocity ``v`` (the position plays no part).

    Each control step of length ``dt`` applies the constant deceleration ``a_brake`` along
    ``-v/|v|``; the last one applies ``-v_last / dt`` (magnitude ``<= a_brake``) so that the robot
    ends at rest. The path is a straight line along ``v``. The number of steps is the least one,
    ``ceil(|v| / (a_brake dt))``, counted with a relative slack of 1e-12 so that rounding never adds
    a near-empty step; the price is a residual speed of at most 1e-12 ``|v|`` when the last step is
    capped at ``a_brake``, the order of the rounding of integrating the steps anyway. A robot at
    rest needs no input: shape (0, 3).

    Raises
    ------
    ValueError
        On non-positive ``a_brake``/``dt``, a non-finite ``v``, or a stop longer than ``max_steps``.
    """
    v = np.asarray(v, dtype=float).reshape(3)
    if not (a_brake > 0 and dt > 0 and np.all(np.isfinite(v))):
        raise ValueError(f"need a_brake > 0, dt > 0 and a finite v; got {a_brake}, {dt}, {v}")
    speed = _norm(v)
    if speed == 0.0:
        return np.zeros((0, 3))
    m = stop_steps(speed, a_brake, dt)
    if m > max_steps:
        raise ValueError(f"stopping from {speed} m/s takes {m} > {max_steps} steps")
    mags = np.full(m, float(a_brake))
    mags[-1] = min((speed - (m - 1) * a_brake * dt) / dt, a_brake)
    return -mags[:, None] * (v / speed)


def _norm(v: np.ndarray) -> float:
    # Scaled so that a tiny nonzero velocity (1e-200) does not underflow to 0, i.e. to "at rest".
    m = float(np.max(np.abs(v)))
    return m * float(np.linalg.norm(v / m)) if 0.0 < m < 1e150 else float(np.linalg.norm(v))


def stop_steps(speed: float, a_brake: float, dt: float) -> int:
    """Number of control steps of ``fail_safe_stop`` from ``speed > 0`` (huge if inf)."""
    q = speed / (a_brake * dt)
    return max(1, math.ceil(q * (1.0 - 1e-12))) if math.isfinite(q) else 2**62


def rollout(
    x: np.ndarray, v: np.ndarray, inputs: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """States of the double integrator under piecewise-constant ``inputs`` (m, 3).

    Returns positions and velocities, shape (m + 1, 3), at the step boundaries.
    """
    inputs = np.asarray(inputs, dtype=float).reshape(-1, 3)
    xs = [np.asarray(x, dtype=float).reshape(3)]
    vs = [np.asarray(v, dtype=float).reshape(3)]
    for u in inputs:
        xs.append(xs[-1] + vs[-1] * dt + 0.5 * u * dt * dt)
        vs.append(vs[-1] + u * dt)
    return np.array(xs), np.array(vs)


def plan_capsules(
    x: np.ndarray, v: np.ndarray, inputs: np.ndarray, dt: float, radius: float
) -> Capsule:
    """Prop.-1 capsules (m,) of an EE sphere following piecewise-constant ``inputs`` (m, 3)."""
    inputs = np.asarray(inputs, dtype=float).reshape(-1, 3)
    xs, vs = rollout(x, v, inputs, dt)
    return robot_capsule(xs[:-1], vs[:-1], inputs, dt, radius)
