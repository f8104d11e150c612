"""The task contract (panda-gym's split): the env is robot + human(s) + task, and the task owns
the reference, the reward and the success test.

A task sees the robot only through [`TaskStep`][safeshield_env.task.base.TaskStep], the state after
each control step; it draws its randomness (targets) from the env's ``np_random`` at
[`Task.reset`][safeshield_env.task.base.Task.reset].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class TaskStep:
    """The robot after one control step, as a task reads it.

    Attributes
    ----------
    time : float
        Env time (s) after the step.
    dt : float
        Control period (s).
    ee_pos, ee_vel : ndarray, shape (3,)
        Measured EE position (m) and velocity (m/s), as the observation holds them (float32).
    cmd_pos, cmd_vel : ndarray, shape (3,)
        Commanded EE state of the double integrator (``env.plan_state()``).
    action : ndarray, shape (3,)
        The executed input as a fraction of ``a_max`` (the applied, saturated input).
    """

    time: float
    dt: float
    ee_pos: np.ndarray
    ee_vel: np.ndarray
    cmd_pos: np.ndarray
    cmd_vel: np.ndarray
    action: np.ndarray


@runtime_checkable
class Task(Protocol):
    """What the env needs of a task.

    Attributes
    ----------
    name : str
        The task's name (``"draw_letter"``, ``"reach"``).
    goal_conditioned : bool
        Whether the task has a goal that [`goal`][safeshield_env.task.base.Task.goal] returns and
        ``compute_reward`` rewards (the ``Dict`` observation and HER need it).
    """

    name: str
    goal_conditioned: bool

    def reset(self, np_random: np.random.Generator) -> np.ndarray:
        """Start an episode (draw targets from ``np_random``); returns the EE start (m)."""
        ...

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` (6,) and phase in [0, 1] at env ``time``."""
        ...

    def update(self, step: TaskStep) -> None:
        """Record one control step (tasks whose success depends on the history keep it)."""
        ...

    def is_success(self, step: TaskStep) -> bool:
        """Whether the task is done after ``step`` (called after
        [`update`][safeshield_env.task.base.Task.update])."""
        ...

    def reward(self, step: TaskStep, success: bool) -> float:
        """The task's reward for ``step`` (per-second terms times ``dt``; a success bonus once)."""
        ...

    def progress(self) -> float:
        """How much of the task is done, in [0, 1] (``info["progress"]``; 0 at reset)."""
        ...

    def goal(self) -> np.ndarray | None:
        """The desired goal (goal-conditioned tasks), else None."""
        ...

    def info(self) -> dict[str, Any]:
        """Task figures for ``info`` after the last [`update`][safeshield_env.task.base.Task.update]
        (e.g. tracking errors)."""
        ...
