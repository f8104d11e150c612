"""A second, tiny env that the shield can wrap: a point robot (a ball flying as a double
integrator, no arm) crossing the path of a human arm that reaches into its workspace.

It implements :class:`safeshield_env.contracts.ShieldableEnv` and nothing of PyBullet; the
shield verifies it with the paper's EE-ball model (``robot_model: ee``), which needs no
kinematics (``robot_model = None``). Run it: ``python docs/examples/point_env.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from safeshield_env.geometry import point_segment_distance
from safeshield_env.human.sensor import Measurement, SensorConfig
from safeshield_env.robot.config import RobotConfig
from safeshield_env.shield import ShieldConfig, ShieldWrapper

ARM = ("shoulder", "elbow", "wrist")  # the keypoints the presets' arm model reads
BALL_RADIUS = 0.05


class PointEnv(gym.Env):
    """A ball of radius 5 cm flies from ``start`` towards ``goal``; a person's straight arm
    (0.3 m upper arm and forearm, along x at height 1 m) reaches across the straight line
    between them and back. Observation: ball position and velocity, then ``shield_active``
    (last slot, set by the shield through :meth:`set_shield_status`). Action: acceleration in
    [-1, 1]^3, times ``a_max``."""

    metadata = {"render_modes": []}

    def __init__(self, start=(0.1, -0.8, 1.0), goal=(0.1, 0.8, 1.0), reach=0.8, reach_hz=0.3):
        self.dt = 1.0 / 60.0
        self.robot_config = RobotConfig()  # a_max, a_brake, kinematic control
        self.sensor_config = SensorConfig()  # the measurement noise the shield's dy must cover
        self.robot_model = None  # no links: verified as the EE ball
        self.motion = None  # no recording to check against the preset's bounds
        self.human_present = True
        self.start, self.goal = np.asarray(start, float), np.asarray(goal, float)
        self.reach, self.reach_hz = reach, reach_hz
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self._commanded: np.ndarray | None = None
        self.time = 0.0
        self.measurement: Measurement | None = None
        self.x, self.v = self.start.copy(), np.zeros(3)
        self.shield_active = False

    # -- the human ---------------------------------------------------------------------------
    def arm(self, t: float) -> np.ndarray:
        """Shoulder, elbow, wrist (3, 3) at time ``t``: a straight arm that reaches in along -x
        by up to ``reach`` m and back, ``reach_hz`` times a second; it starts fully in."""
        s = 0.5 + 0.5 * np.cos(2 * np.pi * self.reach_hz * t)  # 1: fully in, 0: out
        shoulder = np.array([1.3 - self.reach * s, 0.0, 1.0])
        return shoulder - np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [0.6, 0.0, 0.0]])

    def _measure(self) -> None:
        pos, before = self.arm(self.time), self.arm(self.time - self.dt)
        self.measurement = Measurement(self.time, ARM, pos, (pos - before) / self.dt, self.dt)

    # -- ShieldableEnv -----------------------------------------------------------------------
    def plan_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.x.copy(), self.v.copy()

    def joint_positions(self) -> np.ndarray:
        return np.zeros(0)  # no joints

    def input_from_action(self, action) -> np.ndarray:
        return np.clip(np.asarray(action, float), -1.0, 1.0) * self.robot_config.a_max

    def command_input(self, u: np.ndarray) -> None:
        self._commanded = np.asarray(u, float)

    def ee_ball(self) -> tuple[np.ndarray, float]:
        return np.zeros(3), BALL_RADIUS

    def set_shield_status(self, active: bool, failsafe_steps: int) -> None:
        self.shield_active = bool(active)  # shown in the next observation's last slot

    # -- Gymnasium ---------------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return np.concatenate([self.x, self.v, [float(self.shield_active)]]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.time, self.x, self.v = 0.0, self.start.copy(), np.zeros(3)
        self.shield_active = False
        self._measure()
        return self._obs(), {}

    def step(self, action):
        u = self.input_from_action(action) if self._commanded is None else self._commanded
        self._commanded = None  # command_input holds for exactly one step
        dt = self.dt
        self.x = self.x + self.v * dt + 0.5 * u * dt * dt  # the double integrator, exactly
        self.v = self.v + u * dt
        self.time += dt
        self._measure()
        arm = self.arm(self.time)  # the ball's clearance from the upper arm and forearm bones
        gap = float(np.min(point_segment_distance(self.x, arm[:2], arm[1:]))) - BALL_RADIUS
        reached = bool(np.linalg.norm(self.x - self.goal) < 0.02 and np.linalg.norm(self.v) < 0.05)
        return self._obs(), -float(np.linalg.norm(self.x - self.goal)), reached, False, {"gap": gap}


def go_to_goal(obs: np.ndarray, goal: np.ndarray, gain: float = 4.0) -> np.ndarray:
    """A PD controller that ignores the human: what the shield has to make safe."""
    x, v = obs[:3], obs[3:6]
    return np.clip((gain * gain * (goal - x) - 2 * gain * v) / 10.0, -1, 1).astype(np.float32)


def make_shielded_point_env() -> ShieldWrapper:
    """The point env inside the shield: the default preset's human models and bounds on the
    tracked arm only (``model: arm``), the robot verified as the EE ball (``robot_model: ee``)."""
    config = ShieldConfig.load("default", model="arm", robot_model="ee")
    return ShieldWrapper(PointEnv(), config=config)


if __name__ == "__main__":
    env = make_shielded_point_env()
    obs, _ = env.reset(seed=0)
    for _ in range(600):
        obs, reward, terminated, truncated, info = env.step(go_to_goal(obs, env.unwrapped.goal))
        if terminated:
            break
    shield = info["shield"]
    print(f"reached the goal: {terminated}; interventions {shield['interventions']}")
