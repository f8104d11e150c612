"""Verifier with the paper's robot model (the EE ball, ``robot_reach: ee``): soundness against
adversarial humans, agreement with the numpy reference, and robustness to bad input. The whole
robot (``links``) is tested in ``tests/shield/test_verifier_links.py``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.errors import ConfigError
from safeshield_env.geometry import point_segment_distance
from safeshield_env.human.sensor import Measurement
from safeshield_env.robot.reach.stop import rollout
from safeshield_env.shield import Verdict, Verifier
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy

DT = 1 / 60
A_LIM = 10.0  # robot per-axis acceleration limit (configs/env)
A_MAX = math.sqrt(3) * A_LIM  # Euclidean bound of a per-axis box
ARM_NAMES = ("shoulder", "elbow", "wrist")
BODY_NAMES = ARM_NAMES + ("other_shoulder", "other_elbow", "other_wrist", "pelvis", "neck", "head")
STRATEGIES = ("toward", "toward_end", "random_pc", "still", "random_start")


def paper(**overrides) -> ShieldConfig:
    """The paper's human model with the paper's robot model (the EE ball)."""
    return ShieldConfig.load("paper", robot_reach="ee", **overrides)


def make_verifier(model: str = "arm", a_brake: float = 10.0, **overrides) -> Verifier:
    return Verifier(paper(model=model, **overrides), DT, a_brake, a_max=A_MAX)


VERIFIERS = {
    ("arm", 10.0): make_verifier("arm", 10.0),
    ("arm", 4.0): make_verifier("arm", 4.0),
    ("body", 10.0): make_verifier("body", 10.0),
}


def unit(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    z = rng.normal(size=(3,) if n is None else (n, 3))
    return z / np.linalg.norm(z, axis=-1, keepdims=True)


def in_ball(rng: np.random.Generator, radius: np.ndarray) -> np.ndarray:
    """Uniform points in balls of the given radii (J,) -> (J, 3)."""
    radius = np.asarray(radius, dtype=float)
    return unit(rng, radius.size) * (radius * rng.random(radius.size) ** (1 / 3))[:, None]


def scenario(
    rng: np.random.Generator,
    model: str = "arm",
    near=(0.25, 1.3),
    *,
    dist: float | None = None,
    speed: float | None = None,
    u_mag: float | None = None,
    human_speed: float | None = None,
    age: float | None = None,
):
    """A random robot state and proposal and a random human around it; keywords pin magnitudes
    (wrist distance, EE speed, |u|, human speed scale in [0, 1], measurement age)."""
    x = rng.uniform([-0.3, -0.5, 0.6], [0.6, 0.5, 1.2])
    if speed is None:
        speed = rng.uniform(0.0, 1.0) * (rng.random() > 0.1)
    if u_mag is None:
        u_mag = rng.uniform(0.0, A_MAX) * (rng.random() > 0.1)
    v = unit(rng) * speed
    u = unit(rng) * u_mag
    wrist = x + (rng.uniform(*near) if dist is None else dist) * unit(rng)
    elbow = wrist + 0.27 * unit(rng)
    shoulder = elbow + 0.3 * unit(rng)
    pos = [shoulder, elbow, wrist]
    top = [0.5, 1.5, 3.0]
    if model == "body":
        o_sh = shoulder + 0.35 * unit(rng)
        o_el = o_sh + 0.3 * unit(rng)
        o_wr = o_el + 0.27 * unit(rng)
        neck = 0.5 * (shoulder + o_sh) + 0.05 * unit(rng)
        pos += [o_sh, o_el, o_wr, neck + 0.5 * unit(rng), neck, neck + 0.2 * unit(rng)]
        top += [0.5, 1.5, 3.0, 0.3, 0.3, 0.5]
    names = ARM_NAMES if model == "arm" else BODY_NAMES
    scale = rng.random(len(names)) if human_speed is None else np.full(len(names), human_speed)
    vel = unit(rng, len(names)) * (np.array(top) * scale)[:, None]
    diff_dt = float(rng.choice([DT, 2 * DT]))
    stamp = float(rng.uniform(0.0, 5.0))
    if age is None:
        age = float(rng.choice([0.0, DT, rng.uniform(0.0, 0.05)]))
    meas = Measurement(stamp, names, np.array(pos), vel, diff_dt)
    return x, v, u, meas, stamp + age


def true_gap(
    truth: HumanOccupancy,
    x: np.ndarray,
    v: np.ndarray,
    inputs: np.ndarray,
    meas: Measurement,
    now: float,
    strategy: str,
    rng: np.random.Generator,
    n_sub: int = 24,
) -> float:
    """Smallest surface gap between the moving robot EE sphere and the inflated true body parts
    for one human motion consistent with ``truth``'s model, sampled densely in every step.

    The true start lies within ``dy`` of the measured position, the true velocity within ``dv``
    of the measured one, and the acceleration of joint ``j`` never exceeds ``truth.accel[j]``.
    """
    cfg = truth.config
    age = now - meas.stamp
    pos, vel, _ = truth.joint_state(meas)
    nj = len(truth.joints)
    dv = truth.velocity_bound(meas.diff_dt)
    acc = truth.accel
    xs, vs = rollout(x, v, inputs, DT)
    taus = np.linspace(0.0, DT, n_sub + 1)
    t_rob, p_rob = [], []
    for k in range(len(inputs)):
        if not np.any(vs[k]) and not np.any(inputs[k]):
            continue  # at rest during this step: safe by definition
        t_rob.append(age + k * DT + taus)
        p_rob.append(xs[k] + vs[k] * taus[:, None] + 0.5 * inputs[k] * taus[:, None] ** 2)
    if not t_rob:
        return math.inf
    t_rob, p_rob = np.concatenate(t_rob), np.concatenate(p_rob)
    grid = np.concatenate([np.linspace(0.0, age, 6), t_rob]) if age > 0 else t_rob
    is_rob = np.r_[np.zeros(len(grid) - len(t_rob), bool), np.ones(len(t_rob), bool)]
    target = np.vstack([np.repeat(x[None], len(grid) - len(t_rob), 0), p_rob])

    def toward(points, goal, bound):
        d = goal - points
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        return np.where(n > 0, d / np.where(n > 0, n, 1.0), 0.0) * bound

    if strategy == "random_start":
        p, q = pos + in_ball(rng, np.full(nj, cfg.dy)), vel + in_ball(rng, dv)
    else:  # worst-case errors: everything pushed toward the robot
        p = pos + toward(pos, x, cfg.dy)
        q = vel + toward(pos, x, dv[:, None])
    a = np.zeros((nj, 3))
    traj = np.empty((len(grid), nj, 3))
    for i in range(len(grid)):
        traj[i] = p
        if i == len(grid) - 1:
            break
        if strategy in ("toward", "random_start"):
            a = toward(p, target[i], acc[:, None])  # bang-bang pursuit of the EE
        elif strategy == "toward_end":
            a = toward(p, xs[-1], acc[:, None])
        elif strategy == "random_pc" and (i == 0 or rng.random() < 0.15):
            a = unit(rng, nj) * (acc * rng.uniform(0.5, 1.0, nj))[:, None]
        elif strategy == "still":
            a = np.zeros((nj, 3))
        h = grid[i + 1] - grid[i]
        p = p + q * h + 0.5 * a * h * h
        q = q + a * h
    traj = traj[is_rob]
    gap = math.inf
    for k, (i, j) in enumerate(truth.part_joints):
        d = point_segment_distance(p_rob, traj[:, i], traj[:, j])
        gap = min(gap, float(np.min(d)) - cfg.ee_radius - truth.part_inflation[k])
    return gap


def check_sound(
    ver: Verifier, rng: np.random.Generator, model: str, near=(0.25, 1.3), **pins
) -> tuple[Verdict, float]:
    x, v, u, meas, now = scenario(rng, model, near, **pins)
    verdict = ver.verify(x, v, u, meas, now)
    inputs = np.vstack([u[None], verdict.stop_inputs])
    worst = math.inf
    for strategy in STRATEGIES:
        gap = true_gap(ver.reachable, x, v, inputs, meas, now, strategy, rng)
        worst = min(worst, gap)
        # The verdict's clearance is a lower bound of every consistent true gap ...
        assert gap >= verdict.clearance - 1e-9, (strategy, gap, verdict)
    # ... so a verified plan keeps every consistent human strictly apart while moving.
    if verdict.verified:
        assert worst > 0.0
    return verdict, worst


# ------------------------------------------------------------------------------ soundness


def magnitude(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.sampled_from([lo, hi]) | st.floats(lo, hi)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(sorted(VERIFIERS)),
    magnitude(0.2, 1.6),
    magnitude(0.0, 1.0),
    magnitude(0.0, A_MAX),
    magnitude(0.0, 1.0),
    magnitude(0.0, 0.06),
)
@pytest.mark.slow  # seconds: left out of `make test-fast`
def test_soundness_against_adversarial_humans(seed, key, dist, speed, u_mag, human_speed, age):
    """Whenever verify says safe, no human motion consistent with the model (start within dy,
    velocity within dv, |acceleration| <= the class bound: pursuit at the bound, piecewise-constant
    random, still) brings a body part within the EE radius of the moving EE, sampled densely
    inside every step; and the verdict's clearance bounds every such gap from below."""
    pins = dict(dist=dist, speed=speed, u_mag=u_mag, human_speed=human_speed, age=age)
    check_sound(VERIFIERS[key], np.random.default_rng(seed), key[0], **pins)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.0, 0.4]))
