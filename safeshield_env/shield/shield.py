"""The shield as a plain object (sara-shield's ``SafetyShield``): it owns the fail-safe state and
answers, for a proposal, "verified, execute it" or "here is the input to execute instead".

Each step, the proposal is verified together with the fail-safe stop that would follow it
([`Verifier`][safeshield_env.shield.verifier.Verifier]). Verified: the proposal is executed and
the plan's stop becomes the current fail-safe. Not verified (a collision with the reachable
occupancy, a NaN/inf or out-of-range proposal, an unknown human): the next input of the
fail-safe verified earlier is executed; once it is used up the robot is at rest and holds
still. So no input is executed without prior verification (paper Sec. II, Alg. 1).

The shield also checks, at every step, the two assumptions the verification rests on, and
refuses every proposal while either fails (so the fail-safe stop runs, then the robot holds):

- the people inside the human model
  ([`AssumptionMonitor`][safeshield_env.shield.human_check.AssumptionMonitor], reason
  ``human_outside_model``; ``ShieldConfig.on_outside_model``), until they have been back inside
  for ``ShieldConfig.resume_after``;
- under ``control: dynamic``, the arm within the tracking bound and settle time the
  verification inflates it by (the ``PlanState``'s figures from the last step, reason
  ``tracking_bound_exceeded``): the step it is seen the proposal is refused, and from the next
  the shield verifies with the bound grown to 1.5 times the error seen (the settle time to 1.5
  times the motion seen after rest), for the rest of its life.

No simulator is needed: ``Shield`` takes the robot's plan state and the people's latest
measurement and returns a ``Decision``. [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper]
adapts it to Gymnasium; a planner or a real robot's loop can use it directly.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeshield_env.contracts import ShieldableEnv
from safeshield_env.errors import ConfigError
from safeshield_env.human.motion import person_prefixes
from safeshield_env.human.sensor import Measurement
from safeshield_env.robot.command import ActionMap, ExactInput, check_action
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.tracking import TrackingOutsideEnvelope
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.human_check import AssumptionMonitor, check_human
from safeshield_env.shield.verifier import REASONS, Verifier

#: Slack on the action bounds [-1, 1] before a proposal counts as invalid (float rounding).
ACTION_TOL = 1e-6
_NO_STOP = np.zeros((0, 3))
_NO_STOP.flags.writeable = False
#: Every verdict of ``Shield.check``: the verifier's and the two assumption checks'.
SHIELD_REASONS: tuple[str, ...] = REASONS + ("human_outside_model", "tracking_bound_exceeded")
#: Margin on the error seen when the tracking bound (or settle time) grows after a flag: the
#: same as on the measured figures (``safeshield_env.robot.config.DYNAMIC_TRACKING``).
TRACKING_GROWTH = 1.5


@dataclass(frozen=True)
class PlanState:
    """The robot where the next plan starts.

    Attributes
    ----------
    x, v : ndarray, shape (3,)
        Commanded EE position (m) and velocity (m/s).
    q : ndarray or None
        Joint angles (rad) where the controller starts (``robot_reach: links``).
    time : float
        Clock (s) of the measurements' stamps.
    tracking_error : float
        How the arm tracked in the step that led here (``control: dynamic``; 0 otherwise): the
        largest distance (m) of a link from its place on the verified path
        (``info["link_tracking_error"]``).
    rest_motion_time : float
        How long (s) the commanded path had been at rest when the arm was last seen moving in
        that step (``info["rest_motion_time"]``; 0 if it was not).
    """

    x: np.ndarray
    v: np.ndarray
    q: np.ndarray | None
    time: float
    tracking_error: float = 0.0
    rest_motion_time: float = 0.0


@dataclass(frozen=True)
class Check:
    """A proposal's verdict at one state (``Shield.check``); nothing is executed.

    ``input`` is the proposal's EE input (m/s^2; None for an invalid proposal), ``stop`` the
    fail-safe stop after it, ``time_ns`` the verification's wall time.
    """

    verified: bool
    reason: str
    input: np.ndarray | None
    stop: np.ndarray
    time_ns: int = 0


@dataclass(frozen=True)
class Decision:
    """What to execute this step (``Shield.step``).

    Attributes
    ----------
    action : ExactInput
        The action to pass to the env: its value is ``input / a_max``, and an env that honours
        [`ExactInput`][safeshield_env.robot.command.ExactInput] executes ``input`` bit for bit.
    input : ndarray, shape (3,)
        The EE input (m/s^2): the proposal's when verified, else the fail-safe's next (zero
        once it is used up: at rest, hold still).
    verified, reason
        The proposal's verdict (``reason`` one of ``SHIELD_REASONS``).
    failsafe_left : int
        Fail-safe inputs left after this step.
    check : Check
        The verification behind it.
    """

    action: ExactInput
    input: np.ndarray
    verified: bool
    reason: str
    failsafe_left: int
    check: Check


class Shield:
    """Verifies proposals and keeps the fail-safe stop (no simulator in it).

    Parameters
    ----------
    config : ShieldConfig
        The human models, protected parts and robot model.
    dt : float
        Control period (s).
    robot : RobotConfig
        The robot's limits (``a_max``, ``v_max``, ``a_brake``) and tracking figures.
    robot_model : RobotModel
        Kinematics and controller (``robot_reach: links`` predicts every link with it).
    workspace : tuple of ndarray
        The box the commanded EE is kept in (the actions' saturation).
    ee_ball_offset : ndarray, shape (3,)
        Centre of the EE model's ball, from the commanded EE (``robot_reach: ee``).
    people_present : bool
        Whether anybody is there to protect (False: every valid proposal is verified).
    """

    def __init__(
        self,
        config: ShieldConfig,
        dt: float,
        robot: RobotConfig,
        robot_model: RobotModel,
        workspace: tuple[np.ndarray, np.ndarray],
        ee_ball_offset: np.ndarray | None = None,
        people_present: bool = True,
    ):
        self.config = config
        self.a_max = float(robot.a_max)
        self.actions = ActionMap(dt, robot.a_max, robot.v_max, workspace)
        offset = np.zeros(3) if ee_ball_offset is None else ee_ball_offset
        self.ball_offset = np.asarray(offset, dtype=float)
        self.people_present = bool(people_present)
        self._dt, self._a_brake, self._robot_model = dt, robot.a_brake, robot_model
        gaps = robot.envelope_gaps(1.0 / dt)
        if gaps:
            msg = (
                f"robot {robot.name!r} under control: dynamic is outside the envelope its "
                f"tracking bound was measured in ({'; '.join(gaps)}): measure it for this "
                "configuration (benchmarks/tracking_bound.py) and set robot.tracking_bound and "
                "robot.settle_time; the shield grows them when the arm is seen beyond them"
            )
            if config.strict:
                raise ConfigError(f"shield.strict: {msg}")
            warnings.warn(msg, TrackingOutsideEnvelope, stacklevel=3)
        # The arm's tracking error under dynamic control (0 for kinematic): every link capsule
        # inflated by it, and the settle interval after every stop.
        self._build_verifier(*robot.tracking())
        self._stay_at_rest = False  # the arm was seen beyond any finite bound
        #: The run-time check of the human model's assumptions.
        self.monitor = AssumptionMonitor(config)
        self.reset()

    def _build_verifier(self, bound: float, settle: float) -> None:
        # The env clips per axis to a_max; the verifier bounds the Euclidean norm.
        self.verifier = Verifier(
            self.config,
            self._dt,
            self._a_brake,
            a_max=float(np.sqrt(3.0)) * self.a_max,
            robot=self._robot_model,
            tracking_bound=bound,
            settle_time=settle,
        )
        self.verifier.warmup()

    @property
    def tracking(self) -> tuple[float, float]:
        """``(tracking_bound m, settle_time s)`` the verification assumes now (grown from the
        robot's after a flag)."""
        return self.verifier.tracking_bound, self.verifier.settle_time

    @classmethod
    def for_env(
        cls,
        env: ShieldableEnv,
        config: Any = "default",
        model: str | None = None,
        ee_radius: float | None = None,
    ) -> Shield:
        """The shield of an env ([`ShieldableEnv`][safeshield_env.contracts.ShieldableEnv], read
        once): every person of its scene protected, the EE ball at least the robot's own, the
        recorded people checked against the model, ``dy`` against the sensor's noise.

        ``config``: a preset name under ``configs/shield``, a YAML path, a
        [`ShieldConfig`][safeshield_env.shield.ShieldConfig], or a dict of overrides of ``default``;
        ``model`` and ``ee_radius`` override it."""
        overrides: dict[str, Any] = {}
        if model is not None:
            overrides["model"] = model
        if ee_radius is not None:
            overrides["ee_radius"] = float(ee_radius)
        if env.motion is not None:
            # Every person of the scene is protected (person 0 unprefixed, then p1/, ...).
            overrides["people"] = person_prefixes(env.motion.names)
        cfg = load_config(config, overrides)
        offset, ball_radius = env.ee_ball()
        if ee_radius is None and cfg.ee_radius < ball_radius:
            cfg = load_config(cfg, {"ee_radius": ball_radius})
        check_human(cfg, env.motion, getattr(env, "scenario", None))
        noise = env.sensor_config.pos_noise
        if cfg.dy < noise:
            raise ConfigError(
                f"shield.dy ({cfg.dy} m) must be >= the sensor's pos_noise ({noise} m), or the "
                "reachable set is not sound"
            )
        return cls(
            cfg, env.dt, env.robot_config, env.robot_model, env.workspace, offset,
            people_present=env.human_present,
        )  # fmt: skip

    def reset(self) -> None:
        """A new episode: the robot at rest, so "hold still" is the (trivially verified)
        fail-safe."""
        self._failsafe = _NO_STOP
        self._next = 0
        #: Proposals replaced so far this episode.
        self.interventions = 0
        self.monitor.reset()

    @property
    def failsafe_left(self) -> int:
        """Fail-safe inputs left (0: at rest, or nothing verified to fall back on)."""
        return len(self._failsafe) - self._next

    @staticmethod
    def proposal(action: Any) -> np.ndarray:
        """``action`` as a float array of shape (3,). Raises
        [`SafeShieldError`][safeshield_env.errors.SafeShieldError] for an action that is not three
        numbers, as the env does (NaN, inf or out of range is a verdict, not an error)."""
        return check_action(action, finite=False)

    def check(self, state: PlanState, measurement: Measurement | None, action: Any) -> Check:
        """Whether ``action`` would be executed as it is at ``state``. The plan and the fail-safe
        do not change; the assumption monitor reads ``measurement`` (once per stamp, so asking
        again changes nothing).

        Raises [`SafeShieldError`][safeshield_env.errors.SafeShieldError] for an action that is not
        three numbers (as the env does); NaN, inf or out of ``[-1, 1]`` is a verdict
        (``invalid_input``): the fail-safe runs."""
        a = self.proposal(action)
        if not (np.abs(a) <= 1.0 + ACTION_TOL).all():  # NaN/inf compare False
            return Check(False, "invalid_input", None, _NO_STOP)
        u = self.actions.input(state.x, state.v, a)
        x = state.x
        if self.config.robot_reach == "ee":
            x = x + self.ball_offset  # the ball translates with the EE (fixed orientation)
        if not self.people_present:  # nobody in the scene: nothing to protect
            return Check(True, "verified", u, self.verifier.plan_inputs(x, state.v, u)[1:])
        self.monitor.observe(measurement)
        if self.monitor.holding:
            return Check(False, "human_outside_model", u, _NO_STOP)
        if self._tracking_failed(state):
            return Check(False, "tracking_bound_exceeded", u, _NO_STOP)
        t0 = time.perf_counter_ns()
        verdict = self.verifier.verify(x, state.v, u, measurement, state.time, q=state.q)
        dt_ns = time.perf_counter_ns() - t0
        return Check(verdict.verified, verdict.reason, u, verdict.stop_inputs, dt_ns)

    def step(
        self,
        state: PlanState,
        measurement: Measurement | None,
        action: Any,
        check: Check | None = None,
    ) -> Decision:
        """The input to execute for the proposal ``action`` at ``state``: the proposal when
        verified (its stop becomes the fail-safe), else the fail-safe's next input.
        ``check``: this state's ``check`` of ``action``, when already made."""
        c = self.check(state, measurement, action) if check is None else check
        if c.reason == "tracking_bound_exceeded" and not self._stay_at_rest:
            self._grow_tracking(state)
        if c.verified:
            self._failsafe, self._next = c.stop, 0
            u = c.input
        else:
            self.interventions += 1
            if self._next < len(self._failsafe):
                u = self._failsafe[self._next]
                self._next += 1
            else:
                u = np.zeros(3)  # the fail-safe is used up: at rest, hold still
        action_out = ExactInput.of(u, self.a_max)
        return Decision(action_out, action_out.input, c.verified, c.reason, self.failsafe_left, c)

    def _tracking_failed(self, state: PlanState) -> bool:
        """Whether the arm left the bound or settle time the verification assumes (NaN too)."""
        bound, settle = self.tracking
        return self._stay_at_rest or not (
            state.tracking_error <= bound + 1e-12 and state.rest_motion_time <= settle + 1e-12
        )

    def _grow_tracking(self, state: PlanState) -> None:
        """The verification's bound and settle time grown to what the arm was seen to need
        (``TRACKING_GROWTH`` times it); a figure that is not finite can not be covered by any
        inflation: the robot then stays at rest (nothing is verified again)."""
        bound, settle = self.tracking
        err, rest = float(state.tracking_error), float(state.rest_motion_time)
        if not (np.isfinite(err) and np.isfinite(rest)):
            bound = settle = np.inf
        else:
            bound = max(bound, TRACKING_GROWTH * err) if err > bound else bound
            settle = max(settle, TRACKING_GROWTH * rest) if rest > settle else settle
        self._stay_at_rest = not (np.isfinite(bound) and np.isfinite(settle))
        then = (
            "nothing is verified again: the robot stays at rest"
            if self._stay_at_rest
            else f"the shield verifies with tracking_bound {bound:.4g} m and settle_time "
            f"{settle:.4g} s from now on"
        )
        warnings.warn(
            f"the arm left the shield's tracking bound (link error {err:.4g} m, moving "
            f"{rest:.4g} s after rest): this step's proposal is refused and {then}",
            TrackingOutsideEnvelope,
            stacklevel=3,
        )
        if not self._stay_at_rest:
            self._build_verifier(bound, settle)


def load_config(config: Any, overrides: dict[str, Any]) -> ShieldConfig:
    """A ShieldConfig from a name/path, a ShieldConfig, or a dict of overrides of ``default``."""
    if isinstance(config, ShieldConfig):
        return dataclasses.replace(config, **overrides) if overrides else config
    if isinstance(config, dict):
        return ShieldConfig.load("default", **{**config, **overrides})
    return ShieldConfig.load(config, **overrides)
