"""The ground-truth contact monitor's shortcuts are exact: it queries only the parts that some
robot link's bounding sphere can reach (:meth:`HumanBody.near`), the scene is posed at the end
of a step only when something looks at it (:meth:`Simulation.defer`), and under ``control:
dynamic`` the arm's physics runs in a client of its own that the scene's arm copies."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import safeshield_env  # noqa: F401  (registers the ids)
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.human.motion import HumanMotion
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.sim.arm import Arm
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.simulation import Simulation


def _limb(a: np.ndarray, b: np.ndarray) -> HumanMotion:
    """A still arm: shoulder ``a``, elbow between, wrist ``b`` (its forearm extends past b)."""
    kp = {"shoulder": a, "elbow": 0.5 * (a + b), "wrist": b}
    return HumanMotion(
        t=np.array([0.0, 1.0]), keypoints={k: np.tile(v, (2, 1)) for k, v in kp.items()}
    )


@pytest.fixture(scope="module", params=["panda", "iiwa"])
def scene(request):
    sim = Simulation()
    cfg = RobotConfig(name=request.param)
    model = RobotModel.load(cfg.name)
    arm = Arm(sim, cfg, model)
    body = HumanBody(sim, _limb(np.array([2.0, 0.0, 1.0]), np.array([2.0, 0.3, 1.0])), arm.body)
    yield sim, arm, model, body
    sim.close()


def _throw(scene, q, link, offset, direction, length) -> tuple[int, int]:
    """Set the arm to ``q`` (fractions of its joint ranges, in [-1, 1]) and a limb near the
    centre of link ``link``'s box; check that every part a closest-point query finds touching
    is one :meth:`HumanBody.near` keeps. Returns (parts touching, parts ruled out)."""
    sim, arm, model, body = scene
    lo, hi = model.chain.lower, model.chain.upper
    qs = lo + (np.asarray(q[: model.dof]) + 1.0) / 2.0 * (hi - lo)
    arm.drive(qs, np.zeros(model.dof))
    boxes = arm.link_boxes()
    c_lo, c_hi = boxes[min(link + 1, len(boxes) - 1)]
    a = 0.5 * (c_lo + c_hi) + np.asarray(offset)
    d = np.asarray(direction)
    b = a + length * d / max(np.linalg.norm(d), 1e-9)
    body.motion = _limb(a, b)
    poses = body.poses(np.array([0.0]))
    body.set_pose(poses, 0)
    near = body.near(arm.link_frames(), poses, 0)
    touching = ruled_out = 0
    for p in range(len(body.parts)):
        only = np.zeros(len(body.parts), dtype=bool)
        only[p] = True
        if body.in_contact(only):
            touching += 1
            assert near[p], (body.parts[p].name, qs, a, b)
        ruled_out += not near[p]
    return touching, ruled_out


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    q=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
    link=st.integers(-1, 8),
    offset=st.lists(st.floats(-0.25, 0.25), min_size=3, max_size=3),
    direction=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    length=st.floats(0.0, 0.6),
)
def test_near_never_rules_out_a_contact(scene, q, link, offset, direction, length):
    """Limbs thrown at the arm's links in random poses: every part a closest-point query finds
    touching is one :meth:`HumanBody.near` keeps."""
    _throw(scene, q, link, offset, direction, length)


def test_near_rules_out_parts_and_keeps_contacts(scene):
    """The same attack, seeded: it both touches the arm often and lets the filter rule parts
    out (so neither the property above nor the filter is vacuous)."""
    rng = np.random.default_rng(0)
    touching = ruled_out = 0
    for _ in range(300):
        t, r = _throw(
            scene, rng.uniform(-1, 1, 7), int(rng.integers(-1, 9)), rng.uniform(-0.25, 0.25, 3),
            rng.uniform(-1, 1, 3), float(rng.uniform(0.0, 0.6)),
        )  # fmt: skip
        touching, ruled_out = touching + t, ruled_out + r
    assert touching > 50 and ruled_out > 50, (touching, ruled_out)


def _record(env: gym.Env, defer: bool, steps: int) -> list:
    u = env.unwrapped
    u._defer_scene = defer
    env.reset(seed=5)
    env.action_space.seed(5)
    out = []
    for k in range(steps):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        out.append((obs, reward, info["cost"], u.human_distance()))
        if k % 3 == 0:
            out.append(u.human_segments())
            out.append([ends for _, ends, _ in u.human.piece_segments()])
        if k % 7 == 0:
            out.append(u.arm.link_boxes())
        if k % 40 == 0:
            out.append(u.render_frame())
        if term or trunc:
            env.reset()
    return out


@pytest.mark.parametrize("control", ["kinematic", pytest.param("dynamic", marks=pytest.mark.slow)])
def test_deferred_scene_is_the_eager_scene(control):
    """Everything one can read of the scene (distances, segments, the pieces PyBullet holds, the
    arm's boxes, frames) is the same, bit for bit, when the env poses the scene at the end of
    every step at once and when it defers that until something looks."""
    kw = {"scenario": "reaching", "robot": {"control": control}}
    runs = []
    for defer in (False, True):
        env = gym.make("SafeShield/DrawLetter-v1", **kw)
        runs.append(pickle.dumps(_record(env, defer, 90)))
        env.close()
    assert runs[0] == runs[1]


def test_dynamic_physics_runs_in_its_own_client():
    """Under ``control: dynamic`` the physics client holds the arm alone, the scene's arm is set
    to the physics' state wherever it is looked at, and closing the env closes both."""
    env = DrawLetterEnv(robot={"control": "dynamic"}, terminate_on_collision=False)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([1.0, 0.5, -0.5]))
    arm = env.arm
    phys = arm.physics
    assert phys is not None and phys is not env.sim
    q_phys, qd_phys = phys.joint_states(arm.physics_body, arm.dofs)
    q_scene, qd_scene = env.sim.joint_states(arm.body, arm.dofs)  # (flushes the deferred pose)
    np.testing.assert_array_equal(q_scene, q_phys)
    np.testing.assert_array_equal(qd_scene, qd_phys)
    assert float(np.abs(qd_phys).max()) > 0.01  # it moves
    np.testing.assert_array_equal(env.sim.link_frames(arm.body, arm.links[1:]), arm.link_frames())
    env.close()
    assert not phys.connected and env.sim is None
    assert DrawLetterEnv(robot={"control": "kinematic"}).arm.physics is None


