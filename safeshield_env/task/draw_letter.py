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
#: Distance (m) from a reference sample within which a drawn point counts as having drawn it,
#: for ``info["progress"]``: twice the PD tracker's largest miss when it draws S, M or C alone
#: (at most 0.0104 m, so a tracker that draws the letter reaches 1), half of v1's bound on the
#: mean drawing error (``DRAWING_TOLERANCE``, 0.04 m) and below the spacing of a letter's
#: strokes, so a shortcut past a stroke does not draw it.
PROGRESS_TOLERANCE = 0.02
#: A task that waits (``DrawLetter-v2``) holds its clock until the measured EE has come within this
#: (m) of where the reference would go next: 5x the PD tracker's mean lag on S, M and C alone
#: (~1 cm), so the clock never waits for a robot that is drawing, and a stopped robot finds the
#: reference at most this far ahead when it resumes.
WAIT_DISTANCE = 0.05
#: ... and it follows a robot that has drawn ahead of it (up to env time: it never runs ahead of the
#: demonstration's timing): to the reference sample, among the next
#: ``FOLLOW_WINDOW`` (0.5 s of the reference at 60 Hz), nearest to the measured EE, when that is
#: within ``PROGRESS_TOLERANCE`` of the EE and more than ``PROGRESS_TOLERANCE`` along the path
#: ahead of the clock (a planner that catches up after a wait is not held back; a tracker, which
#: lags its reference, and the reference's slow corners, whose samples bunch, never jump it).
FOLLOW_WINDOW = 30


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


