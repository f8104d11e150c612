"""The simulated body is posed from the current keypoints (issue 22): every PyBullet piece lies
inside the segment between the part's current keypoints (hand extension included), at the
part's radius, so inside the shield's inflated model of that part, at every physics substep,
for every shipped, shared and scripted motion, at control rates 30-480 Hz."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.geometry import point_segment_distance
from safeshield_env.human.body import PARTS
from safeshield_env.human.motion import KEYPOINTS, HumanMotion
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.sim.human_body import MIN_PIECE, RUNGS, HumanBody, rung_of
from safeshield_env.sim.simulation import Simulation
from safeshield_env.testing import model_bounds
from safeshield_env.testing.adversary import standing_pose
from safeshield_env.testing.bones import BoneLengthHuman
from tests.conftest import SHARED_DATA

#: Slack (m) of PyBullet's single-precision poses (1 um: float32 rounding at metre scale is
#: ~0.1 um).
TOL = 1e-6


def _segment_motion(a: np.ndarray, b: np.ndarray) -> HumanMotion:
    """A still forearm from ``a`` (elbow) to ``b`` (wrist), with a shoulder behind it."""
    t = np.array([0.0, 1.0])
    u = (b - a) / max(np.linalg.norm(b - a), 1e-12)
    kp = {"shoulder": a - 0.3 * u, "elbow": a, "wrist": b}
    return HumanMotion(t=t, keypoints={k: np.tile(v, (2, 1)) for k, v in kp.items()})


def _check_inside(body: HumanBody, slack: dict[str, float] | None = None) -> None:
    """Every piece PyBullet holds is within ``slack[part]`` (default: the part's radius plus
    extension) of the segment between the part's current keypoints, and the pieces cover
    the segment from its first keypoint to its far end."""
    segs = dict(zip([p.name for p in body.parts], body.segments))
    by_part: dict[str, list[np.ndarray]] = {}
    for spec, ends, radius in body.piece_segments():
        a, far = segs[spec.name]
        b = far if spec.extend == 0.0 else far - spec.extend * _unit(far - a)
        reach = (slack or {}).get(spec.name, spec.reach)
        d = point_segment_distance(ends, a, b) + radius
        assert np.all(d <= reach + TOL), (spec.name, d, reach)
        assert radius == spec.radius
        by_part.setdefault(spec.name, []).append(ends)
    for spec in body.parts:  # coverage: the pieces span [a, far] (below MIN_PIECE up to it)
        a, far = segs[spec.name]
        length = float(np.linalg.norm(far - a))
        if spec.a == spec.b:
            continue
        u = _unit(far - a)
        s = [np.sort((e - a) @ u) for e in by_part[spec.name]]
        lo, hi = min(x[0] for x in s), max(x[1] for x in s)
        assert lo == pytest.approx(0.0, abs=TOL) and hi == pytest.approx(length, abs=TOL)
        if length >= MIN_PIECE and length < MIN_PIECE * 2**RUNGS:
            (a0, a1), (b0, b1) = sorted(s, key=lambda x: x[0])
            assert a1 >= b0 - TOL  # no gap between the two pieces


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v)
    return v / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def sim():
    with Simulation() as s:
        robot = s.add_shape("sphere", 0.01)  # stands in for the robot's body id
        yield s, robot


def test_rungs_cover_exactly_at_powers_of_two():
    pieces = MIN_PIECE * 2.0 ** np.arange(RUNGS)
    assert np.array_equal(rung_of(pieces), np.arange(RUNGS))
    below = np.nextafter(pieces, 0.0)
    assert np.array_equal(rung_of(below), np.arange(RUNGS) - 1)
    assert rung_of(np.array([0.0]))[0] == -1 and rung_of(np.array([1e3]))[0] == RUNGS - 1


@pytest.mark.parametrize(
    "length", [0.0, 0.004, 0.00999, 0.01, 0.0137, 0.02, 0.05, 0.16, 0.1999, 0.27, 0.6, 2.0, 4.0]
)
def test_pieces_join_the_current_keypoints(sim, length):
    s, robot = sim
    a = np.array([0.3, -0.2, 1.1])
    b = a + length * _unit(np.array([0.2, 0.5, -0.3]))
    body = HumanBody(s, _segment_motion(a, b), robot)
    body.update(0.0)
    _check_inside(body)
    # and the contact monitor sees exactly that body: a probe just beyond the hand's tip, the
    # elbow's end, and the mid-forearm surface
    probe = s.add_shape("sphere", 0.001)
    forearm = body.parts.index(next(p for p in PARTS if p.name == "forearm"))
    fa = body.segments[forearm]
    u = _unit(fa[1] - fa[0])
    e = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    side = _unit(np.cross(u, e))
    r = 0.04
    for point, inside in (
        (fa[1] + (r + 0.003) * u, False),
        (fa[1] + (r - 0.003) * u, True),
        (fa[0] - (r + 0.003) * u, False),
        (0.5 * (fa[0] + fa[1]) + (r + 0.003) * side, False),
        (0.5 * (fa[0] + fa[1]) + (r - 0.003) * side, True),
    ):
        s.set_base_poses([probe], point[None])
        d = min(
            (pt.distance for _, b_id in body.active_bodies() if _ == body.parts[forearm]
             for pt in s.closest_points(probe, b_id, 0.05)),
            default=np.inf,
        )  # fmt: skip
        assert (d <= 0.0) == inside, (length, point, d)
    s.set_base_poses([probe], np.array([[0.0, 0.0, -9.0]]))


@settings(max_examples=40, deadline=None)
@example(lengths=[0.0, 1e-09], direction=(1.0, 0.0, 0.0))  # a forearm too short to point
@example(lengths=[1e-9, 1.0000001e-9, 2e-9, 0.5], direction=(0.3, -0.2, 0.9))
@given(
    lengths=st.lists(st.floats(0.0, 3.0), min_size=2, max_size=8),
    direction=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda d: np.linalg.norm(d) > 0.1),
)
def test_bones_that_change_length_stay_inside(lengths, direction):
    """Any sequence of forearm lengths (rungs switching up and down, across the spheres): the
    pieces in use follow, the ones out of use leave no trace."""
    # a world of its own per example: in a shared one every body added makes PyBullet's
    # collision-filter calls slower (40 examples took ~2 min)
    with Simulation() as s:
        _bones_stay_inside(s, s.add_shape("sphere", 0.01), lengths, direction)


def _bones_stay_inside(s: Simulation, robot: int, lengths: list, direction: tuple) -> None:
    a = np.array([0.1, 0.4, 1.0])
    u = _unit(np.array(direction))
    t = np.arange(len(lengths), dtype=float)
    kp = {
        "shoulder": np.tile(a - 0.3 * u, (t.size, 1)),
        "elbow": np.tile(a, (t.size, 1)),
        "wrist": a + np.array(lengths)[:, None] * u,
    }
    body = HumanBody(s, HumanMotion(t=t, keypoints=kp), robot)
    poses = body.poses(t)  # at the samples the spline is exact
    for i in range(t.size):
        body.set_pose(poses, i)
        _check_inside(body)
        d = np.linalg.norm(body.segments[1, 1] - body.segments[1, 0])
        # the hand extends the forearm 0.15 m along it; a forearm of 1 nm or less has no
        # direction, and the hand then points up (+z)
        bone = kp["wrist"][i] - a
        n = np.sqrt(bone @ bone)
        along = bone / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
        assert d == pytest.approx(np.linalg.norm(bone + 0.15 * along), abs=1e-9)


# -- every motion, at every control rate, at every physics substep, inside the shield's model --
def _motions() -> list:
    out = ["embedded:cmu_62_07", "deepmimic:walk", "deepmimic:punch", "deepmimic:kick"]
    for rel in ("mocap/vicon_csv/CollaborativeHammering_0.csv", "mocap/bvh/62_03.bvh"):
        out.append(pytest.param(str(SHARED_DATA / rel), id=rel.split("/")[-1]))
    return out


class _Spy:
    """Checks the body against the presets' inflations at every physics substep the env
    computes a pose for (every row of every :meth:`HumanBody.poses`, placed in PyBullet and
    read back), and that every contact query sees a pose of its own substep placed at once
    (the env poses the body only where a query or the step's end looks at it, and defers the
    latter: a query on a stale or deferred pose would be a query between poses)."""

    def __init__(self, body: HumanBody, slack: dict[str, float]):
        self.body, self.slack, self.rows, self.queries = body, slack, 0, 0
        self._poses, self._set, self._query = body.poses, body.set_pose, body.in_contact
        self._fresh = False
        body.poses, body.set_pose, body.in_contact = self._poses_checked, self, self._in_contact

    def _poses_checked(self, times):
        poses = self._poses(times)
        for i in range(len(poses.rungs)):
            self._set(poses, i)
            _check_inside(self.body, self.slack)
            self.rows += 1
        return poses

    def __call__(self, poses, i=0, defer=False):
        self._set(poses, i, defer=defer)
        self._fresh = not defer

    def _in_contact(self, parts=None) -> bool:
        assert self._fresh, "contact query on the pose of an earlier substep"
        self._fresh = False
        self.queries += 1
        return self._query(parts)


def _inflations(preset: str) -> dict[str, float]:
    cfg = ShieldConfig.load(preset)
    return {p.name: getattr(cfg.inflation, p.inflation) for p in cfg.parts}


# 120 and 480 Hz (finer substeps, 1-2 s per motion) are `make test` only
@pytest.mark.parametrize(
    "rate", [30.0] + [pytest.param(r, marks=pytest.mark.slow) for r in (120.0, 480.0)]
)
@pytest.mark.parametrize("motion", _motions())
def test_every_motion_inside_the_model_at_every_substep(motion, rate):
    if not motion.startswith(("embedded:", "deepmimic:")) and not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    env = DrawLetterEnv(
        letter="M", human_motion=motion, control_rate_hz=rate, terminate_on_collision=False
    )
    try:
        env.reset(seed=0)
        # the tightest inflation of the shipped presets that model the part
        slack = {}
        for preset in ("default", "sara", "paper"):
            for k, v in _inflations(preset).items():
                slack[k] = min(slack.get(k, np.inf), v)
        spy = _Spy(env.human, slack)
        start = env.arm.q.copy()
        steps = int(rate * 0.5)  # half a second of motion
        for _ in range(steps):
            env.step(env.action_space.sample() * 0.0 + 0.3)
        # every substep's pose was checked; the queries (where a part was near) saw their own
        assert spy.rows == steps * env.cfg.robot.substeps
        assert float(np.abs(env.arm.q - start).max()) > 0.05  # the arm did move
    finally:
        env.close()


@pytest.mark.parametrize("rate", [30.0, 60.0, 240.0])
def test_bone_length_adversary_inside_the_model(rate):
    cfg = ShieldConfig.load("default")
    pose = standing_pose(np.array([0.6, -0.5, 1.2]), np.array([0.0, 1.0, 0.0]))
    base = HumanMotion(
        t=np.array([0.0, 10.0]),
        keypoints={n: np.tile(pose[i], (2, 1)) for i, n in enumerate(KEYPOINTS)},
    )
    human = BoneLengthHuman(base, **model_bounds(cfg))
    env = DrawLetterEnv(letter="S", motion=human, control_rate_hz=rate)
    try:
        env.reset(seed=1)
        spy = _Spy(env.human, _inflations("default"))
        steps = int(rate * 0.5)
        for _ in range(steps):
            env.step(np.zeros(3))
        # at rest: no contact query; every substep's pose checked
        assert spy.queries == 0 and spy.rows == steps * env.cfg.robot.substeps
        lengths = human.bone_lengths(np.linspace(0.0, 0.5, 200))
        assert max(np.ptp(v) for v in lengths.values()) > 0.05  # the bones did change
    finally:
        env.close()


def test_pieces_are_still_under_physics_and_seen_by_queries():
    """The body's shapes sleep for good (the physics step skips them): physics steps leave
    every piece where it was put, and the contact monitor still sees them there."""
    env = DrawLetterEnv(letter="M", robot={"control": "dynamic"}, terminate_on_collision=False)
    try:
        env.reset(seed=0)
        before = [ends.copy() for _, ends, _ in env.human.piece_segments()]
        for _ in range(50):
            env.sim.step()
        after = [ends for _, ends, _ in env.human.piece_segments()]
        # (the link's pose read back after a step differs by rounding only, 1e-16 m)
        assert max(float(np.abs(a - b).max()) for a, b in zip(before, after)) <= 1e-12
        # a piece moved onto the arm's EE (by a reset, as the env moves them) is seen at once
        spec, body_id = env.human.active_bodies()[0]
        ee, _ = env.arm.ee_state()
        env.sim.place(body_id, ee.tolist(), [0.0, 0.0, 0.0, 1.0])
        assert env.human.in_contact()
        env.sim.step()
        assert env.human.in_contact()
    finally:
        env.close()
