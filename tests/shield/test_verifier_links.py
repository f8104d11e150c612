"""The default shield's compiled check (``robot_reach: links``, every human model, models mixed
per part) against the numpy reference (:meth:`Verifier.explain`), and against a brute-force
reference that knows nothing of the verifier.

The brute-force reference takes its bounds from fixed published numbers typed here (paper Table
I: hand 189, elbow 163 m/s^2, the elbow's for the rest; ``configs/shield/default.yaml``: speeds
2.0 m/s from ISO 13855, dy 0.005 m; inflations 0.205 m forearm incl. hand, 0.08 m upper arm
(paper), 0.25 m torso, 0.15 m head), and measures the human with a simulated sensor (a backward
difference of noisy positions, noise pushed the worst way). The human it then plays is a true
trajectory within those bounds (accelerating at the bound toward the robot before the stamp,
pursuing the robot's nearest link point after it); the robot follows the plan's joint path
(straight lines in joint space between the controller's steps, as the env's kinematic control
moves it), sampled densely, each link a static capsule. A verified plan must keep every
sampled link capsule apart from every true, inflated part while the robot moves. Scenes are
random, and each is also moved to the verifier's own boundary (bisection on the human's
distance) and checked just on the verified side of it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safeshield_env.geometry import segment_distance
from safeshield_env.human.motion import KEYPOINTS
from safeshield_env.human.sensor import Measurement
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.shield import Verifier
from safeshield_env.shield.config import ShieldConfig

DT = 1.0 / 60.0
#: Paper Table I maxima (m/s^2); the elbow's for the shoulder, trunk and head (default.yaml).
TABLE_I = {"hand": 189.0, "elbow": 163.0, "shoulder": 163.0, "trunk": 163.0, "head": 163.0}
#: configs/shield/default.yaml: max_speed 2.0 m/s on every class (ISO 13855), dy 0.005 m.
V_MAX = 2.0
DY = 0.005
#: Part inflations (m): paper (forearm incl. hand 0.205, upper arm 0.08), torso 0.25, head 0.15.
INFLATION = {"forearm": 0.205, "upper_arm": 0.08, "torso": 0.25, "head": 0.15}
#: Parts: (keypoint a, keypoint b, inflation).
PARTS = {
    "forearm": ("elbow", "wrist", "forearm"),
    "upper_arm": ("shoulder", "elbow", "upper_arm"),
    "other_forearm": ("other_elbow", "other_wrist", "forearm"),
    "other_upper_arm": ("other_shoulder", "other_elbow", "upper_arm"),
    "torso": ("pelvis", "neck", "torso"),
    "head": ("head", "head", "head"),
}
CLASS = {
    "wrist": "hand", "other_wrist": "hand", "elbow": "elbow", "other_elbow": "elbow",
    "shoulder": "shoulder", "other_shoulder": "shoulder", "pelvis": "trunk", "neck": "trunk",
    "head": "head",
}  # fmt: skip
MODELS = {
    "default": None,
    "acceleration": ["acceleration"],
    "velocity": ["velocity"],
    "combined": ["combined"],
    "mixed": {
        "forearm": ["velocity"],
        "upper_arm": ["combined"],
        "other_forearm": ["acceleration"],
        "other_upper_arm": ["acceleration", "velocity"],
        "torso": ["combined"],
        "head": ["acceleration", "combined"],
    },
}
ROBOT = RobotConfig()
A_MAX = math.sqrt(3.0) * ROBOT.a_max  # the env clips per axis; the verifier bounds the norm


def test_the_default_preset_is_the_published_one():
    """The brute-force reference types the published numbers; the preset must say the same."""
    cfg = ShieldConfig.load("default")
    assert cfg.model == "body" and cfg.robot_reach == "links"
    assert cfg.used_models() == ("acceleration", "combined")
    assert cfg.reachable.by_class() == TABLE_I
    assert set(cfg.max_speed.by_class().values()) == {V_MAX}
    assert cfg.dy == DY and cfg.dv == "auto"
    assert {k: getattr(cfg.inflation, k) for k in INFLATION} == INFLATION
    assert {p.name: (*p.joints, p.inflation) for p in cfg.parts} == PARTS


def _config(models) -> ShieldConfig:
    return ShieldConfig.load("default", **({} if models is None else {"human_models": models}))


_VERIFIERS: dict = {}


def verifier(robot: str, models: str) -> Verifier:
    key = (robot, models)
    if key not in _VERIFIERS:
        model = RobotModel.load(robot, dt=DT)
        ver = Verifier(_config(MODELS[models]), DT, ROBOT.a_brake, a_max=A_MAX, robot=model)
        _VERIFIERS[key] = ver
    return _VERIFIERS[key]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)


def _bounds(cfg: ShieldConfig) -> tuple[np.ndarray, float]:
    """The true human's limits: the bounds every model the config uses relies on (typed)."""
    used = cfg.used_models()
    acc = np.array([TABLE_I[CLASS[n]] for n in KEYPOINTS])
    if not any(m in ("acceleration", "combined") for m in used):
        acc = np.full(len(KEYPOINTS), 1e4)  # unbounded: a step to the speed bound
    speed = V_MAX if any(m in ("velocity", "combined") for m in used) else math.inf
    return acc, speed


