"""The human model's assumptions checked while the shield runs: a person inside the model (with
sensor noise up to ``dy``) is never flagged; one faster or harder-accelerating than the model
is flagged at the measurement that shows it, per person, with a warning once per episode; and
the shield then refuses every proposal until the person has been back inside for
``resume_after`` (``on_outside_model: stop``), or only flags (``warn``)."""

from __future__ import annotations

import textwrap
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env import Measurement, PlanState, RobotConfig, RobotModel, Shield
from safeshield_env.human.loaders.cleaning import HumanFilterConfig
from safeshield_env.human.scenario import Scenario
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.human_check import (
    AssumptionMonitor,
    HumanOutsideModelWarning,
    pool_exceedances,
)

DT = 1.0 / 60.0
WORKSPACE = (np.array([0.2, -0.6, 0.1]), np.array([0.9, 0.6, 1.2]))


def _config(preset: str = "default", **kw) -> ShieldConfig:
    return ShieldConfig.load(preset, **kw)


def _names(cfg: ShieldConfig) -> tuple[str, ...]:
    return AssumptionMonitor(cfg).keypoints


def _measure(names, pos, t) -> Measurement:
    return Measurement(float(t), tuple(names), np.asarray(pos, float), np.zeros_like(pos), DT)


def _still(names, t, offset=0.0) -> Measurement:
    pos = np.tile([1.2, 0.3, 1.0], (len(names), 1)) + offset
    return _measure(names, pos, t)


def _moving(names, key: str, speed: float, n: int, t0: float = 0.0) -> list[Measurement]:
    """``n`` measurements at 60 Hz: everybody still but ``key``, moving at ``speed`` along x."""
    out = []
    for k in range(n):
        m = _still(names, t0 + k * DT)
        m.pos[names.index(key), 0] += speed * k * DT
        out.append(m)
    return out


def _in_model_trajectory(seed: int, a_max: float, v_max: float, noise: float, n: int):
    """Positions (n, 3) at 60 Hz of a point moving with |a| <= a_max, |v| <= v_max (piecewise
    constant acceleration on 1/600 s: the velocity is the projection of v + a h onto the speed
    ball, which changes it by at most |a| h), plus noise inside a ball of radius ``noise``."""
    rng = np.random.default_rng(seed)
    sub = 10
    h = DT / sub
    p, v = np.zeros(3), np.zeros(3)
    out = []
    a = np.zeros(3)
    for k in range(n * sub):
        if k % int(rng.integers(1, 30)) == 0:
            a = rng.normal(size=3)
            a *= a_max * rng.uniform(0.5, 1.0) / np.linalg.norm(a)
        v_new = v + a * h
        s = np.linalg.norm(v_new)
        if s > v_max:
            v_new *= v_max / s
        p = p + 0.5 * (v + v_new) * h
        v = v_new
        if (k + 1) % sub == 0:
            d = rng.normal(size=3)
            out.append(p + d / np.linalg.norm(d) * noise * rng.random() ** (1 / 3))
    return np.array(out)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), fraction=st.floats(0.3, 1.0))
def test_a_person_inside_the_model_is_never_flagged(seed, fraction):
    cfg = _config()
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    hand = names.index("wrist")
    traj = _in_model_trajectory(seed, fraction * 189.0, fraction * 2.0, cfg.dy, 120)
    for k, p in enumerate(traj):
        m = _still(names, k * DT)
        m.pos[hand] = m.pos[hand] + p
        assert mon.observe(m) == (), [str(v) for v in mon.violations]
    assert not mon.holding and mon.violating == 0


def test_too_fast_is_flagged_at_the_measurement_that_shows_it():
    cfg = _config()  # max_speed 2 m/s; tolerance 2 dy / dt = 0.6 m/s
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    ms = _moving(names, "wrist", 2.7, 3)
    with pytest.warns(HumanOutsideModelWarning, match="wrist speed 2.7"):
        assert mon.observe(ms[0]) == ()
        (v,) = mon.observe(ms[1])
    assert (v.keypoint, v.quantity, v.bound) == ("wrist", "speed", 2.0)
    assert v.value == pytest.approx(2.7) and v.tolerance == pytest.approx(0.6, rel=1e-6)
    assert mon.outside.tolist() == [True] and mon.holding
    # just inside the tolerance: not flagged (no false alarm from sensor noise)
    mon.reset()
    for m in _moving(names, "wrist", 2.55, 3):
        assert mon.observe(m) == ()