def test_soundness_with_fixed_dv(seed, dv):
    ver = Verifier(paper(dv=dv, dy=0.02), DT, 10.0, a_max=A_MAX)
    check_sound(ver, np.random.default_rng(seed), "arm")


def test_soundness_test_is_not_vacuous():
    """Over many random scenes the verifier verifies many plans, some of them with adversaries
    coming close, and refuses others; all verified ones stay sound."""
    rng = np.random.default_rng(12345)
    ver = VERIFIERS[("arm", 10.0)]
    verified, refused, close = 0, 0, 0
    for _ in range(150):
        verdict, worst = check_sound(ver, rng, "arm", near=(0.25, 1.8))
        if verdict.verified:
            verified += 1
            close += worst < 0.15
        else:
            refused += 1
    assert verified >= 30 and refused >= 30 and close >= 3, (verified, refused, close)


def test_adversary_catches_an_unsound_verifier():
    """The soundness check has teeth: a verifier assuming 10x smaller human accelerations (and a
    tiny dv) verifies plans that a human within the true model defeats."""
    weak = Verifier(
        paper(dv=0.0, reachable={"hand": 18.9, "elbow": 16.3}),
        DT, 10.0, a_max=A_MAX,
    )  # fmt: skip
    truth = VERIFIERS[("arm", 10.0)].reachable
    rng = np.random.default_rng(7)
    caught = 0
    for _ in range(200):
        x, v, u, meas, now = scenario(rng, "arm")
        verdict = weak.verify(x, v, u, meas, now)
        if not verdict.verified:
            continue
        inputs = np.vstack([u[None], verdict.stop_inputs])
        caught += true_gap(truth, x, v, inputs, meas, now, "toward", rng) <= 0.0
    assert caught >= 3