def _pursue(p, v, target, acc, speed, h):
    """One step of bang-bang pursuit of ``target`` (per keypoint) at ``acc``, speed-capped."""
    a = _unit(target - p) * acc[:, None]
    v_new = v + a * h
    s = np.linalg.norm(v_new, axis=-1, keepdims=True)
    v_new = np.where(s > speed, v_new / np.maximum(s, 1e-12) * speed, v_new)
    return p + 0.5 * (v + v_new) * h, v_new


class Scene:
    """A robot state and proposal, and a true human near one of its links (before the stamp)."""

    def __init__(self, rng: np.random.Generator, model: RobotModel, cfg: ShieldConfig):
        lo, hi = model.chain.lower, model.chain.upper
        self.q = np.clip(model.home + rng.normal(0.0, 0.3, model.dof), lo + 0.05, hi - 0.05)
        self.x = model.kinematics.ee_pose(self.q)[0]
        self.v = _unit(rng.normal(size=3)) * rng.uniform(0.0, 1.0) * (rng.random() > 0.15)
        self.u = _unit(rng.normal(size=3)) * rng.uniform(0.0, A_MAX) * (rng.random() > 0.1)
        caps = model.capsules_at(self.q)
        j = rng.integers(len(caps.radius))
        self.aim = caps.a[j] + rng.random() * (caps.b[j] - caps.a[j])
        self.n = _unit(rng.normal(size=3))
        # a random body, wrist at the origin (moved to aim + d n by ``at``)
        wrist = np.zeros(3)
        elbow = wrist + 0.27 * _unit(rng.normal(size=3))
        shoulder = elbow + 0.3 * _unit(rng.normal(size=3))
        o_sh = shoulder + 0.35 * _unit(rng.normal(size=3))
        o_el = o_sh + 0.3 * _unit(rng.normal(size=3))
        neck = 0.5 * (shoulder + o_sh) + 0.05 * _unit(rng.normal(size=3))
        self.body = np.array([
            shoulder, elbow, wrist, o_sh, o_el, o_el + 0.27 * _unit(rng.normal(size=3)),
            neck - 0.5 * _unit(rng.normal(size=3) + [0, 0, 3]), neck,
            neck + 0.2 * _unit(rng.normal(size=3) + [0, 0, 3]),
        ])  # fmt: skip
        self.acc, self.speed = _bounds(cfg)
        cap = min(self.speed, 3.0)
        self.v_start = _unit(rng.normal(size=(9, 3))) * (cap * rng.random((9, 1)))
        self.diff_dt = float(rng.choice([DT, 2 * DT]))
        self.age = float(rng.choice([0.0, DT, rng.uniform(0.0, 0.05)]))
        self.stamp = float(rng.uniform(0.0, 5.0))

    def at(self, d: float):
        """The true human (state at the stamp) with the wrist ``d`` from the aimed link point,
        and what the simulated sensor measured."""
        start = self.body + self.aim + d * self.n
        # the history: accelerating at the bound toward the robot, speed-capped
        p, v, h = start.copy(), self.v_start.copy(), self.diff_dt / 20
        for _ in range(20):
            p, v = _pursue(p, v, np.broadcast_to(self.aim, p.shape), self.acc, self.speed, h)
        toward = _unit(self.aim - p)
        # worst noise: the newer sample away from the robot, the older toward it (|n| = dy)
        pos = p - DY * toward
        vel = (pos - (start + DY * _unit(self.aim - start))) / self.diff_dt
        meas = Measurement(self.stamp, tuple(KEYPOINTS), pos, vel, self.diff_dt)
        return p, v, meas


