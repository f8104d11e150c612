"""The whole robot is shielded, not just its end effector (issue 10).

Humans who stand still, or walk in slowly, with a hand a few millimetres inside the path one
robot link takes while drawing (:mod:`safeshield_env.testing.link_humans`), far from the end
effector: without a shield the robot hits them (so these tests can fail), under the default
shield it never touches them while moving. Both robots, links 1-5, letters S, M and C, and the
approaches rotated across the links (a representative subset: each case runs two episodes).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from policies.scripted import TrackingController
from safeshield_env.errors import SafeShieldError
from safeshield_env.robot.model import RobotModel
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.factory import make_env
from safeshield_env.testing import (
    ChasingHuman,
    LinkAttack,
    joint_path,
    model_bounds,
    still_human,
    walking_human,
)

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

#: The tracking controller's acceleration limit (the env's ``a_max``).
A_MAX = 10.0
#: Control steps of a chase (1 s: the elbow chase reaches its link well within it).
CHASE_STEPS = 60

#: (robot, link, letter, human, approach, level): links 1-5 of both robots, letters and
#: approaches rotated. Link 1 turns only about its own (vertical) axis, so a still hand beside it
#: touches it at the start in most placements: the iiwa's gets a walker. The iiwa's link 5 is
#: close to its flange: its hand is only > 0.2 m from the EE (``EE_DISTANCE``).
CASES: list[tuple[str, str, str, str, str, str]] = [
    ("panda", "panda_link1", "S", "still", "behind", "low"),
    ("panda", "panda_link2", "M", "walker", "behind", "low"),
    ("panda", "panda_link3", "C", "walker", "left", "high"),
    ("panda", "panda_link4", "S", "still", "behind", "low"),
    ("panda", "panda_link5", "M", "still", "right", "high"),
    ("iiwa", "lbr_iiwa_link_1", "S", "walker", "behind", "low"),
    ("iiwa", "lbr_iiwa_link_2", "M", "still", "behind", "low"),
    ("iiwa", "lbr_iiwa_link_3", "C", "still", "right", "low"),
    ("iiwa", "lbr_iiwa_link_4", "S", "still", "right", "low"),
    ("iiwa", "lbr_iiwa_link_5", "M", "still", "left", "high"),
]
#: The hand's least distance from the EE while it touches the link (the module's default: 0.3).
EE_DISTANCE = {"lbr_iiwa_link_5": 0.2}


@pytest.fixture(scope="module")
def models() -> dict[str, RobotModel]:
    return {name: RobotModel.load(name) for name in ("panda", "iiwa")}


@pytest.fixture(scope="module")
def paths() -> dict[tuple[str, str], np.ndarray]:
    """Joint paths of the unshielded tracking controller without a human, per (robot, letter),
    computed on first use."""

    class Cache(dict):
        def __missing__(self, key: tuple[str, str]) -> np.ndarray:
            robot, letter = key
            env = make_env(letter=letter, robot=robot, human_motion=None)
            try:
                self[key] = joint_path(env, TrackingController(A_MAX))
            finally:
                env.close()
            return self[key]

    return Cache()


def _attack(models, paths, robot: str, link: str, letter: str, human: str, approach: str,
            level: str) -> LinkAttack:  # fmt: skip
    place = still_human if human == "still" else walking_human
    path = paths[robot, letter]
    ee = EE_DISTANCE.get(link, 0.3)
    return place(models[robot], path, link, approach, level=level, ee_distance=ee)


def _run(attack: LinkAttack, robot: str, letter: str, shield: bool) -> dict[str, Any]:
    """One episode of the tracking controller against the attack: contacts while moving, the
    first step with one, steps on which the joints moved, the human-robot distance at the
    reset, the joints at the reset and after every step."""
    env = make_env(
        shield=shield, letter=letter, robot=robot, motion=attack.motion,
        terminate_on_collision=False,
    )  # fmt: skip
    out: dict[str, Any] = {"moved": 0}
    last = {"q": None}

    def hook(step: Step) -> None:
        base = step.env.unwrapped
        q = base.joint_positions()
        if step.t == 0:
            out["start_distance"] = base.human.distance()
        elif not np.array_equal(q, last["q"]):
            out["moved"] += 1
        last["q"] = q
        out.setdefault("joints", []).append(q)
        out["contacts"] = step.info["contacts_while_moving"]
        if out["contacts"] and "first_contact" not in out:
            out["first_contact"] = step.t

    try:
        run_episodes(env, TrackingController(A_MAX), episodes=1, seed=0, on_step=hook)
    finally:
        env.close()
    return out


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(c[1:]))
def test_link_attack_hits_without_shield_and_never_under_it(models, paths, case):
    robot, link, letter, human, approach, level = case
    attack = _attack(models, paths, *case)
    assert attack.link == link and attack.clearance > 0
    assert attack.ee_distance > EE_DISTANCE.get(link, 0.3)
    bare = _run(attack, robot, letter, shield=False)
    assert bare["start_distance"] > 0  # PyBullet agrees: no touch at the start
    assert bare["contacts"] > 0, f"the attack on {link} never touched the unshielded robot"
    # the attack was built on this path, and PyBullet sees the contact by the planned step
    np.testing.assert_array_equal(np.array(bare["joints"]), paths[robot, letter])
    assert bare["first_contact"] <= attack.contact_step
    shielded = _run(attack, robot, letter, shield=True)
    print(
        f"{case}: contacts while moving unshielded {bare['contacts']}, shielded "
        f"{shielded['contacts']} ({shielded['moved']} moving steps)"
    )
    assert shielded["start_distance"] > 0
    assert shielded["contacts"] == 0, f"{shielded['contacts']} contacts while moving, {case}"
    if human == "walker":  # not vacuous: the robot drew until the walker came near
        assert shielded["moved"] > 10
    # (a still hand millimetres from the robot is inside the human's reachable set within one
    # step: the shielded robot rightly never starts)


def test_walker_is_slow_smooth_rigid_and_within_the_default_model(models, paths):
    attack = walking_human(models["panda"], paths["panda", "M"], "panda_link2", "behind")
    m = attack.motion
    t = np.linspace(0.0, float(m.t[-1]), 4001)
    p = m.positions_many(t)  # (T, 9, 3)
    speed = np.linalg.norm(m.derivatives_many(t, 1), axis=-1)
    acc = np.linalg.norm(m.derivatives_many(t, 2), axis=-1)
    assert 0.1 < speed.max() <= 0.2 * 1.02  # the walk's speed, reached (spline: 2 %)
    assert speed[0].max() < 1e-2  # a smooth start from rest
    bounds = model_bounds(ShieldConfig.load("default"))
    assert acc.max() < min(bounds["bounds"].values())
    assert speed.max() < min(bounds["speed_bounds"].values())
    rel = p - p[:, :1]  # rigid: every keypoint moves the same
    np.testing.assert_allclose(rel, np.broadcast_to(rel[:1], rel.shape), atol=1e-9)
    assert attack.motion.positions(0.0)[0, 0] < attack.motion.positions(5.0)[0, 0]  # walks in


def test_placement_errors_name_the_problem(models, paths):
    path = paths["panda", "M"]
    with pytest.raises(SafeShieldError, match="unknown link"):
        still_human(models["panda"], path, "panda_link9")
    with pytest.raises(SafeShieldError, match="approach"):
        still_human(models["panda"], path, "panda_link3", "above")
    with pytest.raises(SafeShieldError, match="path"):
        still_human(models["panda"], path[:, :3], "panda_link3")
    with pytest.raises(SafeShieldError, match="creep"):
        walking_human(models["panda"], path, "panda_link3", creep=1.0)


def _stop_after_chase(step: Step) -> bool:
    return step.t >= CHASE_STEPS


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_chasing_each_link_within_the_default_model(robot):
    """The reactive adversary's ``elbow`` strategy aimed at links 1-5 (within the default
    preset's bounds): contacts without the shield, none under it."""
    adversary = ChasingHuman(**model_bounds(ShieldConfig.load("default")), strategies="elbow")
    hits, contacts = 0, []
    for shield in (False, True):
        env = make_env(shield=shield, robot=robot, letter="C", motion=adversary,
                       terminate_on_collision=False)  # fmt: skip
        try:
            for link in range(1, 6):
                adversary.target_link = link - 1  # robot box ``link``
                stats = run_episodes(env, TrackingController(A_MAX), seed=10 * link,
                                     on_step=_stop_after_chase)  # fmt: skip
                n = stats[0].contacts_while_moving
                hits += (not shield) and n > 0
                if shield and n:
                    contacts.append((link, n))
        finally:
            env.close()
    print(f"{robot}: unshielded chases that touched the robot: {hits}/5")
    assert contacts == [], f"contacts under the shield (link, steps): {contacts}"
    assert hits >= 3  # the converse: without the shield the chases do touch
