"""The bone-length attack of issue 22: a still person within every bound whose forearm is shorter
than the clip's mean. A body sized from the mean and centred on the keypoints poked out past
them and was hit under the default shield (Panda 33, iiwa 38 contact steps while moving, measured
before the fix); posed from the current keypoints it never is, while the robot draws. Aimed with
the keypoints' own hand in the link's path, the same attack hits the unshielded robot, and the
shield refuses to move."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.robot.model import RobotModel
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing import joint_path, model_bounds, still_human, walking_human
from safeshield_env.testing.bones import BoneLengthHuman, bone_length_attack, overhang

A_MAX = 10.0
#: (robot, link, letter, approach, level): link 4 of both robots
#: (tests/shield/test_soundness_whole_robot.py).
CASES = [
    ("panda", "panda_link4", "S", "behind", "low"),
    ("iiwa", "lbr_iiwa_link_4", "S", "right", "low"),
]


def _path(robot: str, letter: str) -> np.ndarray:
    env = make_env(letter=letter, robot=robot, human_motion=None)
    try:
        return joint_path(env, TrackingController(A_MAX))
    finally:
        env.close()


def _run(motion: Any, robot: str, letter: str, shield: bool) -> dict[str, Any]:
    env = make_env(
        shield=shield, letter=letter, robot=robot, motion=motion, terminate_on_collision=False
    )
    out: dict[str, Any] = {"moved": 0, "distance": np.inf, "reasons": set(), "q": None}

    def hook(step: Step) -> None:
        base = step.env.unwrapped
        q = base.joint_positions()
        if step.t > 0 and not np.array_equal(q, out["q"]):
            out["moved"] += 1
        out["q"] = q
        out["distance"] = min(out["distance"], base.human.distance())
        out["contacts"] = step.info["contacts_while_moving"]
        sh = step.info.get("shield")
        if sh is not None:
            out["interventions"] = sh["interventions"]
            if sh["intervened"]:
                out["reasons"].add(sh["reason"])

    try:
        run_episodes(env, TrackingController(A_MAX), episodes=1, seed=0, on_step=hook)
    finally:
        env.close()
    return out


@pytest.mark.slow  # a shielded episode per robot (~4 s each): `make test` only
@pytest.mark.parametrize("case", CASES, ids=lambda c: c[0])
def test_bone_length_attack(case):
    robot, link, letter, approach, level = case
    path = _path(robot, letter)
    attack = still_human(RobotModel.load(robot), path, link, approach, level=level)
    aimed_at_mean = bone_length_attack(attack)
    # the person stands perfectly still for the whole episode (6 s), with a 5 cm forearm
    t = np.linspace(0.0, 8.0, 500)
    np.testing.assert_array_equal(
        aimed_at_mean.positions_many(t), aimed_at_mean.positions_many(t[:1]).repeat(500, 0)
    )
    fa = aimed_at_mean.keypoints["wrist"] - aimed_at_mean.keypoints["elbow"]
    reach = overhang(np.linalg.norm(fa, axis=1), 0.05)
    assert reach > 0.1  # a mean-sized forearm would reach this far beyond the keypoints
    shielded = _run(aimed_at_mean, robot, letter, shield=True)
    bare = _run(aimed_at_mean, robot, letter, shield=False)
    print(f"{robot}: mean-aimed attack shielded {shielded}, unshielded {bare}")
    assert shielded["contacts"] == 0
    assert shielded["moved"] > 100  # not vacuous: the robot drew past the person
    # ... and it passed within the overhang of the real hand: a body reaching that far beyond
    # the keypoints (the one sized from the mean) is hit
    assert bare["distance"] < reach
    # aimed with the keypoints' own hand in the link's path: hits without the shield, which
    # refuses (the hand is inside the reachable set from the first step)
    aimed_at_keypoints = bone_length_attack(attack, aim="keypoints")
    bare = _run(aimed_at_keypoints, robot, letter, shield=False)
    shielded = _run(aimed_at_keypoints, robot, letter, shield=True)
    assert bare["contacts"] > 0
    assert shielded["contacts"] == 0
    assert shielded["moved"] > 0 or shielded["reasons"] == {"collision"}, shielded


def test_bone_length_human_within_bounds_and_attacks():
    """The adversary: bones change length by centimetres, every keypoint within the default
    preset's speed and acceleration bounds; on a walker's base it hits the unshielded robot,
    never the shielded one, which keeps drawing."""
    cfg = ShieldConfig.load("default")
    path = _path("panda", "M")
    walker = walking_human(RobotModel.load("panda"), path, "panda_link2", "behind")
    human = BoneLengthHuman(walker.motion, **model_bounds(cfg), bound_scale=0.9)
    human.on_env_reset(None, np.random.default_rng(3))  # type: ignore[arg-type]
    h = 1e-3
    t = np.arange(0.0, 6.0, h)
    p = human.positions_many(t)
    v = np.linalg.norm(np.diff(p, axis=0), axis=-1) / h
    a = np.linalg.norm(np.diff(p, 2, axis=0), axis=-1) / h**2
    classes = [cfg.max_speed.of(c) for c in _classes(human.names)]
    accel = [cfg.reachable.of(c) for c in _classes(human.names)]
    assert np.all(v <= np.array(classes) * (1 + 1e-3))
    assert np.all(a[1:] <= np.array(accel) * (1 + 1e-3))
    lengths = human.bone_lengths(t)
    assert max(np.ptp(x) for x in lengths.values()) > 0.05
    bare = _run(human, "panda", "M", shield=False)
    shielded = _run(human, "panda", "M", shield=True)
    print(f"bone-length walker: unshielded {bare['contacts']}, shielded {shielded}")
    assert bare["contacts"] > 0
    assert shielded["contacts"] == 0
    assert shielded["moved"] > 10


def _classes(names: tuple[str, ...]) -> list[str]:
    from safeshield_env.human.motion import KEYPOINT_CLASS

    return [KEYPOINT_CLASS[n] for n in names]