def true_gap(ver: Verifier, sc: Scene, p, v, inputs: np.ndarray, n_sub: int = 12) -> float:
    """Smallest gap between the sampled robot links and the true inflated parts while the robot
    moves, the human pursuing the nearest link point (inf: the robot never moves)."""
    model = ver.robot
    xs = [sc.x]
    vel = sc.v.copy()
    moving = []
    for u in inputs:
        moving.append(bool(np.any(vel) or np.any(u)))
        xs.append(xs[-1] + vel * DT + 0.5 * u * DT * DT)
        vel = vel + u * DT
    joints, _ = model.predict_plan(sc.q, np.array(xs[1:]))
    joints = np.vstack([sc.q[None], joints])
    ia = [KEYPOINTS.index(a) for a, _, _ in PARTS.values()]
    ib = [KEYPOINTS.index(b) for _, b, _ in PARTS.values()]
    infl = np.array([INFLATION[i] for _, _, i in PARTS.values()])
    h = DT / n_sub
    # the human moves during the measurement's age first (the robot is where it is)
    for _ in range(max(1, round(sc.age / h))):
        p, v = _pursue(p, v, np.broadcast_to(model.capsules_at(sc.q).a[0], p.shape),
                       sc.acc, sc.speed, sc.age / max(1, round(sc.age / h)))  # fmt: skip
    gap = math.inf
    for k in range(len(inputs)):
        for s in range(1, n_sub + 1):
            q = joints[k] + (joints[k + 1] - joints[k]) * (s / n_sub)
            caps = model.capsules_at(q)
            # pursue the nearest point of the nearest link
            mid = 0.5 * (caps.a + caps.b)
            near = mid[np.argmin(np.linalg.norm(p[:, None] - mid[None], axis=-1), axis=1)]
            p, v = _pursue(p, v, near, sc.acc, sc.speed, h)
            if not moving[k]:
                continue
            d = segment_distance(
                caps.a[:, None], caps.b[:, None], p[ia][None], p[ib][None]
            )  # (L, P)
            gap = min(gap, float(np.min(d - caps.radius[:, None] - infl[None])))
    return gap


def _boundary(ver: Verifier, sc: Scene) -> float | None:
    """Distance (m) just on the verified side of where the verdict flips, or None."""

    def ok(d):
        _, _, meas = sc.at(d)
        return ver.verify(sc.x, sc.v, sc.u, meas, sc.stamp + sc.age, q=sc.q).verified

    lo, hi = 0.0, 3.0
    if ok(lo) or not ok(hi):
        return None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


CASES = [(r, m) for r in ("panda", "iiwa") for m in MODELS]


def _params(fast: tuple[str, str]) -> list:
    """``CASES``, all but ``fast`` marked slow: ``make test-fast`` checks one case of each test
    (2-8 s each), ``make test`` every robot and model."""
    return [pytest.param(*c, marks=() if c == fast else pytest.mark.slow) for c in CASES]


@pytest.mark.parametrize("robot, models", _params(("iiwa", "mixed")))
def test_compiled_default_shield_agrees_with_explain(robot, models):
    ver = verifier(robot, models)
    rng = np.random.default_rng(CASES.index((robot, models)))
    checked = {True: 0, False: 0}
    for i in range(60):
        sc = Scene(rng, ver.robot, ver.config)
        edge = _boundary(ver, sc)
        for d in [rng.uniform(0.0, 1.5)] + ([edge, edge * (1 - 1e-6)] if edge else []):
            _, _, meas = sc.at(d)
            now = sc.stamp + sc.age
            verdict = ver.verify(sc.x, sc.v, sc.u, meas, now, q=sc.q)
            ref = ver.explain(sc.x, sc.v, sc.u, meas, now, q=sc.q)
            np.testing.assert_allclose(verdict.stop_inputs, ref.inputs[1:], atol=1e-12)
            c = float(ref.clearance.min())
            if abs(c) > 1e-9:
                assert verdict.verified == ref.verified, (i, d, verdict, c)
                checked[verdict.verified] += 1
            if not verdict.verified and np.isfinite(c):
                assert verdict.clearance == pytest.approx(c, abs=1e-9)
            if verdict.verified:
                assert 0.0 < verdict.clearance <= c + 1e-9
    assert checked[True] >= 20 and checked[False] >= 20, checked


@pytest.mark.parametrize("robot, models", _params(("panda", "default")))
def test_default_shield_sound_against_a_brute_force_reference(robot, models):
    ver = verifier(robot, models)
    rng = np.random.default_rng(100 + CASES.index((robot, models)))
    verified = close = 0
    for i in range(60):
        sc = Scene(rng, ver.robot, ver.config)
        edge = _boundary(ver, sc)
        for d in [rng.uniform(0.0, 1.0)] + ([edge] if edge else []):
            p, v, meas = sc.at(d)
            verdict = ver.verify(sc.x, sc.v, sc.u, meas, sc.stamp + sc.age, q=sc.q)
            if not verdict.verified:
                continue
            inputs = np.vstack([sc.u[None], verdict.stop_inputs])
            gap = true_gap(ver, sc, p.copy(), v.copy(), inputs)
            assert gap > 0.0, (robot, models, i, d, gap, verdict)
            verified += 1
            close += gap < 0.1
    # not vacuous: many verified plans, some of them near misses (fewer where a part's velocity
    # model assumes accelerations the true human, bounded by another part's model, lacks)
    assert verified >= 20 and close >= 4, (verified, close)