def test_converse_human_next_to_the_moving_robot_is_refused():
    ver = VERIFIERS[("arm", 10.0)]
    x, v = np.array([0.3, 0.0, 0.9]), np.array([0.3, 0.0, 0.0])
    for gap in (0.05, 0.2, 0.4):
        wrist = x + [gap + ver.config.ee_radius, 0, 0]
        pos = np.array([wrist + [0.3, 0, 0.3], wrist + [0.27, 0, 0], wrist])
        meas = Measurement(0.0, ARM_NAMES, pos, np.zeros((3, 3)), DT)
        verdict = ver.verify(x, v, np.zeros(3), meas, 0.0)
        assert not verdict.verified and verdict.reason == "collision" and verdict.clearance < 0
    far = Measurement(0.0, ARM_NAMES, pos + [3.0, 0, 0], np.zeros((3, 3)), DT)
    assert ver.verify(x, v, np.zeros(3), far, 0.0).verified
    # Robot at rest and staying at rest: safe by definition, even with the human touching it.
    touching = Measurement(0.0, ARM_NAMES, np.repeat(x[None], 3, 0), np.zeros((3, 3)), DT)
    rest = ver.verify(x, np.zeros(3), np.zeros(3), touching, 0.0)
    assert rest.verified and rest.stop_inputs.shape == (0, 3) and rest.clearance == math.inf
    # ... but starting to move next to the human is refused.
    assert not ver.verify(x, np.zeros(3), np.array([1.0, 0, 0]), touching, 0.0).verified


