"""Saying at run time what the shield does not protect (issue 22): a robot model or a preset
that leaves links or body parts unmodelled, inflations below the simulated body's radii (plus
the hand); and the controller's per-step joint-speed limit at any control rate."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from safeshield_env.envs.make import make_env
from safeshield_env.errors import ConfigError
from safeshield_env.human.body import PARTS
from safeshield_env.human.motion import KEYPOINTS
from safeshield_env.robot.model import ROBOT_SPECS, RobotModel
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.coverage import UnprotectedWarning, coverage_gaps, part_margins

BODY = tuple(KEYPOINTS)
ARM_ONLY = ("shoulder", "elbow", "wrist")


def test_default_protects_everything():
    cfg = ShieldConfig.load("default")
    assert coverage_gaps(cfg, BODY) == []
    # its margins over the simulated body, typed from the preset (paper: hand 0.205 m) and the
    # body (forearm radius 0.04 m + hand 0.15 m)
    assert part_margins(cfg, BODY)["forearm"] == pytest.approx(0.205 - 0.04 - 0.15)
    assert coverage_gaps(ShieldConfig.load("sara"), BODY) == []
    assert coverage_gaps(cfg, None) == []  # no human: nothing to protect


def test_gaps_are_named():
    paper = ShieldConfig.load("paper")
    [gap] = coverage_gaps(paper, BODY)
    assert "model: arm" in gap and "torso" in gap and "head" in gap and "other_forearm" in gap
    assert coverage_gaps(paper, ARM_ONLY) == []  # a tracked arm alone: all modelled
    [gap] = coverage_gaps(ShieldConfig.load("default", robot_reach="ee"), BODY)
    assert "robot_reach: ee" in gap
    thin = ShieldConfig.load("default", inflation={"forearm": 0.18, "head": 0.09})
    gaps = coverage_gaps(thin, BODY)
    assert len(gaps) == 3  # both forearms (one inflation) and the head
    assert "inflation.forearm (0.18 m)" in gaps[0] and "0.19" in gaps[0]
    assert "other_forearm" in gaps[1] and "inflation.head" in gaps[2]
    # exactly the simulated reach is enough (the body touches the model's boundary)
    hand = next(p for p in PARTS if p.name == "forearm").reach
    assert coverage_gaps(ShieldConfig.load("default", inflation={"forearm": hand}), BODY) == []


def _make(**shield):
    return make_env(shield=shield, letter="C")  # the default co-worker, within every bound


@pytest.mark.parametrize(
    "shield, words",
    [
        ({"config": "paper"}, "model: arm"),
        ({"config": {"robot_reach": "ee"}}, "robot_reach: ee"),
        ({"config": {"inflation": {"torso": 0.1}}}, "inflation.torso"),
    ],
)
def test_wrapper_warns_once_and_strict_refuses(shield, words):
    with pytest.warns(UnprotectedWarning, match=words) as record:
        env = _make(**shield)
    env.close()
    assert sum(issubclass(w.category, UnprotectedWarning) for w in record) == 1
    cfg = shield["config"]
    strict = {"config": {**cfg, "strict": True}} if isinstance(cfg, dict) else None
    if strict is None:
        strict = {"config": ShieldConfig.load(cfg, strict=True)}
    with pytest.raises(ConfigError, match=f"shield.strict: .*{words}"):
        _make(**strict)


def test_default_shield_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnprotectedWarning)
        _make().close()


@pytest.mark.parametrize("rate", [30.0, 60.0, 120.0])
@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_joint_speed_limit_per_step_follows_the_control_rate(robot, rate):
    """The controller's per-step joint change is ``qdot_max / rate``: the URDF's speed limit
    (times the robot's velocity scale) at every rate, and the executed joints respect it."""
    env = make_env(letter="M", robot=robot, human_motion=None, control_rate_hz=rate)
    try:
        base = env.unwrapped
        model = base.robot_model
        assert model.controller.config.dt == pytest.approx(1.0 / rate)
        scale = ROBOT_SPECS[robot].controller.velocity_scale
        qdot_max = model.chain.velocity * scale
        np.testing.assert_allclose(model.controller.limits[2] * rate, qdot_max)
        env.reset(seed=0)
        q = base.joint_positions()
        fastest = 0.0
        for _ in range(int(rate)):
            env.step(np.ones(3))  # full acceleration along one diagonal
            q, q_prev = base.joint_positions(), q
            speed = np.abs(q - q_prev) * rate
            assert np.all(speed <= qdot_max * (1 + 1e-9))
            fastest = max(fastest, float(np.max(speed / qdot_max)))
        assert fastest > 0.05  # the arm did move
    finally:
        env.close()
    assert RobotModel.load(robot).controller.config.dt == pytest.approx(1.0 / 60.0)
