"""The shield's prediction of the robot is its execution (issue 10).

Shielded episodes against a reactive adversary near the robot (so that proposals are verified
and refused, and the robot stops): at every step the joints the verifier predicted for the
executed input (``Verifier.explain(...).joints`` of the plan the input belongs to) equal the
env's joints after the step bit for bit, and along every executed step the link capsules, from
forward kinematics at 201 times on the straight joint path the env moves the joints along, stay
inside that step's verified enclosure (``PlanCheck.robot``). Both robots.
"""

from __future__ import annotations

import numpy as np
import pytest

from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.geometry import point_segment_distance
from safeshield_env.robot.model import RobotModel
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing import ChasingHuman, model_bounds

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

#: Control steps per episode and episodes per robot.
STEPS, EPISODES = 60, 2
#: Times sampled on each step's straight joint path (end points included).
SAMPLES = 201


def link_capsules(model: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every link capsule at ``q`` straight from the URDF frames: ends (m, 3) twice, radii (m,)
    (independent of the swept-volume code the shield uses)."""
    frames = model.kinematics.frames(q)
    a, b = [], []
    for c in model.capsules:
        f = frames[c.frame]
        a.append(f[:, :3] @ c.a + f[:, 3])
        b.append(f[:, :3] @ c.b + f[:, 3])
    return np.array(a), np.array(b), np.array([c.radius for c in model.capsules])


def inside(a, b, r, big_a, big_b, big_r, tol: float = 1e-9) -> np.ndarray:
    """Whether capsule ``[a, b], r`` lies inside capsule ``[big_a, big_b], big_r`` (per row):
    both of its end balls do (the distance to a segment is convex along ``[a, b]``)."""
    da = point_segment_distance(a, big_a, big_b)
    db = point_segment_distance(b, big_a, big_b)
    return np.maximum(da, db) + r <= big_r + tol


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_predicted_joints_are_executed_and_enclosed(robot):
    adversary = ChasingHuman(
        **model_bounds(ShieldConfig.load("default")), strategies="chase", start_distance=(1.4, 1.8)
    )
    env = make_env(shield=True, robot=robot, letter="S", motion=adversary,
                   terminate_on_collision=False)  # fmt: skip
    shield, base = env, env.unwrapped
    model, verifier = base.robot_model, shield.verifier
    policy = TrackingController(base.cfg.robot.a_max)
    checked = {"verified": 0, "failsafe": 0, "moving": 0, "holds": 0}
    worst = -np.inf  # the largest (capsule end distance + r - enclosure r) seen
    try:
        for episode in range(EPISODES):
            obs, _ = env.reset(seed=episode)
            plan, used = None, 0  # the last verified plan and how many of its steps ran
            for _ in range(STEPS):
                action = policy(obs)
                x, v = base.plan_state()
                q0, now, meas = base.joint_positions(), base.time, base.measurement
                u = base.input_from_action(np.asarray(action, dtype=float))
                obs, _, _, _, info = env.step(action)
                q1 = base.joint_positions()
                if info["shield"]["verified"]:
                    plan, used = verifier.explain(x, v, u, meas, now, q0), 0
                    assert plan.verified  # the numpy reference agrees with the kernel
                    checked["verified"] += 1
                else:
                    used += 1
                    if plan is None or used >= len(plan.inputs):
                        np.testing.assert_array_equal(q1, q0)  # used up: holds still
                        continue
                    checked["failsafe"] += 1
                if not (np.any(plan.inputs[used]) or np.any(v)):
                    # at rest and told to stay: the env holds the joints exactly, while the
                    # plan predicts the controller's step (it moves them by ~1e-11 rad, inside
                    # the step's enclosure, which contains its start)
                    np.testing.assert_array_equal(q1, q0)
                    checked["holds"] += 1
                else:
                    np.testing.assert_array_equal(q1, plan.joints[used])  # bit for bit
                if not np.array_equal(q1, q0):
                    checked["moving"] += 1
                enc = plan.robot[used]
                for s in np.linspace(0.0, 1.0, SAMPLES):
                    a, b, r = link_capsules(model, q0 + (q1 - q0) * s)
                    ok = inside(a, b, r, enc.a, enc.b, enc.radius)
                    assert ok.all(), f"link {np.flatnonzero(~ok)} leaves its enclosure at {s}"
                    da = point_segment_distance(a, enc.a, enc.b)
                    db = point_segment_distance(b, enc.a, enc.b)
                    worst = max(worst, float(np.max(np.maximum(da, db) + r - enc.radius)))
    finally:
        env.close()
    # not vacuous: verified proposals and fail-safe stops both ran, and the robot moved
    assert checked["verified"] > 10 and checked["failsafe"] > 0 and checked["moving"] > 10, checked
    print(robot, checked, f"tightest enclosure margin {-worst:.2e} m")