# ------------------------------------------------------------------------------ agreement


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(sorted(VERIFIERS)))
def test_compiled_kernel_agrees_with_numpy_reference(seed, key):
    ver = VERIFIERS[key]
    x, v, u, meas, now = scenario(np.random.default_rng(seed), key[0])
    verdict = ver.verify(x, v, u, meas, now)
    ref = ver.explain(x, v, u, meas, now)
    assert np.allclose(verdict.stop_inputs, ref.inputs[1:], rtol=1e-12, atol=1e-12)
    if np.isfinite(verdict.clearance):
        assert math.isclose(verdict.clearance, float(ref.clearance.min()), abs_tol=1e-9)
    if abs(verdict.clearance) > 1e-9:
        assert verdict.verified == ref.verified


NO_JIT = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import test_verifier_ee as tv
out = []
for key in (("arm", 10.0), ("body", 10.0)):
    ver = tv.VERIFIERS[key]
    rng = np.random.default_rng(3)
    for _ in range(15):
        x, v, u, meas, now = tv.scenario(rng, key[0])
        d = ver.verify(x, v, u, meas, now)
        out.append([d.reason, d.clearance, d.stop_inputs.tolist()])
print(json.dumps(out))
"""


@pytest.mark.slow  # seconds: left out of `make test-fast`
def test_pure_python_kernel_agrees():
    """The fallback without numba (the same source run by the interpreter) decides alike."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    here = str(Path(__file__).parent)
    runs = []
    for disable in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disable}
        res = subprocess.run(
            [sys.executable, "-c", NO_JIT, here], env=env, capture_output=True, text=True,
            timeout=600, cwd=Path(here).parent,
        )  # fmt: skip
        assert res.returncode == 0, res.stderr[-2000:]
        runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    assert len(runs[0]) == 30
    for (r1, c1, s1), (r2, c2, s2) in zip(*runs):
        assert r1 == r2 and math.isclose(c1, c2, abs_tol=1e-12) and np.allclose(s1, s2)


def test_plan_stop_inputs_bring_the_robot_to_rest():
    ver = VERIFIERS[("arm", 4.0)]
    x, v, u = np.zeros(3), np.array([0.6, -0.2, 0.1]), np.array([3.0, 2.0, -1.0])
    far = Measurement(0.0, ARM_NAMES, np.full((3, 3), 10.0), np.zeros((3, 3)), DT)
    verdict = ver.verify(x, v, u, far, 0.0)
    assert verdict and verdict.reason == "verified"
    inputs = np.vstack([u[None], verdict.stop_inputs])
    _, vs = rollout(x, v, inputs, DT)
    assert np.linalg.norm(vs[-1]) < 1e-12
    assert np.all(np.linalg.norm(verdict.stop_inputs, axis=1) <= 4.0 + 1e-12)
    assert len(verdict.stop_inputs) == math.ceil(np.linalg.norm(v + u * DT) / (4.0 * DT))


# ------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "u",
    [
        [np.nan, 0.0, 0.0],
        [np.inf, 0.0, 0.0],
        [-np.inf, 1.0, 1.0],
        [1e300, 0.0, 0.0],
        [A_MAX * 1.001, 0.0, 0.0],
        [A_LIM + 1, A_LIM + 1, A_LIM + 1],
        [1.0, 2.0],
        "abc",
        None,
    ],
)
def test_bad_proposals_are_refused_without_raising(u):
    ver = VERIFIERS[("arm", 10.0)]
    far = Measurement(0.0, ARM_NAMES, np.full((3, 3), 10.0), np.zeros((3, 3)), DT)
    verdict = ver.verify(np.zeros(3), np.array([0.1, 0, 0]), u, far, 0.0)
    assert not verdict.verified and verdict.reason == "invalid_input"