def test_hard_acceleration_is_flagged_by_the_acceleration_model():
    cfg = _config("fast_human")  # acceleration model only: no speed bound to trip
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    # from rest to 5 m/s within one sample: second difference 5 / dt^2 * dt = 300 m/s^2
    ms = [_still(names, k * DT) for k in range(3)]
    ms[2].pos[names.index("elbow"), 1] += 5.0 * DT
    for m in ms[:2]:
        assert mon.observe(m) == ()
    with pytest.warns(HumanOutsideModelWarning):
        (v,) = mon.observe(ms[2])
    assert v.keypoint == "elbow" and v.quantity == "acceleration" and v.bound == 163.0
    assert v.value == pytest.approx(300.0)


def test_each_person_is_flagged_on_its_own():
    cfg = _config(people=("", "p1/"))
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    with pytest.warns(HumanOutsideModelWarning, match="p1/other_wrist"):
        for m in _moving(names, "p1/other_wrist", 4.0, 2):
            mon.observe(m)
    assert mon.outside.tolist() == [False, True]


def test_the_warning_comes_once_per_episode():
    cfg = _config()
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for m in _moving(names, "wrist", 4.0, 10):
            mon.observe(m)
        mon.reset()
        for m in _moving(names, "wrist", 4.0, 10):
            mon.observe(m)
    assert sum(issubclass(w.category, HumanOutsideModelWarning) for w in seen) == 2
    assert mon.violating == 9


def test_a_measurement_is_read_once():
    cfg = _config()
    names = _names(cfg)
    mon = AssumptionMonitor(cfg)
    a, b = _moving(names, "wrist", 4.0, 2)
    with pytest.warns(HumanOutsideModelWarning):
        mon.observe(a)
        mon.observe(b)
    for m in (b, a, b):  # the same stamp again, or an older one: nothing changes
        mon.observe(m)
    assert mon.violating == 1


def _shield(**kw) -> Shield:
    robot = RobotConfig()
    model = RobotModel.load(robot.name, dt=DT)
    return Shield(_config(**kw), DT, robot, model, WORKSPACE)


def _state(shield: Shield, t: float, **kw) -> PlanState:
    q = shield.verifier.robot.home.copy()
    return PlanState(np.array([0.5, 0.0, 0.6]), np.zeros(3), q, t, **kw)


@pytest.mark.parametrize("action", ["stop", "warn"])
def test_the_shield_holds_the_robot_until_the_person_is_back_in_the_model(action):
    shield = _shield(on_outside_model=action, resume_after=0.26)
    names = shield.monitor.keypoints
    fast = _moving(names, "wrist", 4.0, 3)  # a fast wrist 0.8 m from the EE
    still = [_still(names, fast[-1].stamp + k * DT) for k in range(1, 40)]
    for m in still:  # where the fast wrist stopped (the stop itself, 240 m/s^2, is in-model)
        m.pos[names.index("wrist"), 0] += 4.0 * 2 * DT
    reasons = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HumanOutsideModelWarning)
        for m in fast + still:
            reasons.append(shield.step(_state(shield, m.stamp), m, np.zeros(3)).reason)
    if action == "warn":
        assert "human_outside_model" not in reasons
        return
    # the first measurement has no history; the second and third show 4 m/s
    expect = [
        "human_outside_model" if DT / 2 < m.stamp < fast[-1].stamp + 0.26 else "verified"
        for m in fast + still
    ]
    assert reasons == expect
    assert reasons.count("human_outside_model") == 2 + 15  # 0.26 s at 60 Hz after the last


def test_the_pool_check_sees_every_body_it_can_draw(tmp_path):
    spec = tmp_path / "punch_pool.yaml"
    spec.write_text(
        textwrap.dedent(
            """\
            people:
              - pools:
                  train:
                    - motion: "embedded:cmu_62_07"
                      placement: {offset: [1.25, 0.18, -0.45], yaw_deg: 180.0, arm: left,
                                  time_offset: 1.77, loop: true, root_motion: false}
                    - motion: "deepmimic:punch"
                      placement: {offset: [1.25, 0.18, -0.45], yaw_deg: 180.0, loop: true}
            """
        )
    )
    # cleaned as the env cleans recordings by default
    found = pool_exceedances(_config(), Scenario(spec, "train", cleaning=HumanFilterConfig()))
    assert found and all("[deepmimic:punch]" in e.keypoint for e in found)
    assert any(e.quantity == "v_max" for e in found)


def test_the_shields_reasons_include_the_assumption_checks():
    from safeshield_env.shield.shield import SHIELD_REASONS

    assert {"human_outside_model", "tracking_bound_exceeded"} <= set(SHIELD_REASONS)
