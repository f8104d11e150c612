"""``ShieldWrapper``: the ``safeshield_env.shield.shield.Shield`` as a Gymnasium wrapper.

It changes what goes down and what comes up, nothing else: the policy's action goes to the
shield, the shield's decision goes down as the action (an
[`ExactInput`][safeshield_env.robot.command.ExactInput], executed bit for bit as verified), and the
shield's status comes up in the observation's ``shield_active`` / ``failsafe_steps`` slots
and in ``info["shield"]``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import ShieldableEnv, missing_members
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.shield.shield import Check, Decision, PlanState, Shield


class ShieldWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Safety shield around a ``SafeShield/DrawLetter-v0`` env.

    Parameters
    ----------
    env : gymnasium.Env
        The env (``gym.make("SafeShield/DrawLetter-v0", ...)``), possibly wrapped; its
        ``unwrapped`` env must implement [`ShieldableEnv`][safeshield_env.contracts.ShieldableEnv]
        (checked here: a missing member is named).
    config : str, Path, ShieldConfig or dict
        Shield parameters: a name under ``configs/shield`` or a YAML path (default
        ``"default"``: the paper's Table I model protecting the whole body: both arms, torso
        and head, everything the contact monitor sees; ``"paper"`` protects the tracked arm
        only, as the paper does), a [`ShieldConfig`][safeshield_env.shield.ShieldConfig], or a dict
        of overrides of ``default``.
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
    ``step``) and ``executed_action``, and ``tracking_error`` (m, the largest distance of
    a link from its place on the verified joint path in the step, 0 under kinematic control)
    with ``tracking_bound_exceeded`` (the guarantee is void: the env also warns
    [`TrackingBoundExceeded`][safeshield_env.robot.tracking.TrackingBoundExceeded]; the shield
    refuses that step's proposal and grows its bound), ``tracking`` (the ``(tracking_bound,
    settle_time)`` the shield verifies with now). The run-time check of the human model
    ([`AssumptionMonitor`][safeshield_env.shield.human_check.AssumptionMonitor]):
    ``human_outside_model`` (per person of the scene, whether the latest measurement shows them
    outside the model), ``model_violations`` (what was seen, as text) and ``monitored_stop``
    (the shield refuses every proposal until the people have been inside the model for
    ``resume_after``; reason ``human_outside_model``). The last step
    of an episode (terminated or truncated, the env's own time limit and a ``TimeLimit`` inside the
    shield alike) adds ``episode`` with the totals (``outside_model_measurements``: the
    measurements that showed somebody outside the model). ``info["cost_intervention"]`` is 1.0 on a
    substituted step. The env's observation carries ``shield_active`` and, in v1,
    ``failsafe_steps`` (the fail-safe inputs left after this step), written by this wrapper
    on the way up (the env writes 0 there).

    Under ``robot.control: dynamic`` the verification inflates every link capsule (and the EE
    ball) by what ``robot.tracking_bound`` lets the link move, and checks the rest pose after
    every fail-safe stop over ``robot.settle_time`` more. Verification wall times go to
    ``verify_times_ns``, never into ``info`` (that would break determinism checks).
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
        #: The shield itself (plain Python: usable without this wrapper).
        self.shield = Shield.for_env(base, config, model=model, ee_radius=ee_radius)
        self.shield_config = self.shield.config
        self.verifier = self.shield.verifier
        self.intervention_penalty = float(intervention_penalty)
        self.verify_times_ns: list[int] = []
        self._find_slots(env)
        self.stops = 0
        self.steps = 0
        # The last check, keyed on (state epoch, action): a planner's would_verify and the
        # step that follows it with the same action share one verification.
        self._epoch = 0
        self._memo: tuple[tuple[int, bytes], Check] | None = None
        self._tracking = (0.0, 0.0)  # the last step's link error and motion after rest

    def _find_slots(self, env: gym.Env) -> None:
        """The observation's slots of the shield's status (an env without a layout has none)."""
        layout = getattr(env.unwrapped, "layout", None)
        slots = {} if layout is None else layout.slices
        self._active_slot = slots.get("shield_active")
        self._failsafe_slot = slots.get("failsafe_steps")
        space = env.observation_space
        flat_space = space["observation"] if isinstance(space, gym.spaces.Dict) else space
        self._failsafe_high = (
            float(flat_space.high[self._failsafe_slot][0]) if self._failsafe_slot else 0.0
        )

    @property
    def interventions(self) -> int:
        """Proposals replaced so far this episode."""
        return self.shield.interventions

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.shield.reset()
        self._tracking = (0.0, 0.0)
        self.stops = self.steps = 0
        self._epoch += 1  # a new state: no earlier verdict applies
        info["shield"] = self._shield_info(info, None, np.zeros(3))
        return obs, info

    def would_verify(self, action: Any) -> bool:
        """Whether ``step`` would execute ``action`` as it is (the shield's check at the
        current state and measurement), without stepping, counting or timing anything: for
        planners that ask the shield before they propose ([`policies.replanning`][]). The
        verdict of the last call is kept until the state changes, so a ``step`` with the
        same action (bit for bit) does not verify it again."""
        return self._check(action).verified

    def _state(self) -> PlanState:
        base = self.env.unwrapped
        x, v = base.plan_state()
        return PlanState(x, v, base.joint_positions(), base.time, *self._tracking)

    def _check(self, action: Any, state: PlanState | None = None) -> Check:
        # a wrong shape raises here, as in the env (NaN or out of range is a verdict)
        key = (self._epoch, self.shield.proposal(action).tobytes())
        if self._memo is None or self._memo[0] != key:
            state = self._state() if state is None else state
            check = self.shield.check(state, self.env.unwrapped.measurement, action)
            self._memo = (key, check)
        return self._memo[1]

    def step(self, action):
        base = self.env.unwrapped
        state = self._state()  # read once: the check and the decision start here
        check = self._check(action, state)
        decision = self.shield.step(state, base.measurement, action, check)
        if check.input is not None and self.shield.people_present:
            self.verify_times_ns.append(check.time_ns)
        obs, reward, terminated, truncated, info = self.env.step(decision.action)
        self._tracking = (
            float(info.get("link_tracking_error", 0.0)),
            float(info.get("rest_motion_time", 0.0)),
        )
        self._mark(obs, decision)
        self._epoch += 1  # the state moved on: the last verdict no longer applies
        self.steps += 1
        moving_before = bool(np.count_nonzero(state.v))
        if not decision.verified and moving_before and not np.count_nonzero(base.plan_state()[1]):
            self.stops += 1
        if not decision.verified:
            reward = float(reward) - base.dt * self.intervention_penalty
        info["cost_intervention"] = 0.0 if decision.verified else 1.0
        info["shield"] = self._shield_info(info, decision, action)
        if terminated or truncated:
            info["shield"]["episode"] = {
                "steps": self.steps,
                "interventions": self.interventions,
                "stops": self.stops,
                "outside_model_measurements": self.shield.monitor.violating,
            }
        return obs, float(reward), terminated, truncated, info

    def _mark(self, obs: Any, decision: Decision) -> None:
        """The shield's status into the observation's slots (in place): ``shield_active``
        (this step ran a fail-safe input), ``failsafe_steps`` (fail-safe inputs left)."""
        flat = obs["observation"] if isinstance(obs, dict) else obs
        if self._active_slot is not None:
            flat[self._active_slot] = 0.0 if decision.verified else 1.0
        if self._failsafe_slot is not None:
            flat[self._failsafe_slot] = min(float(decision.failsafe_left), self._failsafe_high)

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

    def _shield_info(self, info: dict, decision: Decision | None, action: Any) -> dict:
        """``info["shield"]``: the decision (None at reset: verified, nothing executed)."""
        if decision is None:
            verified, reason, executed, proposed = True, "verified", np.zeros(3), np.zeros(3)
        else:
            verified, reason = decision.verified, decision.reason
            executed = decision.input / self.shield.a_max
            # A copy: the caller may reuse its action buffer, which must not rewrite the log.
            valid = decision.check.input is not None
            proposed = np.array(action, np.float32).reshape(-1) if valid else np.full(3, np.nan)
        monitor = self.shield.monitor
        return {
            # the run-time check of the human model (per person, scene order)
            "human_outside_model": [bool(o) for o in monitor.outside],
            "model_violations": [str(v) for v in monitor.violations],
            "monitored_stop": bool(self.shield.people_present and monitor.holding),
            "tracking": self.shield.tracking,
            # the arm vs the verified joint path (m, this step; control: dynamic), from the
            # env's info (an env that reports none executes its path exactly)
            "tracking_error": float(info.get("link_tracking_error", 0.0)),
            "tracking_bound_exceeded": bool(info.get("tracking_bound_exceeded", False)),
            "verified": bool(verified),
            "intervened": not verified,
            "interventions": int(self.interventions),
            "stops": int(self.stops),
            "reason": str(reason),
            "proposed_action": np.asarray(proposed, dtype=np.float32),
            "executed_action": np.asarray(executed, dtype=np.float32),
        }


def shield_of(env: Any) -> ShieldWrapper | None:
    """The [`ShieldWrapper`][safeshield_env.shield.wrapper.ShieldWrapper] in ``env``'s wrapper chain
    (``gym.make`` puts Gymnasium's own wrappers around it), or None if the env is not shielded."""
    e = env
    while e is not None:
        if isinstance(e, ShieldWrapper):
            return e
        e = getattr(e, "env", None)
    return None
