"""The ``DrawLetter`` task: track the demonstrations' mean, then rest at the letter's end."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from safeshield_env.jit import jit
from safeshield_env.task.base import TaskStep
from safeshield_env.task.letters import Demos, reference

if TYPE_CHECKING:
    from safeshield_env.envs.config import RewardConfig

#: Commanded EE speed (m/s) below which the EE counts as at rest.
REST_SPEED = 1e-2


@jit
def _nearer(ref, p, nearest):
    """``nearest = minimum(nearest, |ref[:, :3] - p|)`` in place, compiled (numpy's row norm
    over the whole reference was ~15 us a step), in the operations of ``np.linalg.norm(...,
    axis=1)``: ``sqrt((d0^2 + d1^2) + d2^2)``; a NaN stays, as in ``np.minimum``."""
    for i in range(ref.shape[0]):
        d0, d1, d2 = ref[i, 0] - p[0], ref[i, 1] - p[1], ref[i, 2] - p[2]
        d = math.sqrt((d0 * d0 + d1 * d1) + d2 * d2)
        if d < nearest[i] or d != d:
            nearest[i] = d


def drawing_error(ref: np.ndarray, path: np.ndarray) -> float:
    """Mean distance (m) from each reference point to the nearest point of a drawn path.

    Parameters
    ----------
    ref : ndarray, shape (T, 3) or (T, 6)
        The reference (positions first).
    path : ndarray, shape (N, 3)
        The EE positions visited.
    """
    ref, path = np.asarray(ref, dtype=float)[:, :3], np.asarray(path, dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(ref[:, None, :] - path[None, :, :], axis=2).min(axis=1).mean())


class DrawLetter:
    """Draw a demonstrated letter: the reference is the demonstrations' mean.

    Reward per step: ``-dt [w_pos (|x - x_ref| / pos_scale)^2 + w_vel |v - v_ref|^2 +
    w_input |a|^2]`` with the measured EE ``x, v`` and the executed action ``a``; once the
    reference is over also ``-dt w_rest |v_cmd|``; ``success_bonus`` once, on the successful
    step (the episode ends there, so one bonus per episode at any control rate).

    Success: the reference is over, the commanded EE rests (``|v_cmd| < 0.01`` m/s) within
    ``end_tolerance`` of the letter's end point and, with ``drawing_tolerance`` set (v1), the
    drawing error is below it. The drawing error is the mean, over the reference's samples, of
    the distance (m) from each to the nearest point the measured EE has visited this episode:
    it asks that every part of the letter was drawn, whenever (so a shield's stops and a
    replanner's detours do not count against it), and a policy that goes to the end point and
    waits leaves it at 4.9 (S), 12.6 (M) and 7.3 cm (C) (``benchmarks/success_bound.py``).

    Parameters
    ----------
    demos : Demos
        The demonstrations (at the control period).
    dt : float
        Control period (s).
    reward : RewardConfig
        Weights.
    end_tolerance : float
        Distance (m) to the end point within which, at rest, the letter counts as done.
    drawing_tolerance : float or None
        Bound (m) of the drawing error for success; None: not tested (v0).
    """

    name = "draw_letter"
    goal_conditioned = False

    def __init__(
        self,
        demos: Demos,
        dt: float,
        reward: RewardConfig,
        end_tolerance: float,
        drawing_tolerance: float | None = None,
    ):
        self.demos = demos
        self.dt = float(dt)
        self.weights = reward
        self.end_tolerance = float(end_tolerance)
        self.drawing_tolerance = None if drawing_tolerance is None else float(drawing_tolerance)
        #: Reference ``[x, xdot]`` at ``t = k dt`` and its duration (s).
        self.ref, self.ref_duration = reference(demos, self.dt)
        self._nearest = np.full(len(self.ref), np.inf)
        self._err: float | None = None
        self._rest = np.concatenate([self.ref[-1, :3], np.zeros(3)])  # the end point, at rest
        self._rest.flags.writeable = False  # handed out by reference_at

    def reset(self, np_random: np.random.Generator) -> np.ndarray:
        """Start at the reference's first point (the letter is fixed: ``np_random`` unused)."""
        self._nearest = np.full(len(self.ref), np.inf)
        self._err = None
        return self.ref[0, :3].copy()

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` (demonstration mean) and phase at env ``time``; after
        the reference's end, its end point at rest and phase 1."""
        if time >= self.ref_duration:
            return self._rest, 1.0
        k = int(round(time / self.dt))
        k = min(max(k, 0), len(self.ref) - 1)
        phase = min(time / self.ref_duration, 1.0) if self.ref_duration > 0 else 1.0
        return self.ref[k], phase

    def update(self, step: TaskStep) -> None:
        """Record the step's tracking error and the drawn point."""
        ref, _ = self.reference_at(step.time)
        d = step.ee_pos - ref[:3]
        self._err = math.sqrt(d.dot(d))  # np.linalg.norm's operations
        _nearer(self.ref, np.asarray(step.ee_pos, dtype=float), self._nearest)

    def drawing_error(self) -> float:
        """Mean distance (m) from the reference's samples to the nearest drawn point so far
        ([`drawing_error`][safeshield_env.task.draw_letter.DrawLetter.drawing_error] of the path,
        kept incrementally)."""
        return float(self._nearest.mean())

    def _over(self, step: TaskStep) -> bool:
        return step.time >= self.ref_duration

    def is_success(self, step: TaskStep) -> bool:
        """The success test above."""
        if not self._over(step):
            return False
        at_end = bool(
            np.linalg.norm(step.cmd_pos - self.ref[-1, :3]) < self.end_tolerance
            and float(np.linalg.norm(step.cmd_vel)) < REST_SPEED
        )
        if not at_end or self.drawing_tolerance is None:
            return at_end
        return self.drawing_error() < self.drawing_tolerance

    def reward(self, step: TaskStep, success: bool) -> float:
        """The reward above (needs [`update`][safeshield_env.task.draw_letter.DrawLetter.update]
        first)."""
        w = self.weights
        ref, _ = self.reference_at(step.time)
        a = step.action
        reward = -self.dt * (
            w.w_pos * (self._err / w.pos_scale) ** 2
            + w.w_vel * float(((step.ee_vel - ref[3:]) ** 2).sum())
            + w.w_input * float(a @ a)
        )
        if self._over(step):
            reward -= self.dt * w.w_rest * float(np.linalg.norm(step.cmd_vel))
        if success:
            reward += w.success_bonus
        return reward

    def goal(self) -> None:
        """No goal: the task is not goal-conditioned."""
        return None

    def info(self) -> dict[str, Any]:
        """``tracking_error`` (m, measured EE vs the reference now) and ``drawing_error``."""
        if self._err is None:
            return {}
        return {"tracking_error": self._err, "drawing_error": self.drawing_error()}
