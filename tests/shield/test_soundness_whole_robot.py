"""The whole robot is shielded, not just its end effector (issue 10).

Humans who stand still, or walk in slowly, with a hand a few millimetres inside the path one
robot link takes while drawing (:mod:`safeshield_env.testing.link_humans`), far from the end
effector: without a shield the robot hits them (so these tests can fail), under the default
shield it never touches them while moving. Both robots, links 1-5, letters S, M and C, and the
approaches rotated across the links (a representative subset: each case runs two episodes).
Every case is a walker, so that the robot can start before the hand is in its way: a shield that
always refused would fail the test (the robot must have moved).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.errors import SafeShieldError
from safeshield_env.robot.model import RobotModel
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.shield.config import ShieldConfig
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

#: (robot, link, letter, human, approach, level): links 1-5 of both robots. Every human is a
#: walker that arrives after the robot has started (a still hand in a link's path is inside the
#: reachable set from the first step: the shielded robot would rightly never start, and the
#: test could not tell a working shield from one that always refuses); letter and approach per
#: link are ones where such a walk exists. The iiwa's link 5 is close to its flange: its hand is
#: only > 0.2 m from the EE (``EE_DISTANCE``).
CASES: list[tuple[str, str, str, str, str, str]] = [
    ("panda", "panda_link1", "S", "walker", "behind", "low"),
    ("panda", "panda_link2", "M", "walker", "behind", "low"),
    ("panda", "panda_link3", "C", "walker", "left", "high"),
    ("panda", "panda_link4", "S", "walker", "left", "low"),
    ("panda", "panda_link5", "S", "walker", "left", "high"),
    ("iiwa", "lbr_iiwa_link_1", "S", "walker", "behind", "low"),
    ("iiwa", "lbr_iiwa_link_2", "S", "walker", "left", "low"),
    ("iiwa", "lbr_iiwa_link_3", "S", "walker", "left", "low"),
    ("iiwa", "lbr_iiwa_link_4", "S", "walker", "right", "low"),
    ("iiwa", "lbr_iiwa_link_5", "S", "walker", "left", "low"),
]
#: Walks tried in turn (walking_human's default first; shorter ones arrive earlier, for links
#: the robot reaches early in the letter).
WALKS: list[dict[str, float]] = [
    {},
    {"distance": 0.1, "ramp": 0.2},
    {"distance": 0.05, "speed": 0.15, "ramp": 0.15},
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
    path = paths[robot, letter]
    ee = EE_DISTANCE.get(link, 0.3)
    if human == "still":
        return still_human(models[robot], path, link, approach, level=level, ee_distance=ee)
    for walk in WALKS:  # the first walk that arrives before the link meets the hand
        try:
            return walking_human(models[robot], path, link, approach, level=level,
                                 ee_distance=ee, **walk)  # fmt: skip
        except SafeShieldError as exc:
            error = exc
    raise error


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
    # not vacuous: the robot drew until the human came near (a still hand millimetres from
    # the robot's start would be inside the reachable set from the first step, and a shield
    # that always refused would pass; the walkers arrive after the robot has started)
    assert shielded["moved"] > 10, f"the shielded robot moved on {shielded['moved']} steps"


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
    hits, contacts, moved = 0, [], {}
    for shield in (False, True):
        env = make_env(shield=shield, robot=robot, letter="C", motion=adversary,
                       terminate_on_collision=False)  # fmt: skip
        try:
            for link in range(1, 6):
                adversary.target_link = link - 1  # robot box ``link``

                def chase(step: Step, link: int = link, shield: bool = shield) -> bool:
                    v = step.env.unwrapped.plan_state()[1]
                    moved[shield, link] = moved.get((shield, link), 0) + bool(np.any(v))
                    return _stop_after_chase(step)

                stats = run_episodes(env, TrackingController(A_MAX), seed=10 * link,
                                     on_step=chase)  # fmt: skip
                n = stats[0].contacts_while_moving
                hits += (not shield) and n > 0
                if shield and n:
                    contacts.append((link, n))
        finally:
            env.close()
    print(f"{robot}: unshielded chases that touched the robot: {hits}/5")
    assert contacts == [], f"contacts under the shield (link, steps): {contacts}"
    assert hits >= 3  # the converse: without the shield the chases do touch
    # not vacuous: under the shield the robot moved before the chases cornered it (Panda
    # 8/3/4/1/0 moving steps on links 1-5; a shield that always refused would have none)
    shielded = [moved.get((True, link), 0) for link in range(1, 6)]
    assert sum(shielded) >= 10 and sum(m > 0 for m in shielded) >= 3, shielded
