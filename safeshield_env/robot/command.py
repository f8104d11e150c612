"""The commanded end-effector motion: a double integrator and the input saturation (docs:
Environment, "Action").

The integrator state ``(x, v)`` is the *commanded* EE motion (what the shield verifies); the arm
follows it through the task-space controller.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safeshield_env.errors import SafeShieldError
from safeshield_env.jit import jit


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
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (3,):  # the kernel reads three numbers whatever it is given
        raise ValueError(f"saturate: u must have shape (3,), got {u.shape}")
    out = np.empty(3)
    if box is None:
        lo = hi = u  # unused
    else:
        lo, hi = (np.asarray(z, dtype=np.float64) for z in box)
    _saturate(
        np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64), u, float(dt),
        float(a_max), float(v_max), lo, hi, box is not None, out,
    )  # fmt: skip
    return out


@jit
def _saturate(x, v, u, dt, a_max, v_max, lo, hi, has_box, out):  # noqa: C901
    """[`saturate`][safeshield_env.robot.command.saturate] into ``out``, compiled: it runs on every
    env step and shield check, and in numpy it took 169 us a call here (``np.cross`` of two
    3-vectors alone 65 us), compiled 5.6 us."""
    for i in range(3):
        out[i] = min(max(u[i], -a_max), a_max)
    uu = out[0] * out[0] + out[1] * out[1] + out[2] * out[2]
    vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    nu, nv = math.sqrt(uu), math.sqrt(vv)
    # A stop input (the shape of every fail-safe stop step): along -v, decelerating without
    # reversing within the step. Tested on vectors, not per axis: a per-axis sign test fails on
    # components that underflow to zero.
    cx = out[1] * v[2] - out[2] * v[1]
    cy = out[2] * v[0] - out[0] * v[2]
    cz = out[0] * v[1] - out[1] * v[0]
    along = math.sqrt(cx * cx + cy * cy + cz * cz) <= 1e-9 * nu * nv
    uv = out[0] * v[0] + out[1] * v[1] + out[2] * v[2]
    if along and uv < 0.0 and nu * dt <= nv * (1.0 + 1e-9):
        return
    s1 = 0.0
    for i in range(3):
        s1 += (v[i] + out[i] * dt) ** 2
    s1 = math.sqrt(s1)
    if s1 > v_max and s1 > nv:
        # Largest scale c in [0, 1] with |v + c u dt| <= v_max (v itself is within the limit).
        a, b, c0 = uu * dt * dt, 2.0 * uv * dt, vv - v_max * v_max
        disc = max(b * b - 4 * a * c0, 0.0)
        c = (-b + math.sqrt(disc)) / (2 * a) if a > 0 else 0.0
        c = min(max(c, 0.0), 1.0)
        for i in range(3):
            out[i] *= c
    if not has_box:
        return
    for i in range(3):
        v1 = v[i] + out[i] * dt
        x1 = x[i] + v[i] * dt + 0.5 * out[i] * dt * dt
        # signed stopping distance after the step when braking at a_max in whole control steps
        sign = 1.0 if v1 > 0.0 else (-1.0 if v1 < 0.0 else 0.0)
        reach = sign * (v1 * v1 / (2.0 * a_max) + 0.5 * abs(v1) * dt)
        if x1 + reach > hi[i] or x1 + reach < lo[i]:
            # brake on this axis, without reversing within the step
            sv = 1.0 if v[i] > 0.0 else (-1.0 if v[i] < 0.0 else 0.0)
            out[i] = -sv * min(a_max, abs(v[i]) / dt)


#: Commanded EE speed (m/s) below which the integrator snaps to rest (round-off only).
REST_SPEED = 1e-9


@jit
def _at(x, v, u, tau):
    """[`DoubleIntegrator.at`][safeshield_env.robot.command.DoubleIntegrator.at] compiled (it runs
    every env step and in every plan), in numpy's operations and order: ``x + v tau + ((0.5 u) tau)
    tau`` and ``v + u tau``."""
    x1, v1 = np.empty(3), np.empty(3)
    for i in range(3):
        x1[i] = x[i] + v[i] * tau + 0.5 * u[i] * tau * tau
        v1[i] = v[i] + u[i] * tau
    return x1, v1


class DoubleIntegrator:
    """Exact discretisation of ``x'' = u`` with ``u`` constant over a step (docs: Environment)."""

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
        return _at(self.x, self.v, np.asarray(u, dtype=float), float(tau))

    def step(self, u: np.ndarray) -> None:
        """Advance by one control step ``dt``.

        A speed below ``REST_SPEED`` becomes exactly zero: a stop ending with ``u = -v / dt``
        leaves round-off behind, and the arm must then count as (and be held) at rest.
        """
        self.x, self.v = self.at(u, self.dt)
        if float(self.v @ self.v) < REST_SPEED * REST_SPEED:
            self.v = np.zeros(3)


class ActionMap:
    """How an action becomes the EE input (m/s^2): scaled by ``a_max``, then saturated
    ([`saturate`][safeshield_env.robot.command.saturate]) from the commanded state. The env executes
    with it and a shield verifies with it, so both compute the same input from the same state and
    action.

    Parameters
    ----------
    dt : float
        Control period (s).
    a_max, v_max : float
        The robot's acceleration (action 1.0) and speed limits.
    workspace : tuple of ndarray
        The box ``(low, high)`` the commanded EE is kept in.
    """

    def __init__(
        self, dt: float, a_max: float, v_max: float, workspace: tuple[np.ndarray, np.ndarray]
    ):
        self.dt, self.a_max, self.v_max = float(dt), float(a_max), float(v_max)
        self.workspace = workspace

    def input(self, x: np.ndarray, v: np.ndarray, action: Any) -> np.ndarray:
        """The input that ``action`` applies from the commanded state ``(x, v)``. Raises
        [`SafeShieldError`][safeshield_env.errors.SafeShieldError] naming the action if it is not
        three finite numbers."""
        a = check_action(action, finite=True)
        return saturate(x, v, a * self.a_max, self.dt, self.a_max, self.v_max, self.workspace)


def check_action(action: Any, finite: bool) -> np.ndarray:
    """``action`` as a float array of shape (3,); raises
    [`SafeShieldError`][safeshield_env.errors.SafeShieldError] naming it if it is not three numbers
    (or, with ``finite``, not three finite numbers)."""
    try:
        a = np.asarray(action, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SafeShieldError(f"action must be 3 numbers, got {action!r}") from None
    if a.shape != (3,):
        raise SafeShieldError(f"action must have shape (3,), got shape {np.shape(action)}")
    if finite and not np.isfinite(a).all():
        raise SafeShieldError(f"action must be finite, got {a.tolist()}")
    return a


class ExactInput(np.ndarray):
    """An action that carries the exact EE input a shield verified (m/s^2).

    Its array value is ``input / a_max``, the normalised action that the wrappers and checkers
    between the shield and the env see; the env executes ``input`` itself, bit for bit as
    verified (``(u / a_max) * a_max`` is not always ``u`` in floating point). Any array derived
    from it (a slice, an arithmetic result) is a plain action again: its ``input`` is None.
    """

    input: np.ndarray | None

    @classmethod
    def of(cls, u: np.ndarray, a_max: float) -> ExactInput:
        """The action executing exactly the input ``u`` of a robot with limit ``a_max``."""
        u = np.array(u, dtype=float).reshape(3)
        out = (u / a_max).view(cls)
        out.input = u
        return out

    def __array_finalize__(self, obj: Any) -> None:
        self.input = None