@pytest.mark.slow  # unshielded episodes, ~3 s per control mode: `make test` only
@pytest.mark.parametrize("control", ["kinematic", "dynamic"])
def test_monitor_counts_the_same_contacts_without_the_reach_test(control, monkeypatch):
    """Unshielded people reaching into the arm's path: the env's costs, step by step, are the
    same when the monitor queries every part at every substep (the reach test switched off)."""

    def run() -> list[float]:
        env = gym.make("SafeShield/DrawLetter-v1", scenario="reaching", robot={"control": control})
        env.reset(seed=3)
        env.action_space.seed(3)
        costs = []
        for _ in range(500):
            _, _, term, trunc, info = env.step(env.action_space.sample())
            costs.append(info["cost"])
            if term or trunc:
                env.reset()
        env.close()
        return costs

    filtered = run()
    monkeypatch.setattr(
        HumanBody, "near", lambda self, frames, poses, i=0: np.ones(len(self.parts), bool)
    )
    assert run() == filtered
    assert sum(filtered) >= 5  # the people did touch the moving arm


def test_reach_test_sees_the_arm_of_its_own_substep(monkeypatch):
    """Every reach test under dynamic control is given the links where the physics has them at
    that substep (not the scene's copy, which may still hold an earlier pose)."""
    env = DrawLetterEnv(scenario="reaching", robot={"control": "dynamic"})
    arm, near, calls = env.arm, HumanBody.near, []

    def spy(self, frames, poses, i=0):
        calls.append(
            np.array_equal(frames, arm.physics.link_frames(arm.physics_body, arm.links[1:]))
        )
        return near(self, frames, poses, i)

    monkeypatch.setattr(HumanBody, "near", spy)
    env.reset(seed=3)
    for _ in range(60):
        env.step(np.array([1.0, -1.0, 0.5]) if len(calls) % 2 else np.array([-1.0, 1.0, 0.0]))
    env.close()
    assert len(calls) > 50 and all(calls)
