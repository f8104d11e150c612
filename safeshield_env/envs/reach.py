"""``SafeShield/Reach-v1``: reach a random target in the shared workspace and rest there (the
core env with the [`Reach`][safeshield_env.task.Reach] task), with the goal-conditioned
``Dict`` observation HER needs as ``GoalConditionedEnv``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.envs.config import make_config
from safeshield_env.envs.core import OBS_BOUND, SafeShieldEnv
from safeshield_env.errors import SafeShieldError
from safeshield_env.sim.robot import SimRobot
from safeshield_env.task.reach import GOAL_SIZE, Reach


class ReachEnv(SafeShieldEnv):
    """Reach a random target (drawn per reset from ``np_random``) and rest there, beside the
    people: the v1 observation, action, ``info`` and termination of
    [`DrawLetterEnv`][safeshield_env.envs.draw_letter.DrawLetterEnv], the ``reach`` task
    ([`Reach`][safeshield_env.task.Reach]: reward, success, ``reach`` config).

    Parameters are [`DrawLetterEnv`][safeshield_env.envs.draw_letter.DrawLetterEnv]'s; ``task``
    is ``reach`` and ``version`` 1.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        config: str | None = None,
        motion: MotionSource | None = None,
        **overrides: Any,
    ):
        cfg = make_config(config, **{"version": 1, "task": "reach", **overrides})
        if cfg.task.kind != "reach" or cfg.goal_observation != self._goal_observation:
            raise SafeShieldError(
                f"{type(self).__name__} is the reach task with goal_observation="
                f"{self._goal_observation}; got task={cfg.task.kind!r}, goal_observation="
                f"{cfg.goal_observation} (make_task_env and gym.make pick the class)"
            )
        super().__init__(cfg, self._make_task, render_mode=render_mode, motion=motion)

    _goal_observation = False

    def _make_task(self, robot: SimRobot) -> Reach:
        return Reach(robot.arm.workspace, self.dt, self.cfg.reward, self.cfg.task.reach)

    def planning_context(self):
        """Raises ``SafeShieldError``: the reach task has no demonstrations."""
        raise SafeShieldError(
            "planning_context: task 'reach' has no demonstrations (a planner needs the drawing "
            "task)"
        )


class GoalConditionedEnv(ReachEnv):
    """``ReachEnv`` with the ``Dict`` observation (``goal_observation=True``):
    ``observation`` (the flat v1 vector), ``achieved_goal`` (the commanded EE state
    ``[x, v]``), ``desired_goal`` (``[target, 0]``), and ``compute_reward``, which HER and
    SB3's checker look for on the unwrapped env (so only this class has it: SB3 takes any env
    with it for a goal env)."""

    _goal_observation = True

    def _observation_space(self) -> gym.spaces.Space:
        flat = super()._observation_space()
        goal = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (GOAL_SIZE,), np.float32)
        return gym.spaces.Dict({"observation": flat, "achieved_goal": goal, "desired_goal": goal})

    def _obs(self) -> dict[str, np.ndarray]:
        x, v = self.integrator.x, self.integrator.v
        return {
            "observation": super()._obs(),
            "achieved_goal": np.concatenate([x, v]).astype(np.float32),
            "desired_goal": self.task.goal().astype(np.float32),
        }

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """The reward of goal pairs (goal-conditioned tasks; vectorised, as HER calls it): the
        task's reward minus the collision penalty of the steps whose ``info["cost"]`` is 1.

        ``info`` is one info dict or a sequence of them (one per goal pair)."""
        reward = self.task.compute_reward(achieved_goal, desired_goal)
        penalty = self.cfg.reward.collision_penalty
        if penalty:
            if isinstance(info, dict):
                cost = float(info.get("cost", 0.0))
            else:
                cost = np.array([float(i.get("cost", 0.0)) for i in info]).reshape(reward.shape)
            reward = reward - self.dt * penalty * cost
        return reward
