"""The tracking bound belongs to the configuration it was measured for, and the shield acts when
the arm is seen beyond it: a ``control: dynamic`` robot outside the measured envelope is refused
under ``strict`` and warned otherwise; the step after the online check fails, the proposal is
refused (the fail-safe runs) and the shield verifies with the bound grown to what was seen."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from safeshield_env import Measurement, PlanState, RobotConfig, RobotModel, Shield
from safeshield_env.errors import ConfigError
from safeshield_env.robot.config import DYNAMIC_TRACKING
from safeshield_env.robot.tracking import TrackingOutsideEnvelope
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.shield import TRACKING_GROWTH

DT = 1.0 / 60.0
WORKSPACE = (np.array([0.2, -0.6, 0.1]), np.array([0.9, 0.6, 1.2]))


@pytest.mark.parametrize(
    ("overrides", "gap"),
    [
        ({"a_max": 30.0, "a_brake": 30.0}, "a_max 30 > 10"),
        ({"v_max": 2.0}, "v_max 2 > 1"),
        ({"joint_force": 0.3}, "joint_force 0.3 < 1"),
        ({"substeps": 1}, "substeps 1 != 4"),
    ],
)
def test_a_dynamic_arm_outside_the_measured_envelope_is_named(overrides, gap):
    cfg = RobotConfig(control="dynamic", **overrides)
    assert any(gap in g for g in cfg.envelope_gaps(60.0)), cfg.envelope_gaps(60.0)
    assert RobotConfig(control="dynamic").envelope_gaps(120.0) == ["control_rate_hz 120 != 60"]


def test_inside_the_envelope_nothing_is_named():
    assert RobotConfig(control="dynamic").envelope_gaps(60.0) == []
    assert RobotConfig(control="dynamic", a_max=5.0, a_brake=5.0, v_max=0.5).envelope_gaps(60) == []
    assert RobotConfig(a_max=30.0, a_brake=30.0).envelope_gaps(60.0) == []  # kinematic
    measured = RobotConfig(
        control="dynamic", a_max=30, a_brake=30, tracking_bound=0.2, settle_time=0.2
    )
    assert measured.envelope_gaps(60.0) == []  # the user measured both figures


def test_the_envelope_is_the_simulations_own():
    """The figures were measured with the arm's gains and the default limits: changing either
    without measuring again must fail here."""
    from safeshield_env.sim.arm import TRACKING_POLE

    default = RobotConfig()
    for name, e in DYNAMIC_TRACKING.items():
        assert e.pole == TRACKING_POLE, name
        assert RobotConfig(name=name, control="dynamic").envelope_gaps(60.0) == []
        assert (e.a_max, e.v_max, e.a_brake) == (default.a_max, default.v_max, default.a_brake)
        assert RobotConfig(name=name, control="dynamic").tracking() == (e.bound, e.settle_time)


def _shield(robot: RobotConfig, **cfg) -> Shield:
    model = RobotModel.load(robot.name, dt=DT)
    return Shield(ShieldConfig.load("paper", **cfg), DT, robot, model, WORKSPACE)


def test_strict_refuses_an_arm_outside_the_envelope_and_otherwise_warns():
    robot = RobotConfig(control="dynamic", a_max=30.0, a_brake=30.0, v_max=2.0)
    with pytest.raises(ConfigError, match=r"shield.strict: .*a_max 30 > 10"):
        _shield(robot, strict=True)
    with pytest.warns(TrackingOutsideEnvelope, match="outside the envelope"):
        _shield(robot)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrackingOutsideEnvelope)
        _shield(RobotConfig(control="dynamic"), strict=True)  # inside: no word


#: The paper's tracked arm, still and 3 m away: nothing to avoid.
_FAR_ARM = np.array([[3.0, 3.0, 1.5], [3.0, 3.0, 1.25], [3.0, 3.0, 1.0]])
FAR = Measurement(1.0, ("shoulder", "elbow", "wrist"), _FAR_ARM, np.zeros((3, 3)), DT)


def _state(shield: Shield, err: float = 0.0, rest: float = 0.0) -> PlanState:
    q = shield.verifier.robot.home.copy()
    return PlanState(np.array([0.5, 0.0, 0.6]), np.zeros(3), q, 1.0, err, rest)


def test_a_tracking_flag_refuses_the_proposal_and_grows_the_bound():
    shield = _shield(RobotConfig(control="dynamic"))
    bound, settle = shield.tracking
    assert (bound, settle) == DYNAMIC_TRACKING["panda"][:2]
    a = np.array([0.1, 0.0, 0.0])
    assert shield.step(_state(shield, err=bound), FAR, a).verified  # at the bound: fine
    with pytest.warns(TrackingOutsideEnvelope, match="verifies with tracking_bound"):
        d = shield.step(_state(shield, err=2 * bound), FAR, a)
    assert not d.verified and d.reason == "tracking_bound_exceeded"
    assert shield.tracking == pytest.approx((TRACKING_GROWTH * 2 * bound, settle))
    assert shield.verifier.tracking_bound == pytest.approx(TRACKING_GROWTH * 2 * bound)
    # the same error again is inside the grown bound: verified (nobody near)
    assert shield.step(_state(shield, err=2 * bound), FAR, a).verified
    # motion after the settle time grows the settle time
    with pytest.warns(TrackingOutsideEnvelope):
        d = shield.step(_state(shield, rest=3 * settle), FAR, a)
    assert d.reason == "tracking_bound_exceeded"
    assert shield.tracking[1] == pytest.approx(TRACKING_GROWTH * 3 * settle)
    shield.reset()  # the grown figures belong to the arm, not the episode
    assert shield.tracking[1] == pytest.approx(TRACKING_GROWTH * 3 * settle)


@pytest.mark.parametrize("err", [np.inf, np.nan])
def test_an_error_no_inflation_covers_keeps_the_robot_at_rest(err):
    shield = _shield(RobotConfig(control="dynamic"))
    a = np.array([0.1, 0.0, 0.0])
    with pytest.warns(TrackingOutsideEnvelope):
        assert not shield.step(_state(shield, err=err), FAR, a).verified
    for _ in range(3):
        d = shield.step(_state(shield), FAR, a)
        assert not d.verified and d.reason == "tracking_bound_exceeded"


def test_kinematic_control_never_trips_the_tracking_check():
    shield = _shield(RobotConfig())
    assert shield.tracking == (0.0, 0.0)
    assert shield.step(_state(shield), FAR, np.array([0.1, 0.0, 0.0])).verified
