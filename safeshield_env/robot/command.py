"""The commanded end-effector motion: a double integrator and the input saturation (DESIGN.md).

The integrator state ``(x, v)`` is the *commanded* EE motion (what the shield verifies); the arm
follows it through the task-space controller.
"""

from __future__ import annotations

import numpy as np


def saturate(
    x: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
    dt: float,
    a_max: float,
    v_max: float,
    box: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The input actually applied for a proposal ``u`` from the state ``(x, v)``.

    Clipped per axis to ``a_max``; scaled down so the speed after one step stays within
    ``v_max``; and, with a workspace ``box = (low, high)``, on every axis where the state after
    the step could no longer brake (at ``a_max`` per axis) before the box's face, the input
    becomes the largest braking input on that axis. Stop inputs (along ``-v``, decelerating
    without reversing, the shape of every step of the shield's fail-safe stop) are never
    changed, so a stop is executed exactly as verified (it may end a little outside the box).
    """
    u = np.clip(u, -a_max, a_max)
    # A stop input (the shape of every fail-safe stop step): along -v, decelerating without
    # reversing within the step. Tested on vectors, not per axis: a per-axis sign test fails on
    # components that underflow to zero.
    nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    along = float(np.linalg.norm(np.cross(u, v))) <= 1e-9 * nu * nv
    if along and float(u @ v) < 0.0 and nu * dt <= nv * (1.0 + 1e-9):
        return u
    v1 = v + u * dt
    s1 = float(np.linalg.norm(v1))
    if s1 > v_max and s1 > float(np.linalg.norm(v)):
        # Largest scale c in [0, 1] with |v + c u dt| <= v_max (v itself is within the limit).
        a, b, c0 = float(u @ u) * dt * dt, 2.0 * float(v @ u) * dt, float(v @ v) - v_max * v_max
        disc = max(b * b - 4 * a * c0, 0.0)
        c = (-b + np.sqrt(disc)) / (2 * a) if a > 0 else 0.0
        u = u * min(max(c, 0.0), 1.0)
    if box is None:
        return u
    lo, hi = box
    v1 = v + u * dt
    x1 = x + v * dt + 0.5 * u * dt * dt
    # signed stopping distance after the step when braking at a_max in whole control steps
    reach = np.sign(v1) * (v1 * v1 / (2.0 * a_max) + 0.5 * np.abs(v1) * dt)
    out = (x1 + reach > hi) | (x1 + reach < lo)
    if np.any(out):
        u = u.copy()
        # brake on those axes, without reversing within the step
        u[out] = -np.sign(v[out]) * np.minimum(a_max, np.abs(v[out]) / dt)
    return u


#: Commanded EE speed (m/s) below which the integrator snaps to rest (round-off only).
REST_SPEED = 1e-9


class DoubleIntegrator:
    """Exact discretisation of ``x'' = u`` with ``u`` constant over a step (DESIGN.md)."""

    def __init__(self, dt: float):
        self.dt = dt
        self.x = np.zeros(3)
        self.v = np.zeros(3)

    def reset(self, x: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the state."""
        self.x = np.array(x, dtype=float)
        self.v = np.zeros(3) if v is None else np.array(v, dtype=float)

    def at(self, u: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """State ``tau`` seconds into a step with input ``u`` (the state is not changed)."""
        return self.x + self.v * tau + 0.5 * u * tau * tau, self.v + u * tau

    def step(self, u: np.ndarray) -> None:
        """Advance by one control step ``dt``.

        A speed below ``REST_SPEED`` becomes exactly zero: a stop ending with ``u = -v / dt``
        leaves round-off behind, and the arm must then count as (and be held) at rest.
        """
        self.x, self.v = self.at(u, self.dt)
        if float(self.v @ self.v) < REST_SPEED * REST_SPEED:
            self.v = np.zeros(3)
