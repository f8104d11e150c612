"""A planner that times its passage: the PD tracker on its own clock along the letter, advanced
at the fastest rate the shield verifies.

The letter's reference is a path with a timing (the demonstrations' mean). Beside a person who
reaches into the path, following the timing fails twice: a stopped robot falls behind a clock
that keeps running (the PD tracker then cuts across the letter), and a robot that only ever goes
at the reference's speed cannot make up the time it waited. The
[`TimedTracker`][policies.timing.TimedTracker] keeps the path and changes the timing:

- its own reference clock ``tau`` (s along the reference), which only it advances;
- each step it tries the clock rates ``rates`` (multiples of the reference's speed, fastest first)
  and proposes the PD action towards ``reference(tau + rate dt)`` with velocity ``rate x`` the
  reference's, for the first rate whose action the shield verifies
  ([`ShieldWrapper.would_verify`][safeshield_env.shield.ShieldWrapper.would_verify]): a slow-down
  when the fast rates are refused, wait-and-go (rate 0) when all are, a catch-up (rates above
  1) when the way is clear;
- with ``detours`` (m, default none) it also tries, at each rate after the path itself, the
  reference point moved that far away from the nearest measured keypoint of any person: it
  leaves the letter by a few centimetres to pass a person the path itself cannot (the drawing
  test allows a mean error of 4 cm; ``info["progress"]``, at 2 cm, shows what it costs);
- when nothing verifies it proposes to hold still at rest (the shield's fail-safe brakes it when
  it is moving), so the refusals it causes are only the brakes.

Faster than the reference is allowed at any time (the drawing, not its timing, is the task: the
env's success test asks that the letter be drawn and its duration be over), capped where the
rate would ask for more than ``speed_fraction x v_max``. It reads the env's commanded EE state
and asks the shield, so it is a planner for the shielded env; without a shield every rate
verifies and it draws at the fastest rate.

What it does not do: look ahead (it is greedy, one step and the shield's fail-safe), plan a
detour around a person (its ``detours`` are local offsets; C3's via-points plan one,
[`policies.replanning`][]), or retreat from a person reaching into the stopped robot (within the
shield's reach of a person no motion verifies, a retreat neither).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from safeshield_env.errors import SafeShieldError
from safeshield_env.shield.wrapper import shield_of

#: Clock rates tried each step, fastest first (multiples of the reference's speed).
RATES: tuple[float, ...] = (4.0, 3.0, 2.0, 1.5, 1.0, 0.75, 0.5, 0.25, 0.0)


class TimedTracker:
    """``obs -> action``: PD tracking of the reference at the fastest verified clock rate
    (module notes).

    Parameters
    ----------
    env : gymnasium.Env
        A DrawLetter env (``-v1``), shielded or not: the reference comes from its
        ``planning_context()``, the commanded EE state from ``plan_state()``, the verdicts from
        its [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper].
    rates : tuple of float
        Clock rates to try, fastest first; must end with 0 (wait).
    kp, kd : float
        PD gains (1/s^2, 1/s), those of
        [`TrackingController`][policies.scripted.TrackingController].
    speed_fraction : float
        Rates whose reference speed exceeds this fraction of ``v_max`` are skipped (the
        integrator would clip them, and the PD would cut the letter's corners).
    detours : tuple of float
        Offsets (m, increasing, > 0) of the reference point away from the nearest measured
        keypoint, tried at each rate after the path; empty (default): stay on the path.

    Attributes
    ----------
    tau : float
        The clock (s along the reference) after the last step.
    timings_ns : list of int
        Wall time (ns) of each step's choice (the shield queries included).
    """

    def __init__(
        self,
        env: Any,
        rates: tuple[float, ...] = RATES,
        kp: float = 100.0,
        kd: float = 20.0,
        speed_fraction: float = 0.9,
        detours: tuple[float, ...] = (),
    ):
        base = env.unwrapped
        if not hasattr(base, "planning_context") or not hasattr(base, "ref_duration"):
            raise SafeShieldError(f"TimedTracker needs a DrawLetter env, got {type(base).__name__}")
        rates = tuple(float(r) for r in rates)
        if not rates or rates[-1] != 0.0 or any(r < 0 for r in rates):
            raise SafeShieldError(
                f"rates must be non-negative and end with 0.0 (wait), got {rates}"
            )
        if list(rates) != sorted(rates, reverse=True):
            raise SafeShieldError(f"rates must be fastest first, got {rates}")
        detours = tuple(float(d) for d in detours)
        if any(not d > 0 for d in detours) or list(detours) != sorted(set(detours)):
            raise SafeShieldError(f"detours must be increasing offsets > 0 (m), got {detours}")
        ctx = base.planning_context()
        self.base, self.shield = base, shield_of(env)
        self.rates, self.kp, self.kd = rates, float(kp), float(kd)
        self.offsets = (0.0, *detours)
        self.dt, self.a_max = float(ctx.dt), float(ctx.robot.a_max)
        self.v_cap = float(speed_fraction) * float(ctx.robot.v_max)
        self.ref = np.asarray(ctx.reference, dtype=float)
        self.duration = float(base.ref_duration)
        self.tau = 0.0
        self.timings_ns: list[int] = []

    def reset(self) -> None:
        """A new episode: the clock at the reference's start."""
        self.tau = 0.0

    def reference(self, tau: float) -> np.ndarray:
        """``[x, xdot]`` of the reference at clock ``tau`` (linear between samples; the end
        point at rest after the end)."""
        if tau >= self.duration:
            return np.concatenate([self.ref[-1, :3], np.zeros(3)])
        f = max(tau, 0.0) / self.dt
        k = min(int(f), len(self.ref) - 2)
        w = min(f - k, 1.0)
        return (1.0 - w) * self.ref[k] + w * self.ref[k + 1]

    def _action(
        self, r: np.ndarray, rate: float, x: np.ndarray, v: np.ndarray, shift: np.ndarray
    ) -> np.ndarray:
        e, de = r[:3] + shift - x, rate * r[3:] - v
        return np.clip((self.kp * e + self.kd * de) / self.a_max, -1.0, 1.0).astype(np.float32)

    def _away(self, point: np.ndarray) -> np.ndarray:
        """Unit vector from the nearest measured keypoint to ``point`` (0 without one)."""
        m = self.base.measurement
        if m is None:
            return np.zeros(3)
        pos = m.pos[np.isfinite(m.pos).all(axis=1)]
        if not len(pos):
            return np.zeros(3)
        d = point - pos[np.argmin(((pos - point) ** 2).sum(axis=1))]
        n = float(np.linalg.norm(d))
        return d / n if n > 0 else np.zeros(3)

    def _verified(self, action: np.ndarray) -> bool:
        return self.shield is None or self.shield.would_verify(action)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The action for this step, from the env's commanded EE state (``plan_state()``,
        what the shield verifies, in full precision; ``obs`` is not read)."""
        t0 = time.perf_counter_ns()
        x, v = self.base.plan_state()
        action, resting, zero = None, not np.any(v), np.zeros(3)
        for rate in self.rates:
            tau = self.tau + rate * self.dt
            r = self.reference(tau)
            if rate > 1.0 and rate * np.linalg.norm(r[3:]) > self.v_cap:
                continue
            if rate == 0.0 and resting:  # at rest and waiting: hold still (what the shield
                # executes at rest whatever its verdict, so it is not asked)
                self.tau, action = tau, np.zeros(3, dtype=np.float32)
                break
            away = self._away(r[:3]) if len(self.offsets) > 1 else zero
            for off in self.offsets:
                a = self._action(r, rate, x, v, off * away)
                if self._verified(a):
                    self.tau, action = tau, a
                    break
            if action is not None:
                break
        if action is None:  # nothing verifies: the shield's fail-safe brakes it
            action = a
        self.timings_ns.append(time.perf_counter_ns() - t0)
        return action
