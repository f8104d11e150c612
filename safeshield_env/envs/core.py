"""The core env, composed of parts (panda-gym's ``RobotTaskEnv``): a robot that executes its
command (``safeshield_env.sim.robot.SimRobot``), the people
(``safeshield_env.envs.people.People``), a task (``safeshield_env.task``), a contact
monitor and an observation builder. One step reads top to bottom: the robot executes the
action while the monitor watches every substep, the people are measured, the task scores.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.envs.config import EnvConfig
from safeshield_env.envs.layout import LAYOUTS, N_JOINTS, OBS, OBS_BOUND, Layout
from safeshield_env.envs.observation import ObservationBuilder
from safeshield_env.envs.people import People
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.sensor import Measurement, Sensor, SensorConfig
from safeshield_env.robot import RobotConfig, RobotModel
from safeshield_env.sim.camera import Camera
from safeshield_env.sim.contact_monitor import ContactMonitor
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.robot import MOVING_JOINT_SPEED, SimRobot
from safeshield_env.sim.scenery import PEDESTAL_HEIGHT, add_scenery
from safeshield_env.sim.simulation import Simulation
from safeshield_env.task.base import Task, TaskStep

__all__ = ["MOVING_JOINT_SPEED", "OBS_BOUND", "SafeShieldEnv"]

RENDER_MODES = (None, "rgb_array", "human")


class SafeShieldEnv(gym.Env):
    """A robot, the people beside it and a task, in one PyBullet scene.

    Subclasses ([`DrawLetterEnv`][safeshield_env.envs.draw_letter.DrawLetterEnv],
    ``safeshield_env.envs.reach.ReachEnv``) build the task; everything else is here.

    Parameters
    ----------
    cfg : EnvConfig
        The configuration.
    make_task : callable
        ``make_task(robot) -> Task``, called once the robot is in the scene (a task may need
        its workspace).
    render_mode : {None, "rgb_array", "human"}
        ``"human"`` opens PyBullet's GUI and needs a display.
    motion : MotionSource, optional
        A world-frame human used instead of the configured people.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 60}

    def __init__(self, cfg: EnvConfig, make_task, render_mode=None, motion=None):
        if render_mode not in RENDER_MODES:
            raise SafeShieldError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        self.cfg, self.render_mode, self.dt = cfg, render_mode, cfg.dt
        t = cfg.episode_time
        #: Control steps after which the env truncates itself (``max_episode_time``; None:
        #: never, the registration's ``TimeLimit`` does).
        self.max_episode_steps: int | None = None if t is None else int(round(t / self.dt))
        #: The camera of ``render`` (replace it for another view or size).
        self.camera = Camera()
        #: The observation layout (``safeshield_env.envs.layout``) of this env's version.
        self.layout: Layout = LAYOUTS[cfg.version]
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.observation_space = self._observation_space()
        self.people = People(cfg, motion)
        self.sim = Simulation(gui=render_mode == "human", time_step=self.dt / cfg.robot.substeps)
        #: The robot in numpy: kinematics, link capsules and the controller the arm follows
        #: (the shield predicts the arm with the same).
        self.robot_model = RobotModel.load(cfg.robot.name, dt=self.dt)
        self.robot = SimRobot(self.sim, cfg.robot, self.robot_model, self.dt)
        self.people.build(self.sim, self.robot.arm.body)
        #: The task (``safeshield_env.task``): reference, reward, success.
        self.task: Task = make_task(self.robot)
        if render_mode is not None:
            self._add_scenery()
        # The GUI shows the scene all the time: pose it at once there.
        self.monitor = ContactMonitor(
            self.robot, self.people.body, cfg.robot.substeps, render_mode != "human"
        )
        self.observer = ObservationBuilder(self.layout, cfg.human.observe)
        self._progress_slot = self.layout.slices.get("progress")
        self._robot_view = _RobotView(self)
        # Restoring a snapshot makes every reset start from bit-identical physics (solver warm
        # starts included), which resetting the joints alone does not.
        self._snapshot = self.sim.snapshot()
        self.time, self.step_count, self.contacts_while_moving = 0.0, 0, 0
        self._last_action = np.zeros(3)
        self._check_joints()

    def _observation_space(self) -> gym.spaces.Space:
        # Finite but generous bounds (m, m/s): nothing in the scene comes near them.
        return gym.spaces.Box(-OBS_BOUND, OBS_BOUND, (self.layout.size,), np.float32)

    def _add_scenery(self) -> None:
        """Floor, pedestal, the task's path: seen in frames, never touched."""
        placement = self.cfg.human.placement
        floor = placement.offset[2] if placement is not None else -PEDESTAL_HEIGHT
        add_scenery(self.sim, self.scenery_path(), floor_z=floor)

    def scenery_path(self) -> np.ndarray:
        """The path drawn into rendered frames ``(T, 3)`` (none here)."""
        return np.zeros((0, 3))

    def _check_joints(self) -> None:
        n = len(self.arm.q)
        if self.cfg.version >= 1 and n != N_JOINTS:
            raise SafeShieldError(
                f"robot {self.cfg.robot.name!r} has {n} joints; the v{self.cfg.version} "
                f"observation holds {N_JOINTS}"
            )

    # -- the parts, by the names users and tests read ---------------------------------------
    @property
    def arm(self):
        """The arm in the scene (``safeshield_env.sim.arm.Arm``)."""
        return self.robot.arm

    @property
    def integrator(self):
        """The commanded EE motion ([`DoubleIntegrator`][safeshield_env.robot.DoubleIntegrator])."""
        return self.robot.integrator

    @property
    def tracking(self):
        """The online check of ``control: dynamic``'s tracking bound."""
        return self.robot.tracking

    @property
    def human(self) -> HumanBody | None:
        """The people's collision bodies (None without people)."""
        return self.people.body

    @property
    def motion(self) -> MotionSource | None:
        """This episode's people (the ground truth; None without people)."""
        return self.people.motion

    @property
    def scenario(self):
        """The scenario the people of every episode are drawn from (None without one)."""
        return self.people.scenario

    @property
    def sensor(self) -> Sensor | None:
        """The sensor measuring the people (None before the first reset or without people)."""
        return self.people.sensor

    @property
    def measurement(self) -> Measurement | None:
        """The latest measurement of the people (None without people)."""
        return self.people.measurement

    # -- what a shield reads (safeshield_env.contracts.ShieldableEnv) -----------------------
    @property
    def human_present(self) -> bool:
        """Whether the scene has a human."""
        return self.people.present

    @property
    def robot_config(self) -> RobotConfig:
        """The robot's parameters (limits)."""
        return self.cfg.robot

    @property
    def sensor_config(self) -> SensorConfig:
        """The human sensor's parameters (noise radius, rate, latency, dropout)."""
        return self.cfg.human.sensor

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray]:
        """The box ``(low, high)`` the commanded EE is kept in (m)."""
        lo, hi = self.arm.workspace
        return lo.copy(), hi.copy()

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
        and workspace-saturated ([`saturate`][safeshield_env.robot.saturate]); an
        [`ExactInput`][safeshield_env.robot.command.ExactInput] applies its own input. Raises
        [`SafeShieldError`][safeshield_env.envs.core.SafeShieldError] naming the action if it is not
        3 finite numbers."""
        return self.robot.input_from_action(action)

    def reference_at(self, time: float) -> tuple[np.ndarray, float]:
        """Reference ``xi = [x, xdot]`` and phase at env ``time`` (the task's)."""
        return self.task.reference_at(time)

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode. ``seed`` seeds ``np_random``, which draws everything an episode
        may vary: the scenario's people, ``human_jitter``'s placement, the sensor's noise and
        dropout, the task's target (``reach``). The default scene varies none of them (one
        recorded person, a noise-free sensor, a fixed letter), so there every seed gives the
        same episode: pass ``scenario=`` or ``human_jitter=`` for episodes that differ."""
        self._require_open("reset")
        super().reset(seed=seed)
        start = self.task.reset(self.np_random)
        self.sim.restore(self._snapshot)
        self.robot.reset(start)
        self.time, self.step_count, self.contacts_while_moving = 0.0, 0, 0
        self._last_action = np.zeros(3)
        self.people.reset(self._robot_view, self.np_random)
        obs = self._obs()
        return obs, self._info(obs, cost=0.0, success=False)

    def step(self, action):
        self._require_open("step")
        u = self.robot.input_from_action(action)
        self.monitor.begin_step(self.time, self.dt)
        self.robot.execute(u, self.time, self.monitor)
        self.time += self.dt
        self.step_count += 1
        self.people.advance(self.time)
        contact = self.monitor.contact
        self.contacts_while_moving += int(contact)
        self._last_action = u / self.cfg.robot.a_max
        obs = self._obs()
        step = self._task_step(obs, u)
        self.task.update(step)
        if self._progress_slot is not None:  # v2: the progress after this step, as in info
            flat = obs["observation"] if isinstance(obs, dict) else obs
            flat[self._progress_slot] = self.task.progress()
        success = self.task.is_success(step)
        reward = self.task.reward(step, success)
        if contact and self.cfg.reward.collision_penalty:
            reward -= self.dt * self.cfg.reward.collision_penalty
        terminated = success or (contact and self.cfg.terminate_on_collision)
        limit = self.max_episode_steps
        truncated = limit is not None and self.step_count >= limit and not terminated
        info = self._info(obs, cost=1.0 if contact else 0.0, success=success)
        return obs, float(reward), bool(terminated), bool(truncated), info

    def _require_open(self, what: str) -> None:
        if self.sim is None:
            raise SafeShieldError(f"{what}: the env is closed (make a new one)")

    def _task_step(self, obs: np.ndarray | dict, u: np.ndarray) -> TaskStep:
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

    def _obs(self) -> np.ndarray | dict[str, np.ndarray]:
        limit = self.max_episode_steps
        time_left = 0.0 if limit is None else max(limit - self.step_count, 0) * self.dt
        return self.observer.build(
            self.robot,
            self.measurement,
            self.reference_at(self.time),
            self.time,
            time_left,
            self._last_action,
        )

    def _info(self, obs: np.ndarray | dict, cost: float, success: bool) -> dict:
        flat = obs["observation"] if isinstance(obs, dict) else obs
        d = flat[OBS["ee_pos"]].astype(float) - self.integrator.x
        tracking = self.tracking
        info = {
            "cost": float(cost),
            "cost_intervention": 0.0,  # a shield sets 1.0 on the steps it substitutes
            "contacts_while_moving": int(self.contacts_while_moving),
            "is_success": bool(success),
            "time": float(self.time),
            # commanded (integrator) vs measured EE: the arm's tracking error
            "ee_tracking_error": math.sqrt(d.dot(d)),  # np.linalg.norm's operations
            # the arm vs its verified joint path (control: dynamic; 0 for kinematic)
            "link_tracking_error": float(tracking.step_error),
            "joint_tracking_error": float(tracking.step_joint_error),
            "rest_motion_time": float(tracking.step_rest_motion),
            "tracking_bound_exceeded": bool(tracking.step_exceeded),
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
        [`simulated_parts`][safeshield_env.human.body.simulated_parts]; None without a human."""
        return None if self.human is None else self.human.segments.copy()

    def close(self):
        robot = getattr(self, "robot", None)
        if robot is not None:
            robot.close()
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
            self.sim = None


class _RobotView:
    """The read-only [`RobotView`][safeshield_env.contracts.RobotView] a human gets at reset."""

    def __init__(self, env: SafeShieldEnv):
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