@jit
def _drawn_length(nearest, seg, tol):
    """Sum of ``seg[i]`` (the length between reference samples ``i`` and ``i + 1``) over the
    segments whose both end samples have ``nearest <= tol``, compiled, in index order (so that
    with every sample drawn it is the total exactly)."""
    total = 0.0
    for i in range(seg.shape[0]):
        if nearest[i] <= tol and nearest[i + 1] <= tol:
            total += seg[i]
    return total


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

    Progress (``info["progress"]``, in [0, 1], 0 at reset): the fraction of the reference's arc
    length drawn, i.e. the length of the reference's segments (consecutive samples) whose both
    end samples have a drawn point (measured EE, this episode) within ``PROGRESS_TOLERANCE``
    (0.02 m), over the reference's length. Like the drawing error it does not depend on timing,
    and it never decreases during an episode.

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
    waits : bool
        A reference that waits for the robot (``DrawLetter-v2``): the reference runs on the
        task's own clock, which advances one control step per step once the measured EE has
        come within ``WAIT_DISTANCE`` of the reference's next point and holds (the reference at
        rest there, velocity 0) until then, and jumps ahead to a robot that has drawn ahead of it
        (``FOLLOW_WINDOW``), never beyond env time (a robot cannot finish before the
        demonstration's duration, as in v1); "the reference is over" in the success test is this
        clock's.
        Read it at the env's current time only (each new ``time`` may advance the clock once).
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
        waits: bool = False,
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
        pos = np.ascontiguousarray(self.ref[:, :3], dtype=float)
        #: Length (m) of each reference segment (consecutive samples), the arc length at each
        #: sample (a sequential sum, as ``_drawn_length``'s: all drawn is exactly 1) and the total.
        self._seg = np.sqrt(((pos[1:] - pos[:-1]) ** 2).sum(axis=1))
        self._arc = np.concatenate([[0.0], np.cumsum(self._seg)])
        self._length = float(self._arc[-1])
        self._rest = np.concatenate([self.ref[-1, :3], np.zeros(3)])  # the end point, at rest
        self._rest.flags.writeable = False  # handed out by reference_at
        self.waits = bool(waits)
        #: The waiting clock (``waits``): control steps along the reference, the env time it
        #: was last read at, and the measured EE at the last update.
        self.clock_steps = 0
        self._read_at = 0.0
        self._paused = False
        self._last_ee = self.ref[0, :3].copy()

    def reset(self, np_random: np.random.Generator) -> np.ndarray:
        """Start at the reference's first point (the letter is fixed: ``np_random`` unused)."""
        self._nearest = np.full(len(self.ref), np.inf)
        self._err = None
        self.clock_steps, self._read_at, self._paused = 0, 0.0, False
        self._last_ee = self.ref[0, :3].copy()
        return self.ref[0, :3].copy()

    @property
    def clock(self) -> float:
        """The reference's time (s): env time, or the waiting clock (``waits``)."""
        return self.clock_steps * self.dt

    def _timed(self, time: float) -> tuple[np.ndarray, float]:
        """The demonstration mean at reference time ``time`` and its phase."""
        if time >= self.ref_duration:
            return self._rest, 1.0
        k = int(round(time / self.dt))
        k = min(max(k, 0), len(self.ref) - 1)
        phase = min(time / self.ref_duration, 1.0) if self.ref_duration > 0 else 1.0
        return self.ref[k], phase

    def _tick(self, time: float) -> None:
        """Advance the waiting clock once per new env ``time`` (the class docstring)."""
        if time <= self._read_at + 0.5 * self.dt:
            return
        self._read_at = time
        k = self.clock_steps
        # never ahead of the demonstration's timing: a robot that drew ahead waits at the end
        now = int(round(time / self.dt))
        ahead = self.ref[k : min(k + FOLLOW_WINDOW, now) + 1, :3]
        if len(ahead) > 2:
            dist = np.sqrt(((ahead - self._last_ee) ** 2).sum(axis=1))
            j = int(np.argmin(dist))
            along = self._arc[k + j] - self._arc[k]
            if dist[j] <= PROGRESS_TOLERANCE < along:  # drawn ahead: the clock follows
                self.clock_steps, self._paused = k + j, False
                return
        if k >= now:  # on time: a clock never runs ahead of env time
            self._paused = False
            return
        # hold for a robot that has never come within WAIT_DISTANCE of the next point (not for
        # one that passed it: a planner ahead of the clock)
        nxt, _ = self._timed((k + 1) * self.dt)
        d = self._last_ee - nxt[:3]
        seen = min(self._nearest[min(k + 1, len(self.ref) - 1)], math.sqrt(d.dot(d)))
        self._paused = seen > WAIT_DISTANCE
        if not self._paused:
            self.clock_steps += 1

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` (demonstration mean) and phase at env ``time``; after
        the reference's end, its end point at rest and phase 1. A task that ``waits`` answers
        at its clock: the reference where the clock is (at rest while it holds)."""
        if not self.waits:
            return self._timed(time)
        self._tick(time)
        ref, phase = self._timed(self.clock)
        if self._paused and ref is not self._rest:
            ref = np.concatenate([ref[:3], np.zeros(3)])
        return ref, phase

    def update(self, step: TaskStep) -> None:
        """Record the step's tracking error and the drawn point."""
        ref, _ = self.reference_at(step.time)
        d = step.ee_pos - ref[:3]
        self._err = math.sqrt(d.dot(d))  # np.linalg.norm's operations
        self._last_ee = np.asarray(step.ee_pos, dtype=float).copy()
        _nearer(self.ref, self._last_ee, self._nearest)

    def drawing_error(self) -> float:
        """Mean distance (m) from the reference's samples to the nearest drawn point so far
        ([`drawing_error`][safeshield_env.task.draw_letter.DrawLetter.drawing_error] of the path,
        kept incrementally)."""
        return float(self._nearest.mean())

    def progress(self) -> float:
        """Fraction (in [0, 1]) of the reference's arc length drawn so far (the class
        docstring); 0 before the first step. A reference without length (one point) counts as
        drawn once its points are."""
        if self._length <= 0.0:
            return float(bool(np.all(self._nearest <= PROGRESS_TOLERANCE)))
        drawn = _drawn_length(self._nearest, self._seg, PROGRESS_TOLERANCE)
        return min(float(drawn) / self._length, 1.0)

    def _over(self, step: TaskStep) -> bool:
        return (self.clock if self.waits else step.time) >= self.ref_duration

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
        """``progress`` (0 at reset); after the first step also ``tracking_error`` (m,
        measured EE vs the reference now) and ``drawing_error``."""
        clock = {"reference_time": self.clock} if self.waits else {}
        if self._err is None:
            return {"progress": 0.0, **clock}
        return {
            "tracking_error": self._err,
            "drawing_error": self.drawing_error(),
            "progress": self.progress(),
            **clock,
        }
