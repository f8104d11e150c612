"""The SafeShield env (robot + human + task): ``SafeShield/DrawLetter-v0`` / ``-v1`` (a PyBullet
arm draws a letter beside a motion-captured human) and ``SafeShield/Reach-v1``."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import MotionSource, PlanningContext
from safeshield_env.envs.config import EnvConfig, make_config
from safeshield_env.envs.layout import LAYOUTS, N_JOINTS, OBS, Layout
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import ARM, HumanMotion, PlacementJitter, place
from safeshield_env.human.scenario import Scenario
from safeshield_env.human.sensor import Measurement, Sensor, SensorConfig
from safeshield_env.robot import DoubleIntegrator, RobotConfig, RobotModel, saturate
from safeshield_env.robot.tracking import TrackingBoundExceeded, TrackingMonitor
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.camera import Camera
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.scenery import PEDESTAL_HEIGHT, add_scenery
from safeshield_env.sim.simulation import Simulation
from safeshield_env.task.base import Task, TaskStep
from safeshield_env.task.draw_letter import DrawLetter
from safeshield_env.task.reach import GOAL_SIZE, Reach

#: Joint speed (rad/s) above which the robot counts as moving for the contact monitor (about
#: 1 mm/s at the links' ~1 m reach). Kinematic control moves the joints only while the command
#: does, so there the arm is either exactly still or moving.
MOVING_JOINT_SPEED = 1e-3
#: Bound of every observation slot.
OBS_BOUND = 1e3
# The observation's slots, looked up once (v0's, kept in v1).
_EE_POS, _EE_VEL, _PHASE = OBS["ee_pos"], OBS["ee_vel"], OBS["phase"]
_SHIELD_ACTIVE = OBS["shield_active"]
#: The measured arm's positions and velocities, side by side in the observation.
_HUMAN_SLOTS = slice(OBS["human_pos"].start, OBS["human_vel"].stop)
#: The reference's position and velocity, side by side.
_REF = slice(OBS["ref_pos"].start, OBS["ref_vel"].stop)


class DrawLetterEnv(gym.Env):
    """Draw a demonstrated letter with the EE of a PyBullet arm beside a motion-captured human.

    The EE is commanded as a double integrator (docs: Environment): each action is an EE
    acceleration,
    constant over one control step of ``dt = 1/60`` s; the arm follows the command through inverse
    kinematics (``robot.control: kinematic``, the default: the joints are *set* to the solution at
    every physics substep, no dynamics; ``dynamic``: PyBullet's joint position controllers under
    gravity, which lag the command). The human is played back kinematically as collision capsules;
    a sensor samples its keypoints and is all that policies and the shield see of it.

    The env is robot + human + task: the task (:mod:`safeshield_env.task`, ``task_kind``) owns
    the reference, the reward and the success test; ``version`` (0 or 1) picks the API.

    ============================  =======================================================
    Action space                  ``Box(-1, 1, (3,), float32)``: EE acceleration as a fraction of
                                  ``robot.a_max`` (10 m/s^2) per axis; the applied input is
                                  clipped, speed-limited to ``robot.v_max`` and kept in the
                                  workspace box (:func:`~safeshield_env.robot.saturate`)
    Observation space             v0: ``Box(-1e3, 1e3, (32,), float32)``; v1: ``(51,)``;
                                  ``goal_observation``: ``Dict`` (below)
    Episode limit                 v0: 600 steps (10 s) in the registration (``env.spec``);
                                  v1: ``max_episode_time`` (10 s), the env truncates itself
    ============================  =======================================================

    Observation (:mod:`safeshield_env.envs.layout`, ``OBS[name]`` are slices, v0 and v1):

    ============  =========================================================================
    slots         content
    ============  =========================================================================
    ``0:3``       EE position (m), measured in the simulation
    ``3:6``       EE velocity (m/s), measured in the simulation: the mean over the last
                  control step (the commanded velocity at its end differs by a_max dt |a| / 2)
    ``6:15``      latest measured shoulder, elbow, wrist positions (m); zeros without a human
                  or with ``observe_human`` false
    ``15:24``     their velocities (m/s, finite differences); zeros as ``6:15``
    ``24:27``     reference position (``draw_letter``: demonstration mean at the current
                  time; ``reach``: the target), m
    ``27:30``     reference velocity, m/s (``reach``: 0)
    ``30``        phase of the reference in [0, 1] (``reach``: 1)
    ``31``        ``shield_active``: 1.0 while a shield executes a fail-safe stop, else 0
    ============  =========================================================================

    v1 appends (``V1.slices[name]``), what makes the observation Markov:

    ============  =========================================================================
    ``32:35``     ``cmd_pos``: commanded EE position (m), the double integrator's state
    ``35:38``     ``cmd_vel``: commanded EE velocity (m/s), where the next input starts
    ``38:45``     ``joint_pos``: the arm's joint angles (rad), where the IK step starts
    ``45:48``     ``last_action``: the executed input / ``a_max`` (the shield's, when it
                  substituted; 0 at reset)
    ``48``        ``failsafe_steps``: fail-safe inputs the shield has left after this step
                  (0 without a shield, and once a stop is used up)
    ``49``        ``measurement_age``: env time minus the human measurement's stamp (s);
                  0 without a human
    ``50``        ``time_left``: ``max_episode_time`` minus env time (s)
    ============  =========================================================================

    ``goal_observation=True`` (``reach`` only; :class:`GoalConditionedEnv`):
    ``Dict(observation=<the 51 slots>, achieved_goal=[x_cmd, v_cmd], desired_goal=[target, 0])``
    and a vectorised ``compute_reward(achieved_goal, desired_goal, info)`` for HER.

    Tasks (details in :class:`~safeshield_env.task.DrawLetter`,
    :class:`~safeshield_env.task.Reach`):

    - ``draw_letter``: reward ``-dt [w_pos (|x - x_ref| / pos_scale)^2 + w_vel |v - v_ref|^2 +
      w_input |a|^2]`` (``reward`` config: 1, 0.05 m, 0.5, 0.01), with ``a`` the applied
      input / ``a_max``, once the reference is over also ``-dt w_rest |v_cmd|`` (default 0).
      Success: the reference is over, the commanded EE rests (``|v| < 0.01`` m/s) within
      ``success_tolerance`` 0.03 m of the letter's end point, and (v1) the drawing error is
      below ``drawing_tolerance`` (0.04 m).
    - ``reach`` (v1): a random target in the workspace per reset (``np_random``); reward
      ``-dt [w_pos (|x_cmd - g| / pos_scale)^2 + w_vel |v_cmd|^2]``; success: within
      ``reach.tolerance`` 0.02 m of the target at rest (``< 0.01`` m/s).

    Both add ``reward.success_bonus`` (default 0) once, on the successful step, and subtract
    ``dt * reward.collision_penalty`` (per second, default 0) on every contact step.

    Termination: success, or a contact while moving when ``terminate_on_collision`` (v0
    default true; v1 default false: a contact is a cost, not an end). Truncation: v0 the
    registration's episode limit (``gym.make(..., max_episode_steps=N)`` changes it); v1 the
    env itself at ``max_episode_time`` (so every wrapper, the shield included, sees it).

    ``info`` keys:

    ==========================  ===========================================================
    ``cost``                    1.0 on a step with a ground-truth contact (PyBullet closest
                                points, any robot link vs any human capsule, at every physics
                                substep) while the EE moves faster than 1 mm/s, else 0.0
    ``cost_intervention``       1.0 on a step a shield substituted (its fail-safe ran
                                instead of the action), else 0.0 (always 0 without a shield)
    ``contacts_while_moving``   steps with such a contact so far this episode
    ``is_success``              the task's success test above
    ``time``                    env time (s)
    ``ee_tracking_error``       distance (m) of the measured EE from the commanded one
    ``tracking_error``          ``draw_letter``: distance (m) of the measured EE from the
                                reference (not at reset)
    ``drawing_error``           ``draw_letter``: the drawing error so far (m, not at reset)
    ``distance``                ``reach``: commanded EE to the target (m, not at reset)
    ``link_tracking_error``     largest distance (m) of a link from its place on the verified
                                joint path over the step's physics steps (0 under ``control:
                                kinematic``); ``joint_tracking_error`` the same in joint
                                space (rad, the largest joint's)
    ``tracking_bound_exceeded`` whether, on one of them, the former exceeded
                                ``robot.tracking_bound``
                                or the arm moved after ``robot.settle_time`` at rest: the
                                shield's guarantee is void (warns :class:`~safeshield_env.
                                robot.tracking.TrackingBoundExceeded` the first time)
    ``shield``                  added by :class:`~safeshield_env.shield.ShieldWrapper`
    ==========================  ===========================================================

    Parameters
    ----------
    render_mode : {None, "rgb_array", "human"}
        ``"rgb_array"``: headless images from :meth:`render`; ``"human"`` opens PyBullet's GUI and
        needs a display (a clear error where there is none).
    config : str, optional
        Env config name under ``configs/env`` or a YAML path (default ``default``).
    motion : MotionSource, optional
        A world-frame human used instead of ``human_motion`` (tests and
        :mod:`safeshield_env.testing` script humans this way, e.g. adversaries that react to
        the robot).
    **overrides
        Any :class:`~safeshield_env.envs.config.EnvConfig` field (nested ones as dicts), e.g.
        ``letter="S"``, ``human_motion="deepmimic:kick"``, ``robot="iiwa"``,
        ``sensor={"latency": 0.05}``, ``letter="A", demos="letters.npz"``.

    Notes
    -----
    Scenarios (``scenario="reaching"``, ``scenario_pool="test"``): the people of every episode
    are drawn at reset from the scenario's pool with ``np_random``
    (:mod:`safeshield_env.human.scenario`; ``configs/scenarios``: ``beside``, ``reaching``,
    ``placed``, ``two_people``). With several people, person 0 keeps the canonical keypoint
    names (the observation's slots ``6:24`` are theirs) and person ``i`` is ``p{i}/...`` in the
    measurement; the contact monitor and the shield cover every person.

    Human jitter (``human_jitter``, default off): ``human_jitter={"offset_xy": 0.05,
    "time_offset": 2.0}`` places the recorded human anew at every reset, ``human_placement``
    shifted uniformly by up to 5 cm in x and y and started up to 2 s later in the clip
    (:class:`~safeshield_env.human.motion.PlacementJitter`, the experiments' per-seed jitter),
    drawn from ``np_random``: the same reset seed gives the same placement. Without it a
    recorded human and the noise-free default sensor make every episode of a deterministic
    policy the same, so evaluations over several episodes would repeat one situation.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 60}

    def __init__(
        self,
        render_mode: str | None = None,
        config: str | None = None,
        motion: MotionSource | None = None,
        **overrides: Any,
    ):
        if render_mode not in (None, "rgb_array", "human"):
            raise SafeShieldError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        self.cfg: EnvConfig = make_config(config, **overrides)
        self.render_mode = render_mode
        #: The camera of :meth:`render` (replace it for another view or size).
        self.camera = Camera()
        self.dt = self.cfg.dt
        #: The observation layout (:mod:`safeshield_env.envs.layout`) of this env's version.
        self.layout: Layout = LAYOUTS[self.cfg.version]
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        # Finite but generous bounds (m, m/s): nothing in the scene comes near them.
        flat = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (self.layout.size,), np.float32)
        if self.cfg.goal_observation != isinstance(self, GoalConditionedEnv):
            raise SafeShieldError(
                "goal_observation: the Dict observation is GoalConditionedEnv's (make_task_env "
                "and gym.make pick it); DrawLetterEnv has the flat one"
            )
        if self.cfg.goal_observation:
            goal = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (GOAL_SIZE,), np.float32)
            self.observation_space = gym.spaces.Dict(
                {"observation": flat, "achieved_goal": goal, "desired_goal": goal}
            )
        else:
            self.observation_space = flat

        self.motion: MotionSource | None = motion
        #: The loaded motion before placement (re-placed at every reset with ``human_jitter``).
        self._raw_motion: HumanMotion | None = None
        #: The scenario the people of every episode are drawn from (``scenario=``).
        self.scenario: Scenario | None = None
        if motion is None and self.cfg.scenario is not None:
            self.scenario = Scenario(
                self.cfg.scenario, self.cfg.scenario_pool, cleaning=self.cfg.human_filter
            )
            self.motion = self.scenario.first()
        elif motion is None and self.cfg.human_motion is not None:
            self._raw_motion = load_motion(self.cfg.human_motion, cleaning=self.cfg.human_filter)
            self.motion = place(self._raw_motion, self.cfg.human_placement)
        if self.cfg.human_jitter is not None and (
            self._raw_motion is None or self.cfg.human_placement is None or self.scenario
        ):
            raise SafeShieldError(
                "human_jitter needs a human_motion with a human_placement (it shifts the "
                "placement); a motion given as an object or in world coordinates has none, and "
                "a scenario jitters its own people"
            )
        if self.motion is not None:
            missing = [n for n in ARM if n not in self.motion.names]
            if missing:
                raise SafeShieldError(
                    f"human_motion {self.motion.source!r} lacks the tracked-arm keypoints "
                    f"{missing} (has {list(self.motion.names)})"
                )
        self.sim = Simulation(
            gui=render_mode == "human", time_step=self.dt / self.cfg.robot.substeps
        )
        #: The robot in numpy: kinematics, link capsules and the controller the arm follows
        #: (the shield predicts the arm with the same).
        self.robot_model = RobotModel.load(self.cfg.robot.name, dt=self.dt)
        self.arm = Arm(self.sim, self.cfg.robot, self.robot_model)
        self.human = (
            HumanBody(self.sim, self.motion, self.arm.body) if self.motion is not None else None
        )
        self.integrator = DoubleIntegrator(self.dt)
        #: The task (:mod:`safeshield_env.task`): reference, reward, success.
        self.task: Task = self._make_task()
        if isinstance(self.task, DrawLetter):
            #: The letter's demonstrations, reference ``[x, xdot]`` and its duration (s).
            self.demos = self.task.demos
            self.ref, self.ref_duration = self.task.ref, self.task.ref_duration
        if render_mode is not None:  # floor, pedestal, letter: seen in frames, never touched
            placement = self.cfg.human_placement
            floor = placement.offset[2] if placement is not None else -PEDESTAL_HEIGHT
            # Reach's target moves every reset: only a drawing task's path is drawn.
            path = self.ref[:, :3] if isinstance(self.task, DrawLetter) else np.zeros((0, 3))
            add_scenery(self.sim, path, floor_z=floor)
        #: The online check of ``control: dynamic``'s tracking bound and settle time.
        self.tracking = TrackingMonitor(
            self.robot_model, *self.cfg.robot.tracking(), MOVING_JOINT_SPEED
        )
        self._qdot_ref = np.zeros(self.robot_model.dof)  # the path's joint velocity
        self._no_qdd = [0.0] * self.robot_model.dof
        # The GUI shows the scene all the time: pose it at once there.
        self._defer_scene = render_mode != "human"
        n = self.cfg.robot.substeps
        self._fractions = np.arange(n + 1) / n  # where each substep ends on the step's path
        self._bound_warned = False
        self._robot_view = _RobotView(self)
        # Restoring a snapshot makes every reset start from bit-identical physics (solver warm
        # starts included), which resetting the joints alone does not.
        self._snapshot = self.sim.snapshot()
        self.sensor: Sensor | None = None
        self.time = 0.0
        self.step_count = 0
        self.contacts_while_moving = 0
        self.measurement: Measurement | None = None
        self._commanded: np.ndarray | None = None
        self._last_action = np.zeros(3)
        self._shield_active = False
        self._failsafe_steps = 0
        self._rows_for: tuple[str, ...] | None = None  # the measurement's names of _arm_rows
        self._arm_rows: list[int] = []
        n = len(self.arm.q)
        if self.cfg.version == 1 and n != N_JOINTS:
            raise SafeShieldError(
                f"robot {self.cfg.robot.name!r} has {n} joints; the v1 observation holds {N_JOINTS}"
            )

    def _make_task(self) -> Task:
        c = self.cfg
        if c.task_kind == "reach":
            return Reach(self.arm.workspace, self.dt, c.reward, c.reach)
        return DrawLetter(
            c.make_demos(),
            self.dt,
            c.reward,
            c.success_tolerance,
            c.drawing_tolerance if c.version == 1 else None,
        )

    @property
    def max_episode_steps(self) -> int | None:
        """Control steps after which the env truncates itself (``max_episode_time``)."""
        t = self.cfg.episode_time
        return None if t is None else int(round(t / self.dt))

    # -- what the shield reads (safeshield_env.contracts.ShieldableEnv) ----------------------
    @property
    def human_present(self) -> bool:
        """Whether the scene has a human."""
        return self.motion is not None

    @property
    def robot_config(self) -> RobotConfig:
        """The robot's parameters (limits)."""
        return self.cfg.robot

    @property
    def sensor_config(self) -> SensorConfig:
        """The human sensor's parameters (noise radius, rate, latency, dropout)."""
        return self.cfg.sensor

    def plan_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded EE state ``(x, v)`` of the double integrator (what the shield verifies)."""
        return self.integrator.x.copy(), self.integrator.v.copy()

    def joint_positions(self) -> np.ndarray:
        """The arm's joint angles now (rad): where the controller starts the next step."""
        return self.arm.q.copy()

    def ee_ball(self) -> tuple[np.ndarray, float]:
        """The robot ball of the EE model: centre offset from the commanded EE (m), radius."""
        return self.arm.ball_offset.copy(), self.arm.ball_radius

    # -- what a planner reads (safeshield_env.contracts.PlanningEnv) -------------------------
    def planning_context(self) -> PlanningContext:
        """The demonstrations, reference, limits and geometry of this env, for a planner.

        Raises :class:`SafeShieldError` for a task without demonstrations (``task: reach``).
        """
        if not isinstance(self.task, DrawLetter):
            raise SafeShieldError(
                f"planning_context: task {self.cfg.task_kind!r} has no demonstrations "
                "(a planner needs the drawing task)"
            )
        offset, radius = self.ee_ball()
        lo, hi = self.arm.workspace
        return PlanningContext(
            demos=self.demos,
            reference=self.ref.copy(),
            dt=self.dt,
            robot=self.cfg.robot,
            robot_model=self.robot_model,
            sensor_rate_hz=float(self.cfg.sensor.rate_hz),
            workspace=(lo.copy(), hi.copy()),
            ee_ball_offset=offset,
            ee_ball_radius=float(radius),
            plane_normal=np.asarray(self.cfg.task.axes()[2], float),
        )

    def input_from_action(self, action: Any) -> np.ndarray:
        """The EE acceleration (m/s^2) that ``step(action)`` applies: scaled, clipped, speed-
        and workspace-saturated (:func:`~safeshield_env.robot.saturate`). Raises
        :class:`SafeShieldError` naming the action if it is not 3 finite numbers."""
        try:
            a = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise SafeShieldError(f"action must be 3 numbers, got {action!r}") from None
        if a.shape != (3,):
            raise SafeShieldError(f"action must have shape (3,), got shape {np.shape(action)}")
        if not np.isfinite(a).all():
            raise SafeShieldError(f"action must be finite, got {a.tolist()}")
        r = self.cfg.robot
        return saturate(
            self.integrator.x,
            self.integrator.v,
            a * r.a_max,
            self.dt,
            r.a_max,
            r.v_max,
            self.arm.workspace,
        )

    def command_input(self, u: np.ndarray) -> None:
        """Make the next :meth:`step` execute exactly the input ``u`` (m/s^2), ignoring its
        action: the shield's verified inputs bypass the action's scaling and saturation, so
        they run bit for bit as verified."""
        u = np.array(u, dtype=float).reshape(3)
        if not np.isfinite(u).all():
            raise SafeShieldError(f"commanded input must be finite, got {u.tolist()}")
        self._commanded = u

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` and phase at env ``time`` (the task's)."""
        return self.task.reference_at(time)

    def set_shield_status(self, active: bool, failsafe_steps: int) -> None:
        """What a shield tells the observation before each step (and a reset clears): whether
        the step runs a fail-safe stop (``shield_active``) and how many fail-safe inputs are
        left after it (``failsafe_steps``, v1)."""
        self._shield_active = bool(active)
        self._failsafe_steps = int(failsafe_steps)

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = self.task.reset(self.np_random)
        self.sim.restore(self._snapshot)
        self.arm.reset(start)
        self.tracking.reset()
        self._qdot_ref = np.zeros(self.robot_model.dof)
        self._bound_warned = False
        self.integrator.reset(start)
        self.time = 0.0
        self.step_count = 0
        self.contacts_while_moving = 0
        self._commanded = None
        self._last_action = np.zeros(3)
        self.set_shield_status(False, 0)
        if self.motion is not None:
            if self.scenario is not None:
                self._set_motion(self.scenario.draw(self.np_random))
            elif self.cfg.human_jitter is not None:
                self._replace_human(self.cfg.human_jitter)
            self.motion.on_env_reset(self._robot_view, self.np_random)
            if self.sensor is None:
                self.sensor = Sensor(self.motion, self.cfg.sensor, self.np_random)
            else:
                self.sensor.reset(self.np_random)
            self.human.update(0.0)
            self.measurement = self.sensor.latest
        else:
            self.measurement = None
        obs = self._obs()
        return obs, self._info(obs, cost=0.0, success=False)

    def _task_step(self, obs: np.ndarray, u: np.ndarray) -> TaskStep:
        flat = obs["observation"] if isinstance(obs, dict) else obs
        return TaskStep(
            time=self.time,
            dt=self.dt,
            ee_pos=flat[OBS["ee_pos"]],
            ee_vel=flat[OBS["ee_vel"]],
            cmd_pos=self.integrator.x.copy(),
            cmd_vel=self.integrator.v.copy(),
            action=u / self.cfg.robot.a_max,
        )

    def _replace_human(self, jitter: PlacementJitter) -> None:
        """Place the recorded human anew, ``human_placement`` jittered by a draw from
        ``np_random`` (bone lengths, hence the collision capsules, are unchanged)."""
        placement = jitter.apply(self.cfg.human_placement, self.np_random)
        self._set_motion(place(self._raw_motion, placement))

    def _set_motion(self, motion: MotionSource) -> None:
        """This episode's people (the same keypoint names as before: the body's capsules, the
        sensor and the shield were built for them)."""
        self.motion = motion
        self.human.motion = motion
        if self.sensor is not None:
            self.sensor.motion = motion

    def step(self, action):
        if self._commanded is not None:
            u, self._commanded = self._commanded, None
        else:
            u = self.input_from_action(action)
        r = self.cfg.robot
        n = r.substeps
        h = self.dt / n
        contact = False
        q_prev = self.arm.q
        human = self.human is not None
        if human:
            body_poses = self.human.poses(self.time + h * np.arange(1, n + 1))
        # Commanded to stay at rest: the joints stay exactly where they are (the shield's plans
        # end at rest, and a robot at rest is safe by definition).
        # (np.count_nonzero: ndarray.any costs 1.3 us a call, this 0.2)
        hold = not (np.count_nonzero(u) or np.count_nonzero(self.integrator.v))
        kinematic = r.control == "kinematic"
        if hold:
            q_end, qdot = q_prev, np.zeros(len(q_prev))
        else:
            # One controller step per control step (the shield predicts exactly this); the
            # substeps move the joints on the straight line to its result.
            q_end = self.robot_model.controller.step(q_prev, self.integrator.at(u, self.dt)[0])
            qdot = (q_end - q_prev) / self.dt
        moving = bool(np.count_nonzero(q_end != q_prev))
        # the substeps' points on the straight joint-space line to the step's result
        path = q_prev + (q_end - q_prev) * self._fractions[:, None]
        path[n] = q_end
        if not kinematic:
            self.tracking.begin_step()
            # the path's velocity jump at the step's start, made over its first physics step
            qdd_first = ((qdot - self._qdot_ref) / h).tolist()
            self._qdot_ref = qdot
            ref, qdot_l = path.tolist(), qdot.tolist()
        for i in range(1, n + 1):
            if kinematic and (not hold or i == 1):
                self.arm.drive(path[i], qdot)
            if not kinematic:
                qdd = qdd_first if i == 1 else self._no_qdd
                moving = self._dynamic_substep(ref[i - 1], qdot_l, qdd, path[i], hold, h)
            # The scene (the body and, under dynamic control, the arm's copy) is posed where
            # something looks at it: the contact query of this substep, and the step's end
            # (observations, rendering, distances). Neither takes part in the physics, so
            # skipping the intermediate poses changes nothing but the time.
            check = human and moving and not contact
            if check:
                # only the parts some link could reach are queried; none: no contact possible
                near = self.human.near(self.arm.link_frames(), body_poses, i - 1)
                check = bool(np.count_nonzero(near))
            if check or i == n:
                # a query needs the scene now; the step's end only when something looks
                later = not check and self._defer_scene
                if not kinematic:
                    self.arm.show(defer=later)
                if human:
                    self.human.set_pose(body_poses, i - 1, defer=later)
            if check and self.human.in_contact(near):
                contact = True
        self.arm.q = q_end
        self.integrator.step(u)
        self.time += self.dt
        self.step_count += 1
        if self.sensor is not None:
            self.measurement = self.sensor.advance(self.time)
        if contact:
            self.contacts_while_moving += 1

        self._last_action = u / r.a_max

        obs = self._obs()
        step = self._task_step(obs, u)
        self.task.update(step)
        success = self.task.is_success(step)
        reward = self.task.reward(step, success)
        if contact and self.cfg.reward.collision_penalty:
            reward -= self.dt * self.cfg.reward.collision_penalty
        terminated = success or (contact and self.cfg.terminate_on_collision)
        limit = self.max_episode_steps
        truncated = limit is not None and self.step_count >= limit and not terminated
        return (
            obs,
            float(reward),
            bool(terminated),
            bool(truncated),
            self._info(obs, cost=1.0 if contact else 0.0, success=success),
        )

    def _dynamic_substep(
        self,
        q_from: list[float],
        qdot: list[float],
        qddot: list[float],
        q_to: np.ndarray,
        hold: bool,
        h: float,
    ) -> bool:
        """One physics step of ``control: dynamic``: torques toward the path point ``q_from``
        (velocity ``qdot``, feed-forward ``qddot``), the step, and the tracking check against
        the next path point ``q_to``. Returns whether the arm moves."""
        self.arm.track(q_from, qdot, qddot)
        self.arm.step_physics()
        q, qd = self.arm.joint_state()
        if not self.tracking.check(q_to, q, qd, hold, h) and not self._bound_warned:
            self._bound_warned = True
            warnings.warn(
                f"robot.tracking_bound exceeded at t = {self.time:.4f} s (a link "
                f"{self.tracking.step_error:.4g} m from its path > {self.tracking.bound:.4g}, "
                f"or motion after settle_time {self.tracking.settle_time} s): the shield's "
                "guarantee does not hold from here",
                TrackingBoundExceeded,
                stacklevel=3,
            )
        return self.tracking.speed > MOVING_JOINT_SPEED

    def _obs(self) -> np.ndarray | dict[str, np.ndarray]:
        flat = self._flat_obs()
        if not self.cfg.goal_observation:
            return flat
        x, v = self.integrator.x, self.integrator.v
        return {
            "observation": flat,
            "achieved_goal": np.concatenate([x, v]).astype(np.float32),
            "desired_goal": self.task.goal().astype(np.float32),
        }

    def _flat_obs(self) -> np.ndarray:
        ee_x, ee_v = self.arm.ee_state()
        ref, phase = self.reference_at(self.time)
        obs = np.zeros(self.layout.size, dtype=np.float32)
        obs[_EE_POS] = ee_x
        obs[_EE_VEL] = ee_v
        m = self.measurement
        if m is not None and self.cfg.observe_human:
            if m.names is not self._rows_for:  # the arm's rows, once per set of names
                self._rows_for, self._arm_rows = m.names, [m.index(nm) for nm in ARM]
            idx = self._arm_rows
            human = obs[_HUMAN_SLOTS]
            human[:9] = m.pos[idx].reshape(-1)
            human[9:] = m.vel[idx].reshape(-1)
            # A NaN measurement stays NaN-free in the observation (zeros), the shield reads the
            # Measurement itself and stops on NaN (an infinite one is clipped below, as
            # np.nan_to_num's largest float would be).
            human[np.isnan(human)] = 0.0
        obs[_REF] = ref
        obs[_PHASE] = phase
        obs[_SHIELD_ACTIVE] = 1.0 if self._shield_active else 0.0
        if self.cfg.version == 1:
            sl = self.layout.slices
            obs[sl["cmd_pos"]] = self.integrator.x
            obs[sl["cmd_vel"]] = self.integrator.v
            obs[sl["joint_pos"]] = self.arm.q
            obs[sl["last_action"]] = self._last_action
            obs[sl["failsafe_steps"]] = self._failsafe_steps
            obs[sl["measurement_age"]] = 0.0 if m is None else self.time - m.stamp
            limit = self.max_episode_steps
            obs[sl["time_left"]] = max(limit - self.step_count, 0) * self.dt
        np.maximum(obs, -OBS_BOUND, out=obs)
        return np.minimum(obs, OBS_BOUND, out=obs)  # np.clip's values, less per-call overhead

    def _info(self, obs: np.ndarray | dict, cost: float, success: bool) -> dict:
        flat = obs["observation"] if isinstance(obs, dict) else obs
        d = flat[_EE_POS].astype(float) - self.integrator.x
        info = {
            "cost": float(cost),
            "cost_intervention": 0.0,  # a shield sets 1.0 on the steps it substitutes
            "contacts_while_moving": int(self.contacts_while_moving),
            "is_success": bool(success),
            "time": float(self.time),
            # commanded (integrator) vs measured EE: the arm's tracking error
            "ee_tracking_error": math.sqrt(d.dot(d)),  # np.linalg.norm's operations
            # the arm vs its verified joint path (control: dynamic; 0 for kinematic)
            "link_tracking_error": float(self.tracking.step_error),
            "joint_tracking_error": float(self.tracking.step_joint_error),
            "tracking_bound_exceeded": bool(self.tracking.step_exceeded),
        }
        info.update(self.task.info())
        return info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.sim.render(self.camera)

    # -- what experiments read of the scene (no caller touches self.sim) ----------------------
    def render_frame(self, camera: Camera | None = None) -> np.ndarray:
        """An RGB image ``(H, W, 3)`` uint8 of the scene from ``camera`` (default: the env's),
        whatever the ``render_mode``."""
        return self.sim.render(self.camera if camera is None else camera)

    def human_distance(self) -> float:
        """Smallest robot-human distance now (m, capped at 2 m); NaN without a human."""
        return self.human.distance() if self.human is not None else float("nan")

    def human_segments(self) -> np.ndarray | None:
        """The body parts' segments ``(P, 2, 3)`` (m) as posed now, in the order of
        :func:`~safeshield_env.human.body.simulated_parts`; None without a human."""
        return None if self.human is None else self.human.segments.copy()

    def close(self):
        arm = getattr(self, "arm", None)
        if arm is not None:
            arm.close()
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
            self.sim = None


class GoalConditionedEnv(DrawLetterEnv):
    """:class:`DrawLetterEnv` with a goal-conditioned task (``reach``) and the ``Dict``
    observation (``goal_observation=True``): ``observation`` (the flat v1 vector),
    ``achieved_goal`` (the commanded EE state ``[x, v]``), ``desired_goal`` (``[target, 0]``),
    and :meth:`compute_reward`, which HER and SB3's checker look for on the unwrapped env (so
    only this class has it: SB3 takes any env with it for a goal env)."""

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


def make_task_env(
    render_mode: str | None = None,
    config: str | None = None,
    motion: MotionSource | None = None,
    **overrides: Any,
) -> DrawLetterEnv:
    """The env for the given config: :class:`GoalConditionedEnv` with ``goal_observation``,
    else :class:`DrawLetterEnv` (the entry point of the v1 ids; arguments as theirs)."""
    cfg = make_config(config, **dict(overrides))
    cls = GoalConditionedEnv if cfg.goal_observation else DrawLetterEnv
    return cls(render_mode=render_mode, config=config, motion=motion, **overrides)


class _RobotView:
    """The read-only :class:`~safeshield_env.contracts.RobotView` a human gets at reset."""

    def __init__(self, env: DrawLetterEnv):
        self._env = env

    @property
    def dt(self) -> float:
        return self._env.dt

    @property
    def substep(self) -> float:
        return self._env.dt / self._env.cfg.robot.substeps

    def time(self) -> float:
        return float(self._env.time)

    def ee_state(self) -> tuple[np.ndarray, np.ndarray]:
        x, v = self._env.arm.ee_state()
        return np.array(x, dtype=float), np.array(v, dtype=float)

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return self._env.arm.link_boxes()
