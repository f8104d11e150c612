"""``SafeShield/DrawLetter-v0`` / ``-v1``: a PyBullet arm draws a demonstrated letter beside a
motion-captured human (the core env with the [`DrawLetter`][safeshield_env.task.DrawLetter]
task)."""

from __future__ import annotations

from typing import Any

import numpy as np

from safeshield_env.contracts import MotionSource, PlanningContext
from safeshield_env.envs.config import make_config
from safeshield_env.envs.core import SafeShieldEnv
from safeshield_env.errors import SafeShieldError
from safeshield_env.sim.robot import SimRobot
from safeshield_env.task.draw_letter import DrawLetter


class DrawLetterEnv(SafeShieldEnv):
    """Draw a demonstrated letter with the EE of a PyBullet arm beside a motion-captured human.

    The EE is commanded as a double integrator (docs: Environment): each action is an EE
    acceleration,
    constant over one control step of ``dt = 1/60`` s; the arm follows the command through inverse
    kinematics (``robot.control: kinematic``, the default: the joints are *set* to the solution at
    every physics substep, no dynamics; ``dynamic``: PyBullet's joint position controllers under
    gravity, which lag the command). The human is played back kinematically as collision capsules;
    a sensor samples its keypoints and is all that policies and the shield see of it.

    The env is robot + people + task (``safeshield_env.envs.core.SafeShieldEnv``): the
    task ([`DrawLetter`][safeshield_env.task.DrawLetter]) owns the reference, the reward and the
    success test; ``version`` (0, 1 or 2) picks the API. ``SafeShield/Reach-v1`` is
    ``safeshield_env.envs.reach.ReachEnv``, the same env with the ``reach`` task.

    ============================  =======================================================
    Action space                  ``Box(-1, 1, (3,), float32)``: EE acceleration as a fraction of
                                  ``robot.a_max`` (10 m/s^2) per axis; the applied input is
                                  clipped, speed-limited to ``robot.v_max`` and kept in the
                                  workspace box ([`saturate`][safeshield_env.robot.saturate])
    Observation space             v0: ``Box(-1e3, 1e3, (32,), float32)``; v1: ``(51,)``;
                                  v2: ``(52,)``; ``goal_observation``: ``Dict`` (below)
    Episode limit                 v0: 600 steps (10 s) in the registration (``env.spec``);
                                  v1, v2: ``max_episode_time`` (10 s), the env truncates
                                  itself
    ============================  =======================================================

    Observation ([`safeshield_env.envs.layout`][], ``OBS[name]`` are slices, v0 and v1):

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

    v2 (``SafeShield/DrawLetter-v2``, a task that waits) appends ``51``: ``progress``, the
    fraction of the letter drawn (``info["progress"]``), and its reference (slots ``24:31``)
    runs on the task's own clock: it advances a step while the measured EE is within
    ``WAIT_DISTANCE`` (5 cm) of the reference's next point and holds, at rest, otherwise, so a
    robot the shield has stopped finds the letter where it left it (in v1 the reference runs on
    and a tracker resumes by cutting across the letter). "The reference is over" in the success
    test is the clock's. Everything else is v1's.

    ``goal_observation=True`` (``reach`` only; ``GoalConditionedEnv``):
    ``Dict(observation=<the 51 slots>, achieved_goal=[x_cmd, v_cmd], desired_goal=[target, 0])``
    and a vectorised ``compute_reward(achieved_goal, desired_goal, info)`` for HER.

    Tasks (details in [`DrawLetter`][safeshield_env.task.DrawLetter],
    [`Reach`][safeshield_env.task.Reach]):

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
                                substep) while the arm moves, else 0.0. Moving: under
                                ``control: kinematic`` the step changes the joints at
                                all; under ``control: dynamic`` a joint's speed at that
                                physics step is above ``MOVING_JOINT_SPEED`` (1e-3 rad/s,
                                ``safeshield_env.sim.robot``; no EE speed is involved)
    ``cost_intervention``       1.0 on a step a shield substituted (its fail-safe ran
                                instead of the action), else 0.0 (always 0 without a shield)
    ``contacts_while_moving``   steps with such a contact so far this episode
    ``is_success``              the task's success test above
    ``time``                    env time (s)
    ``ee_tracking_error``       distance (m) of the measured EE from the commanded one
    ``tracking_error``          ``draw_letter``: distance (m) of the measured EE from the
                                reference (not at reset)
    ``drawing_error``           ``draw_letter``: the drawing error so far (m, not at reset)
    ``progress``                the task's progress in [0, 1] (0 at reset): ``draw_letter``
                                the fraction of the letter's arc length drawn (its reference
                                segments whose both ends have a measured EE point within
                                ``PROGRESS_TOLERANCE``, 2 cm); ``reach`` ``1 - d / d0``, the
                                commanded EE's distance to the target over the start's
    ``reference_time``          v2: the waiting clock (s along the reference)
    ``distance``                ``reach``: commanded EE to the target (m, not at reset)
    ``link_tracking_error``     largest distance (m) of a link from its place on the verified
                                joint path over the step's physics steps (0 under ``control:
                                kinematic``); ``joint_tracking_error`` the same in joint
                                space (rad, the largest joint's)
    ``rest_motion_time``        how long (s) the arm's commanded path had been at rest when
                                the arm was last seen moving in the step (0: it was not;
                                ``control: dynamic``), what ``robot.settle_time`` bounds
    ``tracking_bound_exceeded`` whether, on one of them, the former exceeded
                                ``robot.tracking_bound``
                                or the arm moved after ``robot.settle_time`` at rest: the
                                shield's guarantee is void (warns
                                ``safeshield_env.robot.tracking.TrackingBoundExceeded`` the first
                                time)
    ``shield``                  added by [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper]
    ==========================  ===========================================================

    Parameters
    ----------
    render_mode : {None, "rgb_array", "human"}
        ``"rgb_array"``: headless images from ``render``; ``"human"`` opens PyBullet's GUI and
        needs a display (a clear error where there is none).
    config : str, optional
        Env config name under ``configs/env`` or a YAML path (default ``default``).
    motion : MotionSource, optional
        A world-frame human used instead of ``human_motion`` (tests and
        [`safeshield_env.testing`][] script humans this way, e.g. adversaries that react to
        the robot).
    **overrides
        Any ``safeshield_env.envs.config.EnvConfig`` field (nested ones as dicts), e.g.
        ``letter="S"``, ``human_motion="deepmimic:kick"``, ``robot="iiwa"``,
        ``sensor={"latency": 0.05}``, ``letter="A", demos="letters.npz"``.

    Notes
    -----
    Scenarios (``scenario="reaching"``, ``scenario_pool="test"``): the people of every episode
    are drawn at reset from the scenario's pool with ``np_random``
    ([`safeshield_env.human.scenario`][]; ``configs/scenarios``: ``beside``, ``reaching``,
    ``placed``, ``two_people``). With several people, person 0 keeps the canonical keypoint
    names (the observation's slots ``6:24`` are theirs) and person ``i`` is ``p{i}/...`` in the
    measurement; the contact monitor and the shield cover every person.

    Human jitter (``human_jitter``, default off): ``human_jitter={"offset_xy": 0.05,
    "time_offset": 2.0}`` places the recorded human anew at every reset, ``human_placement``
    shifted uniformly by up to 5 cm in x and y and started up to 2 s later in the clip
    (``safeshield_env.human.motion.PlacementJitter``, the experiments' per-seed jitter),
    drawn from ``np_random``: the same reset seed gives the same placement. Without it a
    recorded human and the noise-free default sensor make every episode of a deterministic
    policy the same, so evaluations over several episodes would repeat one situation.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        config: str | None = None,
        motion: MotionSource | None = None,
        **overrides: Any,
    ):
        cfg = make_config(config, **overrides)
        if cfg.task.kind != "draw_letter" or cfg.goal_observation:
            raise SafeShieldError(
                f"task: DrawLetterEnv draws letters, got {cfg.task.kind!r} (the reach task "
                "is ReachEnv's; make_task_env and gym.make pick the class)"
            )
        super().__init__(cfg, self._make_task, render_mode=render_mode, motion=motion)
        #: The letter's demonstrations, reference ``[x, xdot]`` and its duration (s).
        self.demos = self.task.demos
        self.ref, self.ref_duration = self.task.ref, self.task.ref_duration

    def _make_task(self, robot: SimRobot) -> DrawLetter:
        c, t = self.cfg, self.cfg.task
        drawing = t.drawing_tolerance if c.version >= 1 else None
        return DrawLetter(
            c.make_demos(), self.dt, c.reward, t.success_tolerance, drawing, waits=c.version == 2
        )

    def scenery_path(self) -> np.ndarray:
        """The letter's reference path, drawn into rendered frames."""
        return self.task.ref[:, :3]

    # -- what a planner reads (safeshield_env.contracts.PlanningEnv) -------------------------
    def planning_context(self) -> PlanningContext:
        """The demonstrations, reference, limits and geometry of this env, for a planner."""
        offset, radius = self.ee_ball()
        return PlanningContext(
            demos=self.demos,
            reference=self.ref.copy(),
            dt=self.dt,
            robot=self.cfg.robot,
            robot_model=self.robot_model,
            sensor_rate_hz=float(self.cfg.human.sensor.rate_hz),
            workspace=self.workspace,
            ee_ball_offset=offset,
            ee_ball_radius=float(radius),
            plane_normal=np.asarray(self.cfg.task.drawing.axes()[2], float),
        )