def test_bad_states_are_refused_and_limit_proposals_accepted():
    ver = VERIFIERS[("arm", 10.0)]
    far = Measurement(0.0, ARM_NAMES, np.full((3, 3), 10.0), np.zeros((3, 3)), DT)
    bad = [([np.nan, 0, 0], [0, 0, 0]), ([0, 0, 0], [0, np.inf, 0]), ([1e9, 0, 0], [0, 0, 0])]
    for x, v in bad:
        assert not ver.verify(x, v, np.zeros(3), far, 0.0).verified
    assert not ver.verify(np.zeros(3), [0.1, 0, 0], np.zeros(3), far, np.nan).verified
    # A measurement from the future is not trusted.
    assert ver.verify(np.zeros(3), [0.1, 0, 0], np.zeros(3), far, -1.0).reason == "invalid_input"
    # The per-axis box corner (|u| = sqrt(3) a_lim) and float32 actions are fine.
    corner = np.full(3, A_LIM, dtype=np.float32)
    assert ver.verify(np.zeros(3), np.zeros(3), corner, far, 0.0).verified
    assert ver.verify([0, 0, 0], (0.1, 0, 0), [0.0, 1.0, 0.0], far, 0).verified


def test_unknown_human_is_never_verified_while_moving():
    ver = VERIFIERS[("arm", 10.0)]
    x, v = np.zeros(3), np.array([0.2, 0, 0])
    pos = np.full((3, 3), 10.0)
    nan_pos = pos.copy()
    nan_pos[1, 2] = np.nan
    for meas in [
        Measurement(0.0, ARM_NAMES, nan_pos, np.zeros((3, 3)), DT),
        Measurement(0.0, ARM_NAMES, pos, np.full((3, 3), np.inf), DT),
        Measurement(0.0, ARM_NAMES, pos, np.zeros((3, 3)), 0.0),  # dv auto needs diff_dt > 0
        Measurement(0.0, ARM_NAMES, pos[:2], np.zeros((2, 3)), DT),  # malformed
        None,
    ]:
        verdict = ver.verify(x, v, np.zeros(3), meas, 0.0)
        assert not verdict.verified and verdict.reason == "human_unknown"
        assert verdict.clearance == -math.inf
        assert ver.verify(x, np.zeros(3), np.zeros(3), meas, 0.0).verified  # at rest
    # A NaN keypoint that the arm model does not use does not matter.
    body = np.full((9, 3), 10.0)
    body[BODY_NAMES.index("head")] = np.nan
    meas = Measurement(0.0, BODY_NAMES, body, np.zeros((9, 3)), DT)
    assert ver.verify(x, v, np.zeros(3), meas, 0.0).verified
    assert not VERIFIERS[("body", 10.0)].verify(x, v, np.zeros(3), meas, 0.0).verified


def test_missing_keypoints_for_the_model_raise_a_config_error():
    meas = Measurement(0.0, ARM_NAMES, np.full((3, 3), 10.0), np.zeros((3, 3)), DT)
    with pytest.raises(ConfigError, match="pelvis"):
        VERIFIERS[("body", 10.0)].verify(np.zeros(3), np.zeros(3), np.ones(3), meas, 0.0)


def test_too_long_stop_is_refused():
    ver = Verifier(paper(), DT, 1.0, a_max=A_MAX, max_stop_steps=10)
    far = Measurement(0.0, ARM_NAMES, np.full((3, 3), 10.0), np.zeros((3, 3)), DT)
    assert ver.verify(np.zeros(3), [1.0, 0, 0], np.zeros(3), far, 0.0).reason == "no_stop"


def test_constructor_validates():
    cfg = paper()
    with pytest.raises(ValueError, match="dt"):
        Verifier(cfg, 0.0, 10.0)
    with pytest.raises(ValueError, match="a_brake"):
        Verifier(cfg, DT, -1.0)
    with pytest.raises(ValueError, match="a_brake"):
        Verifier(cfg, DT, 20.0, a_max=10.0)
    with pytest.raises(ValueError, match="links.*needs the robot"):
        Verifier(ShieldConfig.load("paper"), DT, 10.0)


