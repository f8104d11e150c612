"""``ShieldWrapper``: executes only verified inputs (paper Sec. II, Alg. 1).

Each step, the proposal (the policy's action) is verified together with the fail-safe stop that
would follow it (:class:`~safeshield_env.shield.verifier.Verifier`). Verified: the proposal is
executed and the plan's stop becomes the current fail-safe. Not verified (a collision with the
reachable occupancy, a NaN/inf or out-of-bounds proposal, an unknown human): the next input of
the fail-safe verified earlier is executed; once it is used up the robot is at rest and holds
still. So no input is executed without prior verification.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import ShieldableEnv, missing_members
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.human.motion import person_prefixes
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.human_check import check_human
from safeshield_env.shield.verifier import Verifier

#: Slack on the action bounds [-1, 1] before a proposal counts as invalid (float rounding).
ACTION_TOL = 1e-6


class ShieldWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Safety shield around a ``SafeShield/DrawLetter-v0`` env.

    Parameters
    ----------
    env : gymnasium.Env
        The env (``gym.make("SafeShield/DrawLetter-v0", ...)``), possibly wrapped; its
        ``unwrapped`` env must implement :class:`~safeshield_env.contracts.ShieldableEnv`
        (checked here: a missing member is named).
    config : str, Path, ShieldConfig or dict
        Shield parameters: a name under ``configs/shield`` or a YAML path (default
        ``"default"``: the paper's Table I model protecting the whole body: both arms, torso
        and head, everything the contact monitor sees; ``"paper"`` protects the tracked arm
        only, as the paper does), a :class:`ShieldConfig`, or a dict of overrides of
        ``default``.
    model : {"body", "arm", None}
        Overrides the config's protected parts when given.
    ee_radius : float, optional
        Radius of the robot ball. Default: the larger of the config's ``ee_radius`` and the
        robot's own ball (``ShieldableEnv.ee_ball``), which encloses
        the hand, the last link and the link before it, plus the arm's tracking error. The
        ball's centre is the EE point plus the robot's ``ball_offset``.
    intervention_penalty : float
        Penalty per second of substituted steps: ``dt * intervention_penalty`` is subtracted
        from the reward on every step whose proposal was replaced (so returns do not change
        with the control rate). The same steps have ``info["cost_intervention"] = 1.0``.

    Notes
    -----
    Every person of the env's scene is protected: the config's ``people`` is set from the
    keypoint names of ``env.unwrapped.motion`` (person 0 unprefixed, then ``p1/``, ...).

    ``info["shield"]`` per step: ``verified``, ``intervened``, ``interventions`` (steps replaced
    so far this episode), ``stops`` (times the shield brought the moving robot to rest),
    ``reason`` (the verdict's), ``proposed_action`` (a copy of the action passed to
    :meth:`step`) and ``executed_action``, and ``tracking_error`` (m, the largest distance of
    a link from its place on the verified joint path in the step, 0 under kinematic control)
    with ``tracking_bound_exceeded`` (the guarantee is void: the env also warns
    :class:`~safeshield_env.robot.tracking.TrackingBoundExceeded`). The last step of an
    episode (terminated or truncated, the env's own time limit and a ``TimeLimit`` inside the
    shield alike) adds ``episode`` with the totals. ``info["cost_intervention"]`` is 1.0 on a
    substituted step. The env's observation carries ``shield_active`` and, in v1,
    ``failsafe_steps`` (the fail-safe inputs left after this step), set through the env's
    ``set_shield_status``.

    Under ``robot.control: dynamic`` the verification inflates every link capsule (and the EE
    ball) by what ``robot.tracking_bound`` lets the link move, and checks the rest pose after
    every fail-safe stop over ``robot.settle_time`` more. Verification wall times go to
    :attr:`verify_times_ns`, never into ``info`` (that would break determinism checks).
    """

    def __init__(
        self,
        env: gym.Env,
        config: Any = "default",
        model: str | None = None,
        ee_radius: float | None = None,
        intervention_penalty: float = 0.0,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self,
            config=config,
            model=model,
            ee_radius=ee_radius,
            intervention_penalty=intervention_penalty,
        )
        gym.Wrapper.__init__(self, env)
        base: ShieldableEnv = env.unwrapped
        missing = missing_members(base, ShieldableEnv)
        if missing:
            raise SafeShieldError(
                f"ShieldWrapper needs an env implementing safeshield_env.contracts.ShieldableEnv; "
                f"{type(base).__name__} lacks {missing}"
            )
        if not intervention_penalty >= 0:
            raise ConfigError(f"intervention_penalty: must be >= 0, got {intervention_penalty}")
        overrides: dict[str, Any] = {}
        if model is not None:
            overrides["model"] = model
        if ee_radius is not None:
            overrides["ee_radius"] = float(ee_radius)
        if base.motion is not None:
            # Every person of the scene is protected (person 0 unprefixed, then p1/, ...).
            overrides["people"] = person_prefixes(base.motion.names)
        cfg = _load_config(config, overrides)
        self.ball_offset, ball_radius = base.ee_ball()
        if ee_radius is None and cfg.ee_radius < ball_radius:
            cfg = _load_config(cfg, {"ee_radius": ball_radius})
        self.shield_config = cfg
        check_human(cfg, base.motion)
        noise = base.sensor_config.pos_noise
        if self.shield_config.dy < noise:
            raise ConfigError(
                f"shield.dy ({self.shield_config.dy} m) must be >= the sensor's pos_noise "
                f"({noise} m), or the reachable set is not sound"
            )
        r = base.robot_config
        # The arm's tracking error under dynamic control (0 for kinematic): every link capsule
        # inflated by it, and the settle interval after every stop.
        bound, settle = r.tracking()
        # The env clips per axis to a_max; the verifier bounds the Euclidean norm.
        self.verifier = Verifier(
            self.shield_config,
            base.dt,
            r.a_brake,
            a_max=float(np.sqrt(3.0)) * r.a_max,
            robot=base.robot_model,
            tracking_bound=bound,
            settle_time=settle,
        )
        self.verifier.warmup()
        self.intervention_penalty = float(intervention_penalty)
        self.verify_times_ns: list[int] = []
        self._failsafe = np.zeros((0, 3))
        self._next = 0
        self.interventions = 0
        self.stops = 0
        self.steps = 0
        # The last verdict, keyed on (state epoch, action): a planner's would_verify and the
        # step that follows it with the same action share one verification.
        self._epoch = 0
        self._memo: tuple[tuple[int, bytes], tuple, int] | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        # At reset the robot is at rest: "hold still" is the (trivially verified) fail-safe.
        self._failsafe = np.zeros((0, 3))
        self._next = 0
        self.interventions = self.stops = self.steps = 0
        self._epoch += 1  # a new state: no earlier verdict applies
        info["shield"] = self._shield_info(True, False, "verified", np.zeros(3), np.zeros(3))
        return obs, info

    def would_verify(self, action: Any) -> bool:
        """Whether :meth:`step` would execute ``action`` as it is (the shield's check at the
        current state and measurement), without stepping, counting or timing anything: for
        planners that ask the shield before they propose (:mod:`policies.replanning`). The
        verdict of the last call is kept until the state changes, so a :meth:`step` with the
        same action (bit for bit) does not verify it again."""
        return self._verify(action, record=False)[0]

    def _verify(
        self, action: Any, record: bool = True
    ) -> tuple[bool, str, np.ndarray | None, np.ndarray]:
        """(verified, reason, proposal input or None, stop inputs after it)."""
        base = self.env.unwrapped
        try:
            a = np.asarray(action, dtype=float).reshape(-1)
            bad = a.shape != (3,) or not (np.abs(a) <= 1.0 + ACTION_TOL).all()
            u = None if bad else base.input_from_action(a)
        except (SafeShieldError, TypeError, ValueError):
            u = None
        if u is None:  # NaN/inf (comparisons are False), out of bounds, wrong shape
            return False, "invalid_input", None, np.zeros((0, 3))
        x, v = base.plan_state()
        if self.shield_config.robot_model == "ee":
            x = x + self.ball_offset  # the ball translates with the EE (fixed orientation)
        if not base.human_present:  # no human in the scene: nothing to protect
            return True, "verified", u, self.verifier.plan_inputs(x, v, u)[1:]
        key = (self._epoch, a.tobytes())
        if self._memo is not None and self._memo[0] == key:
            result, dt_ns = self._memo[1], self._memo[2]
        else:
            t0 = time.perf_counter_ns()
            verdict = self.verifier.verify(
                x, v, u, base.measurement, base.time, q=base.joint_positions()
            )
            dt_ns = time.perf_counter_ns() - t0
            result = (verdict.verified, verdict.reason, u, verdict.stop_inputs)
            self._memo = (key, result, dt_ns)
        if record:  # the step's own check (timed once, when it was computed)
            self.verify_times_ns.append(dt_ns)
        return result

    def step(self, action):
        base = self.env.unwrapped
        a_max = base.robot_config.a_max
        verified, reason, u, stop = self._verify(action)
        moving_before = bool(np.count_nonzero(base.plan_state()[1]))
        if verified:
            self._failsafe, self._next = stop, 0
            executed = u
        else:
            self.interventions += 1
            if self._next < len(self._failsafe):
                executed = self._failsafe[self._next]
                self._next += 1
            else:
                executed = np.zeros(3)  # the fail-safe is used up: at rest, hold still
        # A copy: the caller may reuse its action buffer, which must not rewrite the log.
        proposed = (
            np.array(action, dtype=np.float32).reshape(-1)
            if u is not None
            else (np.full(3, np.nan, np.float32))
        )
        # The env executes exactly the verified input; the action passed along the wrapper chain
        # is its normalised value, for the wrappers and checkers in between.
        base.command_input(executed)
        base.set_shield_status(not verified, len(self._failsafe) - self._next)
        obs, reward, terminated, truncated, info = self.env.step(executed / a_max)
        self._epoch += 1  # the state moved on: the last verdict no longer applies
        self.steps += 1
        if not verified and moving_before and not np.count_nonzero(base.plan_state()[1]):
            self.stops += 1
        if not verified:
            reward = float(reward) - base.dt * self.intervention_penalty
        info["cost_intervention"] = 0.0 if verified else 1.0
        info["shield"] = self._shield_info(
            verified, not verified, reason, proposed, (executed / a_max).astype(np.float32)
        )
        if terminated or truncated:
            info["shield"]["episode"] = {
                "steps": self.steps,
                "interventions": self.interventions,
                "stops": self.stops,
            }
        return obs, float(reward), terminated, truncated, info

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """The env's goal reward (goal-conditioned envs, for HER) minus this wrapper's
        intervention penalty on the steps whose ``info["cost_intervention"]`` is 1."""
        base = self.env.unwrapped
        if not hasattr(base, "compute_reward"):
            raise SafeShieldError(f"compute_reward: {type(base).__name__} has no goal")
        reward = base.compute_reward(achieved_goal, desired_goal, info)
        if self.intervention_penalty:
            if isinstance(info, dict):
                cost = float(info.get("cost_intervention", 0.0))
            else:
                cost = np.array([float(i.get("cost_intervention", 0.0)) for i in info])
                cost = cost.reshape(np.shape(reward))
            reward = reward - base.dt * self.intervention_penalty * cost
        return reward

    def _shield_info(self, verified, intervened, reason, proposed, executed) -> dict:
        # the arm vs the verified joint path (m, this step; control: dynamic); an env
        # without a tracking monitor executes its path exactly
        mon = getattr(self.env.unwrapped, "tracking", None)
        return {
            "tracking_error": float(mon.step_error) if mon is not None else 0.0,
            "tracking_bound_exceeded": bool(mon.step_exceeded) if mon is not None else False,
            "verified": bool(verified),
            "intervened": bool(intervened),
            "interventions": int(self.interventions),
            "stops": int(self.stops),
            "reason": str(reason),
            "proposed_action": np.asarray(proposed, dtype=np.float32),
            "executed_action": np.asarray(executed, dtype=np.float32),
        }


def shield_of(env: Any) -> ShieldWrapper | None:
    """The :class:`ShieldWrapper` in ``env``'s wrapper chain (``gym.make`` puts Gymnasium's own
    wrappers around it), or None if the env is not shielded."""
    e = env
    while e is not None:
        if isinstance(e, ShieldWrapper):
            return e
        e = getattr(e, "env", None)
    return None


def _load_config(config: Any, overrides: dict[str, Any]) -> ShieldConfig:
    """A ShieldConfig from a name/path, a ShieldConfig, or a dict of overrides of ``default``."""
    if isinstance(config, ShieldConfig):
        return dataclasses.replace(config, **overrides) if overrides else config
    if isinstance(config, dict):
        return ShieldConfig.load("default", **{**config, **overrides})
    return ShieldConfig.load(config, **overrides)
