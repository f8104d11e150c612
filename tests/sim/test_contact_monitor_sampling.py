"""The contact monitor counts contacts between its samples: a forearm
thrown through the robot's hand strictly between two physics substeps is counted (the samples
alone miss it), one thrown past it is not, and the bounds the check between samples rests on
hold (the person's sweep, the arm's levers)."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.human.motion import HumanMotion
from safeshield_env.sim.contact_monitor import ResampledContactMonitor
from safeshield_env.sim.human_body import motion_deviation_bounds

#: The control step (0-based) in which the forearm crosses the hand.
CROSS_STEP = 3


def _bar(ee: np.ndarray, h: float, dt: float, dz: float) -> HumanMotion:
    """A forearm along x through the hand's x, ``dz`` above its z, moving along y at
    ``0.5 / h`` m/s: at the samples around its crossing it is 0.25 m to either side (half a
    metre per substep), crossing ``ee``'s y halfway between substeps 2 and 3 of step
    ``CROSS_STEP``."""
    v = 0.5 / h
    tc = CROSS_STEP * dt + 2.5 * h
    t = np.linspace(-1.0, 2.0, 4)
    y = ee[1] + v * (t - tc)
    elbow = np.stack([np.full(4, ee[0] - 0.15), y, np.full(4, ee[2] + dz)], axis=1)
    wrist = elbow + np.array([0.25, 0.0, 0.0])
    shoulder = elbow - np.array([0.01, 0.0, 0.0])
    return HumanMotion(t=t, keypoints={"shoulder": shoulder, "elbow": elbow, "wrist": wrist})


def _run(robot: str, dz: float, between: bool, brute: bool = False) -> tuple[list, dict]:
    probe = DrawLetterEnv(robot={"name": robot})
    probe.reset(seed=0)
    ee = probe.arm.ee_state()[0]
    dt, n = probe.dt, probe.cfg.robot.substeps
    probe.close()
    env = DrawLetterEnv(
        robot={"name": robot}, motion=_bar(ee, dt / n, dt, dz), terminate_on_collision=False
    )
    if brute:
        env.monitor = ResampledContactMonitor(env.robot, env.human, n, resample=16)
    env.monitor.between = between
    env.reset(seed=0)
    costs = []
    for _ in range(CROSS_STEP + 3):
        # a slow move: the arm moves (contacts count), its hand stays where the bar crosses
        _, _, _, _, info = env.step(np.array([0.05, 0.0, 0.0]))
        costs.append(info["cost"])
    stats = dict(env.monitor.stats)
    env.close()
    return costs, stats


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_contact_between_samples_is_counted(robot):
    """The forearm passes through the hand between two substeps: at the samples alone no
    step has a contact; the monitor counts one in the crossing step, as a brute-force
    resampling does (so the contact is real)."""
    sampled, _ = _run(robot, 0.0, between=False)
    assert sampled == [0.0] * len(sampled)
    costs, stats = _run(robot, 0.0, between=True)
    expected = [0.0] * len(costs)
    expected[CROSS_STEP] = 1.0
    assert costs == expected
    assert stats["found"] == 1
    brute, _ = _run(robot, 0.0, between=False, brute=True)
    assert brute == expected


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_clear_pass_is_not_counted(robot):
    """The same throw 0.3 m below the hand's frame (under the fingers, a few centimetres
    clear): the check between samples has to bisect (the bound alone cannot clear half a
    metre per substep) and finds no contact; far from the arm it makes no query at all."""
    costs, stats = _run(robot, -0.3, between=True)
    assert costs == [0.0] * len(costs)
    assert stats["midpoints"] > 0 and stats["found"] == 0
    far, stats = _run(robot, 1.5, between=True)
    assert far == [0.0] * len(far)
    assert stats["intervals"] == 0


def test_sweep_bounds_hold_between_samples():
    """Random cubic-spline arms: every point of every part's capsule axis (hand extension
    included) stays within ``lin s / tau + dev`` of its place at either end of an interval,
    checked densely, for intervals of 1/240 s to 1/15 s."""
    rng = np.random.default_rng(3)
    env = DrawLetterEnv()
    body = env.human
    try:
        for trial in range(30):
            t = np.arange(12) * float(rng.uniform(0.03, 0.2))
            base = rng.normal(0.0, 0.3, (12, 3)).cumsum(axis=0) * rng.uniform(0.1, 3.0)
            kp = {
                name: base + rng.normal(0.0, 0.15, (12, 3)) + off
                for name, off in zip(body.motion.names, rng.normal(0.0, 0.3, (99, 3)))
            }
            body.motion = HumanMotion(t=t, keypoints=kp, loop=bool(trial % 2))
            acc, jump, _ = motion_deviation_bounds(body.motion)
            assert acc.shape == (len(body.motion.names),)
            for tau in (1 / 240, 1 / 60, 1 / 15):
                t0 = float(rng.uniform(-0.2, t[-1] + 0.2))
                ss = np.linspace(0.0, tau, 41)
                poses = body.poses(t0 + ss)
                kp = poses.keypoints
                lin, dev, _, _ = body.sweep_bounds(kp[0], kp[-1:], tau, t0)
                seg = poses.segments  # (41, P, 2, 3)
                lam = np.linspace(0.0, 1.0, 11)[None, None, :, None]
                pts = seg[:, :, :1] + lam * (seg[:, :, 1:] - seg[:, :, :1])  # (41, P, 11, 3)
                from_a = np.linalg.norm(pts - pts[:1], axis=-1).max(axis=-1)
                from_b = np.linalg.norm(pts - pts[-1:], axis=-1).max(axis=-1)
                s = ss[:, None] / tau
                assert np.all(from_a <= lin * s + dev + 1e-9), (trial, tau)
                assert np.all(from_b <= lin * (1 - s) + dev + 1e-9), (trial, tau)
    finally:
        env.close()


@pytest.mark.parametrize("robot", ["panda", "iiwa"])
def test_joint_levers_bound_the_links_motion(robot):
    """Random straight joint moves: no point of any link's bounding sphere (centre and
    surface points, fixed in the link's frame) moves farther than ``sum_k |dq_k| lever_k``
    along the move."""
    from scipy.spatial.transform import Rotation

    env = DrawLetterEnv(robot={"name": robot})
    arm, mon = env.arm, env.monitor
    centres, radii, _ = env.human.link_spheres
    lo, hi = env.robot_model.chain.lower, env.robot_model.chain.upper
    rng = np.random.default_rng(1)
    dirs = np.vstack([np.zeros(3), np.eye(3), -np.eye(3)])  # the centre and six surface points

    def points(q):
        arm.drive(q, np.zeros(len(q)))
        f = arm.link_frames()
        local = centres[:, None, :] + radii[:, None, None] * dirs[None]  # (L, 7, 3)
        rot = Rotation.from_quat(f[:, 3:]).as_matrix()  # (L, 3, 3)
        return f[:, None, :3] + np.einsum("lij,lkj->lki", rot, local)

    ratios = []
    try:
        for _ in range(40):
            qa = rng.uniform(lo, hi)
            qb = np.clip(qa + rng.normal(0.0, 0.3, len(qa)), lo, hi)
            reach = float(np.abs(qb - qa) @ mon._levers)
            start = points(qa)
            worst = 0.0
            for s in np.linspace(0.0, 1.0, 9)[1:]:
                moved = np.linalg.norm(points(qa + s * (qb - qa)) - start, axis=-1)
                worst = max(worst, float(moved.max()))
            assert worst <= reach + 1e-6
            ratios.append(worst / reach)
        assert max(ratios) > 0.4, ratios  # (not vacuous: the bound is tight somewhere)
    finally:
        env.close()
