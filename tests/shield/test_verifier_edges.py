"""Edges of the verdict: an exact touch (clearance exactly 0: not disjoint, so not verified; the
verdict's ``>`` and not ``>=``), for both robot models; and ``robot_reach: ee`` through the
``ShieldWrapper``, whose ball sits at the commanded EE plus the robot's ``ball_offset``."""

from __future__ import annotations

import numpy as np
import pytest

from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.shield import Verifier
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.coverage import UnprotectedWarning
from safeshield_env.testing import ChasingHuman, model_bounds
from tests.shield.test_verifier_links import A_MAX, DT, ROBOT, Scene, verifier


def _exact_touch(verify, scene: Scene) -> float | None:
    """A human distance at which ``verify`` reports a clearance of exactly 0.0, or None: the
    float boundary between refused and verified found by bisection down to adjacent floats."""

    def clearance(d: float):
        _, _, meas = scene.at(d)
        return verify(meas)

    lo, hi = 0.0, 3.0
    if clearance(lo).verified or not clearance(hi).verified:
        return None
    while np.nextafter(lo, np.inf) < hi:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (lo, mid) if clearance(mid).verified else (mid, hi)
    for d in (lo, hi):
        if clearance(d).clearance == 0.0:
            return d
    return None


@pytest.mark.parametrize("robot_model", ["links", "ee"])
def test_an_exact_touch_is_not_verified(robot_model):
    if robot_model == "links":
        ver = verifier("panda", "default")
    else:
        cfg = ShieldConfig.load("default", robot_reach="ee")
        ver = Verifier(cfg, DT, ROBOT.a_brake, a_max=A_MAX)
    base = verifier("panda", "default")  # scenes are built around the Panda's links
    rng = np.random.default_rng(5)
    touches = 0
    for _ in range(200):
        sc = Scene(rng, base.robot, ver.config)
        now = sc.stamp + sc.age
        q = sc.q if robot_model == "links" else None

        def verify(meas, sc=sc, now=now, q=q):
            return ver.verify(sc.x, sc.v, sc.u, meas, now, q=q)

        d = _exact_touch(verify, sc)
        if d is None:
            continue
        verdict = verify(sc.at(d)[2])
        assert verdict.clearance == 0.0
        assert not verdict.verified and verdict.reason == "collision", verdict
        # the next float away is verified: the touch is the boundary itself
        assert verify(sc.at(float(np.nextafter(d, np.inf)))[2]).verified
        touches += 1
        if touches >= 3:
            break
    assert touches >= 1, "no exact touch found: the boundary case was not exercised"


def test_ee_model_through_the_wrapper_uses_the_ball_offset():
    """The wrapper verifies the ball at the commanded EE plus ``ball_offset`` (the Panda's is
    0.15 m long): its verdicts equal a verifier's at the offset centre on every step of a chase,
    and differ from those at the EE itself on some (so a dropped offset is seen)."""
    adversary = ChasingHuman(**model_bounds(ShieldConfig.load("default")), strategies="chase")
    with pytest.warns(UnprotectedWarning, match="robot_reach: ee"):
        env = make_env(
            shield={"config": {"robot_reach": "ee"}},
            letter="M",
            motion=adversary,
            terminate_on_collision=False,
        )
    try:
        base = env.unwrapped
        offset, _ = base.ee_ball()
        assert np.linalg.norm(offset) > 0.1
        ver = env.verifier
        policy = TrackingController(ROBOT.a_max)
        differ = moved = 0
        for seed in range(3):
            obs, _ = env.reset(seed=seed)
            for _ in range(90):
                action = policy(obs)
                x, v = base.plan_state()
                u = base.input_from_action(action)
                args = (base.measurement, base.time)
                with_offset = ver.verify(x + offset, v, u, *args).verified
                without = ver.verify(x, v, u, *args).verified
                assert env.would_verify(action) == with_offset
                differ += with_offset != without
                obs, _, term, trunc, info = env.step(action)
                assert info["shield"]["verified"] == with_offset
                moved += bool(np.any(base.plan_state()[1]))
                if term or trunc:
                    break
        assert differ > 0, "the offset never changed a verdict: the test cannot see it dropped"
        assert moved > 0
    finally:
        env.close()
