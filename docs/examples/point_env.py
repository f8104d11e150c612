"""A second, tiny env that the shield can wrap: a point robot (a ball flying as a double
integrator, no arm) crossing the path of a human arm that reaches into its workspace.

It implements ``safeshield_env.ShieldableEnv`` and nothing of PyBullet; the
shield verifies it with the paper's EE-ball model (``robot_reach: ee``), which needs no
kinematics (``robot_model = None``). Run it: ``python docs/examples/point_env.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from safeshield_env import (
    ActionMap,
    ExactInput,
    Layout,
    Measurement,
    RobotConfig,
    SensorConfig,
    ShieldConfig,
    ShieldWrapper,
)
from safeshield_env.geometry import point_segment_distance  # a helper, not in the import surface

ARM = ("shoulder", "elbow", "wrist")  # the keypoints the presets' arm model reads
BALL_RADIUS = 0.05


class PointEnv(gym.Env):
    """A ball of radius 5 cm flies from ``start`` towards ``goal``; a person's straight arm
    (0.3 m upper arm and forearm, along x at height 1 m) reaches across the straight line
    between them and back. Observation: ball position and velocity, then ``shield_active``
    (0 from the env; a shield writes its status there, found through ``layout``).
    Action: acceleration in [-1, 1]^3, times ``a_max``, saturated as the shield predicts
    (``ActionMap``); an ``ExactInput`` (what the shield passes down) executes its
    own input."""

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
        #: The box the commanded ball is kept in (the shield saturates its inputs to it too).
        self.workspace = (np.full(3, -2.0), np.full(3, 2.0))
        self.actions = ActionMap(self.dt, self.robot_config.a_max, 10.0, self.workspace)
        #: The observation's slots (the shield writes ``shield_active``).
        self.layout = Layout((("pos", 3), ("vel", 3), ("shield_active", 1)))
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.time = 0.0
        self.measurement: Measurement | None = None
        self.x, self.v = self.start.copy(), np.zeros(3)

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

    def ee_ball(self) -> tuple[np.ndarray, float]:
        return np.zeros(3), BALL_RADIUS

    # -- Gymnasium ---------------------------------------------------------------------------
    def _obs(self) -> np.ndarray:
        return np.concatenate([self.x, self.v, [0.0]]).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.time, self.x, self.v = 0.0, self.start.copy(), np.zeros(3)
        self._measure()
        return self._obs(), {}

    def step(self, action):
        if isinstance(action, ExactInput) and action.input is not None:
            u = action.input  # the shield's verified input, bit for bit
        else:
            u = self.actions.input(self.x, self.v, action)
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
    tracked arm only (``model: arm``), the robot verified as the EE ball (``robot_reach: ee``)."""
    config = ShieldConfig.load("default", model="arm", robot_reach="ee")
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