# ------------------------------------------------------------------------------ staleness


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.floats(0.0, 0.1),
    st.floats(0.0, 1.0),
    st.sampled_from(["arm", "body"]),
)
def test_older_measurement_of_a_still_human_is_more_conservative(seed, age1, frac, model):
    """Same measured content, larger age: if verified when older, verified when fresher.

    Exact for measurements whose speeds are within ``dv`` (a human possibly at rest): then each
    keypoint's reachable balls grow monotonically in time. For a fast keypoint it is not a
    property of the sets (an old measurement of a hand moving away predicts it farther away)."""
    rng = np.random.default_rng(seed)
    ver = VERIFIERS[(model, 10.0)]
    x, v, u, meas, _ = scenario(rng, model, near=(0.6, 1.5))
    dv = ver.reachable.velocity_bound(meas.diff_dt)
    rows = ver.reachable.rows(meas.names)
    vel = meas.vel.copy()
    vel[rows] = unit(rng, len(rows)) * (dv * rng.random(len(rows)))[:, None]
    meas = Measurement(meas.stamp, meas.names, meas.pos, vel, meas.diff_dt)
    old = ver.verify(x, v, u, meas, meas.stamp + age1)
    fresh = ver.verify(x, v, u, meas, meas.stamp + frac * age1)
    assert fresh.clearance >= old.clearance - 1e-12
    if old.verified:
        assert fresh.verified


def stale_pair(rng: np.random.Generator, lag: float, latency: float) -> tuple[Verdict, Verdict]:
    """Verdicts for one plan from measurements of one true motion taken ``lag`` s apart."""
    ver = VERIFIERS[("arm", 10.0)]
    x, v, u, meas, _ = scenario(rng, "arm", near=(0.6, 1.6))
    acc = ver.reachable.accel[:, None] * unit(rng, 3) * rng.random((3, 1))
    y0, w0 = meas.pos, meas.vel * 2.0  # up to 6 m/s at the hand: faster than dv

    def sample(s):
        return Measurement(s, ARM_NAMES, y0 + w0 * s + 0.5 * acc * s * s, w0 + acc * s, DT)

    now = lag + latency
    return ver.verify(x, v, u, sample(0.0), now), ver.verify(x, v, u, sample(lag), now)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([DT / 2, DT, 2 * DT, 4 * DT]),
    st.floats(0.0, 0.03),
)
def test_stale_measurement_of_the_same_motion_is_more_conservative(seed, lag, latency):
    """The same true motion (accelerations within the bounds, exact sensing) measured at two
    stamps: if the older measurement verifies a plan, the fresher one does too.

    Not a theorem for fast keypoints (the smallest sphere around two balls is not monotone under
    inclusion of the balls), but the fresher sets are far smaller in every realistic case."""
    old, fresh = stale_pair(np.random.default_rng(seed), lag, latency)
    if old.verified:
        assert fresh.verified


def test_stale_measurement_comparison_is_not_vacuous():
    rng = np.random.default_rng(99)
    pairs = [stale_pair(rng, float(rng.choice([DT, 2 * DT])), 0.01) for _ in range(300)]
    assert all(fresh.verified for old, fresh in pairs if old.verified)
    assert sum(old.verified for old, _ in pairs) >= 30
    assert sum(fresh.verified and not old.verified for old, fresh in pairs) >= 10


# ------------------------------------------------------------------------------ occupancy access


def test_expected_occupancy_access_for_the_planner():
    ver = make_verifier("body")
    rng = np.random.default_rng(0)
    _, _, _, meas, _ = scenario(rng, "body")
    ks = np.arange(10, 21, 10)
    exp = ver.expected_occupancy(meas, ks * DT, (ks + 1) * DT)
    reach = ver.reachable_occupancy(meas, ks * DT, (ks + 1) * DT)
    assert exp.shape == reach.shape == (2, len(ver.parts))
    assert ver.parts[0] == "forearm" and ver.parts[-1] == "head"
    assert np.all(exp.radius < reach.radius)
    # Head is a sphere: both ends coincide.
    assert np.allclose(exp.a[:, -1], exp.b[:, -1])
    # EE-sphere conflict query as the planner does it: signed distance to each part surface.
    gap = exp.distance_to_points(np.zeros(3)) - ver.config.ee_radius
    assert gap.shape == (2, len(ver.parts))
