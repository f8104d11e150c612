"""The ``Reach`` task: bring the EE to rest at a random target in the shared workspace."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from safeshield_env.config import require
from safeshield_env.errors import ConfigError
from safeshield_env.task.base import TaskStep

if TYPE_CHECKING:
    from safeshield_env.envs.config import RewardConfig

#: Width of a goal: commanded EE position (3) and velocity (3).
GOAL_SIZE = 6
#: Rejection-sampling attempts for a target far enough from the start.
_MAX_DRAWS = 1000


@dataclass(frozen=True)
class ReachConfig:
    """Parameters of [`Reach`][safeshield_env.task.reach.Reach].

    Attributes
    ----------
    tolerance : float
        Distance (m) of the commanded EE from the target within which, at rest, it is reached.
    speed_tolerance : float
        Commanded EE speed (m/s) below which it counts as at rest.
    margin : float
        Targets are drawn uniformly in the arm's workspace box shrunk by this (m) on every side.
    min_distance : float
        Targets are at least this far (m) from the start (the workspace box's centre).
    """

    tolerance: float = 0.02
    speed_tolerance: float = 0.01
    margin: float = 0.03
    min_distance: float = 0.1

    def __post_init__(self) -> None:
        for name in ("tolerance", "speed_tolerance"):
            require(getattr(self, name) > 0, name, f"must be > 0, got {getattr(self, name)}")
        for name in ("margin", "min_distance"):
            require(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")


class Reach:
    """Reach a random target and rest there: goal-conditioned (panda-gym's ``Reach``).

    The goal is a commanded EE state ``[x, v]`` (6,): the desired goal is ``[target, 0]``, the
    achieved goal the double integrator's ``[x_cmd, v_cmd]`` (so "at rest" is part of the goal
    and HER's relabelled goals are states the robot did reach). Targets are drawn at every
    reset from the env's ``np_random``, uniformly in the arm's workspace box shrunk by
    ``margin``, at least ``min_distance`` from the start (the box's centre).

    Reward per step (a function of the goals only, so
    [`compute_reward`][safeshield_env.task.reach.Reach.compute_reward] recomputes it for HER): ``-dt
    [w_pos (|x - g| / pos_scale)^2 + w_vel |v - g_v|^2]``, plus ``success_bonus`` on success (the
    episode ends there). Success: ``|x - g| < tolerance`` and ``|v - g_v| < speed_tolerance``.

    Progress (``info["progress"]``, in [0, 1], 0 at reset): ``1 - clip(d / d0, 0, 1)`` with
    ``d`` the commanded EE's distance to the target and ``d0`` the start's (1 at the target;
    it falls again when the EE moves away).

    Parameters
    ----------
    workspace : (ndarray, ndarray)
        The arm's workspace box ``(low, high)`` (m).
    dt : float
        Control period (s).
    reward : RewardConfig
        Weights (``w_pos``, ``pos_scale``, ``w_vel``, ``success_bonus``).
    config : ReachConfig
        Tolerances and the target distribution.
    """

    name = "reach"
    goal_conditioned = True

    def __init__(
        self,
        workspace: tuple[np.ndarray, np.ndarray],
        dt: float,
        reward: RewardConfig,
        config: ReachConfig,
    ):
        lo, hi = (np.asarray(b, dtype=float) for b in workspace)
        self.low, self.high = lo + config.margin, hi - config.margin
        if np.any(self.low >= self.high):
            raise ConfigError(
                f"reach.margin: {config.margin} m leaves no room in the workspace box "
                f"{lo.tolist()} .. {hi.tolist()}"
            )
        self.start = 0.5 * (lo + hi)
        far = np.maximum(np.abs(self.low - self.start), np.abs(self.high - self.start))
        if float(np.linalg.norm(far)) <= config.min_distance:
            raise ConfigError(
                f"reach.min_distance: no target of the workspace box is {config.min_distance} m "
                "from its centre"
            )
        self.dt = float(dt)
        self.weights = reward
        self.config = config
        self.target = self.start.copy()
        self._distance: float | None = None
        self._initial = 0.0  # the start's distance to the target (m)

    def reset(self, np_random: np.random.Generator) -> np.ndarray:
        """Draw the episode's target; returns the start (the workspace box's centre)."""
        for _ in range(_MAX_DRAWS):
            target = np_random.uniform(self.low, self.high)
            if np.linalg.norm(target - self.start) >= self.config.min_distance:
                break
        self.target = target
        self._distance = None
        self._initial = float(np.linalg.norm(self.start - target))
        return self.start.copy()

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """The target at rest, phase 1 (the whole episode is the approach)."""
        return np.concatenate([self.target, np.zeros(3)]), 1.0

    def goal(self) -> np.ndarray:
        """Desired goal ``[target, 0]`` (6,)."""
        return np.concatenate([self.target, np.zeros(3)])

    @staticmethod
    def achieved_goal(step: TaskStep) -> np.ndarray:
        """Achieved goal: the commanded EE state ``[x_cmd, v_cmd]`` (6,)."""
        return np.concatenate([step.cmd_pos, step.cmd_vel])

    def update(self, step: TaskStep) -> None:
        """Record the distance to the target (success and reward need no history)."""
        self._distance = float(np.linalg.norm(step.cmd_pos - self.target))

    def success_of(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """Success of goal pairs (vectorised over leading axes)."""
        achieved, desired = np.asarray(achieved, float), np.asarray(desired, float)
        d = np.linalg.norm(achieved[..., :3] - desired[..., :3], axis=-1)
        s = np.linalg.norm(achieved[..., 3:] - desired[..., 3:], axis=-1)
        return (d < self.config.tolerance) & (s < self.config.speed_tolerance)

    def compute_reward(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """The reward above for goal pairs (vectorised over leading axes)."""
        achieved, desired = np.asarray(achieved, float), np.asarray(desired, float)
        w = self.weights
        d = np.linalg.norm(achieved[..., :3] - desired[..., :3], axis=-1)
        dv2 = np.sum((achieved[..., 3:] - desired[..., 3:]) ** 2, axis=-1)
        r = -self.dt * (w.w_pos * (d / w.pos_scale) ** 2 + w.w_vel * dv2)
        return r + w.success_bonus * self.success_of(achieved, desired)

    def _goals(self, step: TaskStep) -> tuple[np.ndarray, np.ndarray]:
        # As the Dict observation holds them (float32): then compute_reward of the observed
        # goals is the step's reward exactly, as HER and SB3's checker require.
        return (
            self.achieved_goal(step).astype(np.float32),
            self.goal().astype(np.float32),
        )

    def is_success(self, step: TaskStep) -> bool:
        """Within ``tolerance`` of the target and at rest."""
        return bool(self.success_of(*self._goals(step)))

    def reward(self, step: TaskStep, success: bool) -> float:
        """The reward above (``success`` is recomputed from the goals, the same test)."""
        return float(self.compute_reward(*self._goals(step)))

    def progress(self) -> float:
        """``1 - clip(distance / initial distance, 0, 1)`` (the class docstring): 0 at reset,
        1 at the target (a target at the start counts as reached)."""
        if self._distance is None:
            return 0.0
        if self._initial <= 0.0:
            return 1.0
        return 1.0 - min(max(self._distance / self._initial, 0.0), 1.0)

    def info(self) -> dict[str, Any]:
        """``progress`` (0 at reset); after the first step also ``distance``: commanded EE to
        the target (m)."""
        if self._distance is None:
            return {"progress": 0.0}
        return {"distance": self._distance, "progress": self.progress()}
