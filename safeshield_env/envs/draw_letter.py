"""``SafeShield/DrawLetter-v0``: a PyBullet arm draws a letter beside a motion-captured human."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.envs.config import EnvConfig, make_config
from safeshield_env.envs.layout import OBS, OBS_SIZE
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import ARM, HumanMotion, PlacementJitter, place
from safeshield_env.human.scenario import Scenario
from safeshield_env.human.sensor import Measurement, Sensor, SensorConfig
from safeshield_env.robot import DoubleIntegrator, RobotConfig, RobotModel, saturate
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.camera import Camera
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.simulation import Simulation
from safeshield_env.task import letters

#: Joint speed (rad/s) above which the robot counts as moving for the contact monitor (about
#: 1 mm/s at the links' ~1 m reach). Kinematic control moves the joints only while the command
#: does, so there the arm is either exactly still or moving.
MOVING_JOINT_SPEED = 1e-3
#: Physics steps at reset for the arm to settle under gravity before the episode starts.
SETTLE_STEPS = 48
#: Bound of every observation slot.
OBS_BOUND = 1e3


class DrawLetterEnv(gym.Env):
    """Draw a demonstrated letter with the EE of a PyBullet arm beside a motion-captured human.

    The EE is commanded as a double integrator (DESIGN.md): each action is an EE acceleration,
    constant over one control step of ``dt = 1/60`` s; the arm follows the command through inverse
    kinematics (``robot.control: kinematic``, the default: the joints are *set* to the solution at
    every physics substep, no dynamics; ``dynamic``: PyBullet's joint position controllers under
    gravity, which lag the command). The human is played back kinematically as collision capsules;
    a sensor samples its keypoints and is all that policies and the shield see of it.

    ============================  =======================================================
    Action space                  ``Box(-1, 1, (3,), float32)``: EE acceleration as a fraction of
                                  ``robot.a_max`` (10 m/s^2) per axis; the applied input is
                                  clipped, speed-limited to ``robot.v_max`` and kept in the
                                  workspace box (:func:`~safeshield_env.robot.saturate`)
    Observation space             ``Box(-1e3, 1e3, (32,), float32)``, layout below
    Episode limit                 600 steps (10 s) in the registration (``env.spec``)
    ============================  =======================================================

    Observation (:mod:`safeshield_env.envs.layout`, ``OBS[name]`` are slices):

    ============  =========================================================================
    slots         content
    ============  =========================================================================
    ``0:3``       EE position (m), measured in the simulation
    ``3:6``       EE velocity (m/s), measured in the simulation: the mean over the last
                  control step (the commanded velocity at its end differs by a_max dt |a| / 2)
    ``6:15``      latest measured shoulder, elbow, wrist positions (m); zeros without a human
                  or with ``observe_human`` false
    ``15:24``     their velocities (m/s, finite differences); zeros as ``6:15``
    ``24:27``     reference position (demonstration mean at the current time), m
    ``27:30``     reference velocity, m/s
    ``30``        phase of the reference in [0, 1]
    ``31``        ``shield_active``: 1.0 while a shield executes a fail-safe stop, else 0
    ============  =========================================================================

    Reward: ``-dt [w_pos (|x - x_ref| / pos_scale)^2 + w_vel |v - v_ref|^2 + w_input |a|^2]``
    (``reward`` config: 1, 0.05 m, 0.5, 0.01), with ``a`` the applied input / ``a_max``, plus
    ``reward.success_bonus`` (default 0) on the successful final step and, once the reference
    is over, ``-dt w_rest |v_cmd|`` (``reward.w_rest``, default 0: the commanded speed left).

    Termination: success (the reference is over, the commanded EE rests, ``|v| < 0.01`` m/s,
    within ``success_tolerance`` 0.03 m of the letter's end point), or a contact while moving when
    ``terminate_on_collision`` (default true). Truncation: the registration's episode limit
    (``gym.make(..., max_episode_steps=N)`` changes it); the env itself never truncates.

    ``info`` keys:

    ==========================  ===========================================================
    ``cost``                    1.0 on a step with a ground-truth contact (PyBullet closest
                                points, any robot link vs any human capsule, at every physics
                                substep) while the EE moves faster than 1 mm/s, else 0.0
    ``contacts_while_moving``   steps with such a contact so far this episode
    ``is_success``              the termination condition above
    ``time``                    env time (s)
    ``ee_tracking_error``       distance (m) of the measured EE from the commanded one
    ``tracking_error``          distance (m) of the measured EE from the reference (not at reset)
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
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        # Finite but generous bounds (m, m/s): nothing in the scene comes near them.
        self.observation_space = gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (OBS_SIZE,), np.float32)

        self.demos = self.cfg.make_demos()
        self.ref, self.ref_duration = letters.reference(self.demos, self.dt)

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
        self.robot_model = RobotModel.load(self.cfg.robot.name)
        self.arm = Arm(self.sim, self.cfg.robot, self.robot_model)
        self.human = (
            HumanBody(self.sim, self.motion, self.arm.body) if self.motion is not None else None
        )
        self.integrator = DoubleIntegrator(self.dt)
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
        if not np.all(np.isfinite(a)):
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
        if not np.all(np.isfinite(u)):
            raise SafeShieldError(f"commanded input must be finite, got {u.tolist()}")
        self._commanded = u

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` (demonstration mean) and phase at env ``time``."""
        k = int(round(time / self.dt))
        k = min(max(k, 0), len(self.ref) - 1)
        phase = min(time / self.ref_duration, 1.0) if self.ref_duration > 0 else 1.0
        if time >= self.ref_duration:
            return np.concatenate([self.ref[-1, :3], np.zeros(3)]), 1.0
        return self.ref[k], phase

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = self.ref[0, :3]
        self.sim.restore(self._snapshot)
        self.arm.reset(start)
        if self.cfg.robot.control == "dynamic":
            for _ in range(SETTLE_STEPS):  # let the position controllers take the arm's weight
                self.sim.step()
        self.integrator.reset(start)
        self.time = 0.0
        self.step_count = 0
        self.contacts_while_moving = 0
        self._commanded = None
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
        if self.human is not None:
            centres, quats, _ = self.human.poses(self.time + h * np.arange(1, n + 1))
        # Commanded to stay at rest: the joints stay exactly where they are (the shield's plans
        # end at rest, and a robot at rest is safe by definition).
        hold = not (np.any(u) or np.any(self.integrator.v))
        kinematic = r.control == "kinematic"
        if hold:
            q_end, qdot = q_prev, np.zeros(len(q_prev))
        else:
            # One controller step per control step (the shield predicts exactly this); the
            # substeps move the joints on the straight line to its result.
            q_end = self.robot_model.controller.step(q_prev, self.integrator.at(u, self.dt)[0])
            qdot = (q_end - q_prev) / self.dt
        moving = bool(np.any(q_end != q_prev))
        for i in range(1, n + 1):
            if not hold or (kinematic and i == 1):
                q_i = q_end if i == n else q_prev + (q_end - q_prev) * (i / n)
                self.arm.drive(q_i, qdot, kinematic)
            if self.human is not None:
                self.human.set_pose(centres[i - 1], quats[i - 1])
            if not kinematic:
                self.sim.step()
                moving = bool(np.max(np.abs(self.arm.joint_speeds())) > MOVING_JOINT_SPEED)
            if self.human is not None and not contact and moving and self.human.in_contact():
                contact = True
        self.arm.q = q_end
        self.integrator.step(u)
        self.time += self.dt
        self.step_count += 1
        if self.sensor is not None:
            self.measurement = self.sensor.advance(self.time)
        if contact:
            self.contacts_while_moving += 1

        obs = self._obs()
        ref, _ = self.reference_at(self.time)
        ee_x, ee_v = obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]
        w = self.cfg.reward
        a = u / r.a_max
        err = float(np.linalg.norm(ee_x - ref[:3]))
        reward = -self.dt * (
            w.w_pos * (err / w.pos_scale) ** 2
            + w.w_vel * float(np.sum((ee_v - ref[3:]) ** 2))
            + w.w_input * float(a @ a)
        )
        success = False
        if self.time >= self.ref_duration:  # the reference is over
            speed = float(np.linalg.norm(self.integrator.v))
            reward -= self.dt * w.w_rest * speed
            end = self.ref[-1, :3]
            success = bool(
                np.linalg.norm(self.integrator.x - end) < self.cfg.success_tolerance
                and speed < 1e-2
            )
        if success:
            reward += w.success_bonus
        terminated = success or (contact and self.cfg.terminate_on_collision)
        return (
            obs,
            float(reward),
            bool(terminated),
            False,
            self._info(obs, cost=1.0 if contact else 0.0, success=success, tracking_error=err),
        )

    def _obs(self) -> np.ndarray:
        ee_x, ee_v = self.arm.ee_state()
        ref, phase = self.reference_at(self.time)
        obs = np.zeros(OBS_SIZE, dtype=np.float32)
        obs[OBS["ee_pos"]] = ee_x
        obs[OBS["ee_vel"]] = ee_v
        m = self.measurement
        if m is not None and self.cfg.observe_human:
            idx = [m.index(nm) for nm in ARM]
            # A NaN measurement stays NaN-free in the observation (zeros), the shield reads the
            # Measurement itself and stops on NaN.
            obs[OBS["human_pos"]] = np.nan_to_num(m.pos[idx].reshape(-1))
            obs[OBS["human_vel"]] = np.nan_to_num(m.vel[idx].reshape(-1))
        obs[OBS["ref_pos"]] = ref[:3]
        obs[OBS["ref_vel"]] = ref[3:]
        obs[OBS["phase"]] = phase
        return np.clip(obs, -OBS_BOUND, OBS_BOUND, out=obs)

    def _info(
        self, obs: np.ndarray, cost: float, success: bool, tracking_error: float | None = None
    ) -> dict:
        x_m = obs[OBS["ee_pos"]].astype(float)
        info = {
            "cost": float(cost),
            "contacts_while_moving": int(self.contacts_while_moving),
            "is_success": bool(success),
            "time": float(self.time),
            # commanded (integrator) vs measured EE: the arm's tracking error
            "ee_tracking_error": float(np.linalg.norm(x_m - self.integrator.x)),
        }
        if tracking_error is not None:
            info["tracking_error"] = float(tracking_error)
        return info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.sim.render(self.camera)

    def close(self):
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
            self.sim = None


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
