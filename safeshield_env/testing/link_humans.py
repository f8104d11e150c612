"""Humans that stand still, or walk in slowly, with a hand in the path of one robot link.

Slow and still humans are the dangerous ones for a shield whose robot model covers only part of
the arm (the end effector, say): a hand held a few millimetres behind the robot's elbow is never
near the end effector, moves not at all, and is hit when the elbow swings back. These humans
attack that case on purpose; run them against any shield through ``DrawLetterEnv(motion=...)``
and count ``info["contacts_while_moving"]``:

>>> path = joint_path(DrawLetterEnv(letter="M", human_motion=None), TrackingController(10.0))
>>> attack = still_human(RobotModel.load("panda"), path, "panda_link3", "behind", "low")
>>> env = DrawLetterEnv(letter="M", motion=attack.motion)  # doctest: +SKIP

Construction. ``path`` is the robot's joints at every control step of one run without a human
([`joint_path`][safeshield_env.testing.link_humans.joint_path]; the env's kinematic control moves
the joints on straight lines between them). The link's *path* is the set of its collision-mesh
vertices (convex-hull vertices of the meshes PyBullet collides with, plus PyBullet's 1 mm margin) at
those steps. The hand is the physical one (``safeshield_env.sim.human_body.HumanBody``): the forearm
capsule from the elbow to 0.15 m beyond the wrist, radius 0.04 m, on a straight arm (upper arm
``safeshield_env.testing.adversary.UPPER_ARM``, forearm
``safeshield_env.testing.adversary.FOREARM``) reaching from the shoulder along ``u``:
horizontal from the human's side towards the robot (``APPROACHES``), tilted down just enough
to put the shoulder at a height in ``SHOULDER_HEIGHT`` (a kneeling person reaches down to
low links). The hand's tip is placed so that it reaches ``depth`` into the link's path (the
deepest penetration of the hand capsule into a vertex over all steps: with ``depth > 0`` the
contact monitor sees a contact at that step, because PyBullet's shape contains the vertex).

Candidates are the vertices of the link's path (one per 5 mm cell of hand-tip positions);
``level`` ``"low"`` tries the lowest ones first, ``"high"`` the highest (or, with ``rng``, random
ones from the lower or upper half), at most ``MAX_CANDIDATES`` in full. A candidate is kept
when

- at ``t = 0`` the hand capsule is at least ``clearance`` from every link's collision shape
  (the convex hull of its vertices plus PyBullet's margin, a lower bound on the gap to within
  1 mm; PyBullet's shapes are inside those hulls): the hand does not touch the robot at the
  start (a first batch test uses the vertices only);
- until the hand first meets the link's vertices, no other link's vertex enters the hand
  capsule (so the first contact is, up to faces between vertices, with the attacked link), and
  that contact is on a step where the robot moves;
- the hand's tip stays more than ``ee_distance`` from the end effector on every step it meets
  the link (the hand is nowhere near the EE: an EE-only model never sees it);
- the rest of the body (upper arms, other forearm, torso, head; ``standing_pose``, facing
  the robot) stays ``body_clearance`` from every link capsule on every step.

[`walking_human`][safeshield_env.testing.link_humans.walking_human] uses the same pose at the end of
a slow walk: a rigid translation along the approach from ``distance`` further back, a smooth
raised-cosine start, cruise at ``speed``, a smooth stop (or slow-down to ``creep``), so that the
hand is inside the path before the link comes; its contact is on a step after it has arrived. Both
return a [`LinkAttack`][safeshield_env.testing.link_humans.LinkAttack] whose ``motion`` is a
world-frame [`HumanMotion`][safeshield_env.human.motion.HumanMotion].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.spatial import ConvexHull

from safeshield_env.errors import SafeShieldError
from safeshield_env.geometry import point_segment_distance, segment_distance
from safeshield_env.human.motion import KEYPOINTS, HumanMotion
from safeshield_env.robot.capsules import PYBULLET_MARGIN, point_hull_distance
from safeshield_env.robot.model import RobotModel
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.sim.human_body import PARTS
from safeshield_env.testing.adversary import FOREARM, UPPER_ARM, standing_pose

#: Horizontal direction from the human towards the robot, per approach (the robot draws in
#: front of it, at +x): from behind the robot, from its left (+y) or its right (-y).
APPROACHES: dict[str, tuple[float, float, float]] = {
    "behind": (1.0, 0.0, 0.0),
    "left": (0.0, -1.0, 0.0),
    "right": (0.0, 1.0, 0.0),
}
#: Which contact points are tried first: the lowest or the highest.
LEVELS: tuple[str, ...] = ("low", "high")
#: Range (m, world z) of the shoulder's height: kneeling to standing (the robot's base is at
#: z = 0 on a 0.45 m pedestal).
SHOULDER_HEIGHT: tuple[float, float] = (0.8, 1.5)
#: Sample rate (Hz) of the returned motions (a cubic spline interpolates between samples).
SAMPLE_RATE = 120.0
#: Most candidates examined in full before giving up.
MAX_CANDIDATES = 120

_HAND = next(p for p in PARTS if p.name == "forearm")
#: Shoulder to the centre of the hand's tip on the straight arm, m.
REACH = UPPER_ARM + FOREARM + _HAND.extend
_BODY = tuple(p for p in PARTS if p.name != "forearm")
_Z = np.array([0.0, 0.0, 1.0])
_IS, _IE, _IW = (KEYPOINTS.index(n) for n in ("shoulder", "elbow", "wrist"))


@dataclass(frozen=True, eq=False)
class LinkAttack:
    """A human placed against one robot link, and how it meets the link on the given path.

    Attributes
    ----------
    motion : HumanMotion
        World-frame motion of every keypoint (``placement=None``), for
        ``DrawLetterEnv(motion=...)``.
    link : str
        The attacked link capsule (``RobotModel.capsules[j].name``).
    approach, level : str
        As asked (``APPROACHES``, ``LEVELS``).
    contact_step : int
        First step of the path on which the hand meets the link's vertices.
    depth : float
        Deepest penetration (m) of the hand capsule into the link's vertices over the path.
    clearance : float
        Gap (m) at ``t = 0`` between the hand capsule and the nearest link capsule.
    ee_distance : float
        Smallest distance (m) of the hand's tip from the EE on the steps it meets the link.
    body_clearance : float
        Smallest gap (m) between the rest of the body and any link capsule over the path.
    tip : ndarray, shape (3,)
        The hand's tip at ``contact_step``.
    """

    motion: HumanMotion
    link: str
    approach: str
    level: str
    contact_step: int
    depth: float
    clearance: float
    ee_distance: float
    body_clearance: float
    tip: np.ndarray


def joint_path(env: gym.Env, policy: Callable[[np.ndarray], Any], seed: int = 0) -> np.ndarray:
    """The robot's joints (K + 1, n) over one episode of ``policy`` in ``env``: at the reset,
    then after every step (one [`run_episodes`][safeshield_env.rollout.run_episodes] episode).

    Run it without a human (``human_motion=None``) and with the letter and robot the attacked
    env will use; the env's controller is deterministic, so the robot takes the same path when
    the human is added and the policy does not look at it (``TrackingController`` does not).
    """
    rows: list[np.ndarray] = []

    def record(step: Step) -> None:
        rows.append(step.env.unwrapped.joint_positions())

    run_episodes(env, policy, episodes=1, seed=seed, on_step=record)
    return np.array(rows)


def still_human(
    model: RobotModel,
    path: np.ndarray,
    link: str,
    approach: str = "behind",
    level: str = "low",
    **options: Any,
) -> LinkAttack:
    """A human who does not move, the hand reaching ``depth`` into ``link``'s path.

    Parameters
    ----------
    model : RobotModel
        The robot (``RobotModel.load("panda")``).
    path : ndarray, shape (K + 1, n)
        Joints at every control step
        ([`joint_path`][safeshield_env.testing.link_humans.joint_path]).
    link : str
        Name of one of ``model.capsules`` (e.g. ``"panda_link3"``, ``"lbr_iiwa_link_2"``).
    approach : {"behind", "left", "right"}
        Side the human stands on (``APPROACHES``).
    level : {"low", "high"}
        Try the lowest or the highest contact points first.
    **options
        ``depth`` (0.004 m), ``clearance`` (0.001 m), ``ee_distance`` (0.3 m),
        ``body_clearance`` (0.05 m), ``dt`` (1/60 s, the path's step), ``duration``
        (12 s, the motion's length), ``rng`` (a ``numpy.random.Generator`` to draw the
        contact point at random from the lower or upper half instead of the extreme).

    Raises
    ------
    SafeShieldError
        Unknown link, approach or level, a malformed path, or no placement that meets every
        condition (the message says which condition removed the candidates).
    """
    return _place(model, path, link, approach, level, _Walk(), **options)


def walking_human(
    model: RobotModel,
    path: np.ndarray,
    link: str,
    approach: str = "behind",
    *,
    speed: float = 0.2,
    distance: float = 0.3,
    ramp: float = 0.3,
    creep: float = 0.0,
    level: str = "low",
    **options: Any,
) -> LinkAttack:
    """A human who walks in slowly, rigidly, with the hand at a link's height, and stops (or
    creeps on at ``creep``) with the hand ``depth`` inside its path.

    The walk starts at rest at ``t = 0``: speed up over ``ramp`` s to ``speed`` (raised
    cosine: peak acceleration ``speed pi / (2 ramp)``), cruise, slow down over ``ramp`` s to
    ``creep``, having covered ``distance``; then go on at ``creep``. The defaults (0.2 m/s,
    1.05 m/s^2 at most) are well inside the default shield's bounds (2 m/s, 163 m/s^2).
    The link meets the hand only after the walk's arrival. ``approach``, ``level`` and
    ``**options``: as in [`still_human`][safeshield_env.testing.link_humans.still_human].
    """
    walk = _Walk(speed, distance, ramp, creep)
    return _place(model, path, link, approach, level, walk, **options)


class _Walk:
    """Distance walked along the approach by time ``t`` (a still human: none)."""

    def __init__(
        self, speed: float = 0.0, distance: float = 0.0, ramp: float = 0.3, creep: float = 0.0
    ):
        self.still = speed == 0.0 and distance == 0.0
        if not self.still:
            for name, value in (("speed", speed), ("distance", distance), ("ramp", ramp)):
                if not (math.isfinite(value) and value > 0):
                    raise SafeShieldError(f"walking_human: {name} must be > 0, got {value}")
            if not 0.0 <= creep <= speed:
                raise SafeShieldError(f"walking_human: creep must be in [0, speed], got {creep}")
            cruise = distance - speed * ramp / 2 - (speed + creep) * ramp / 2
            if cruise < 0:
                raise SafeShieldError(
                    f"walking_human: distance {distance} m is too short to reach {speed} m/s "
                    f"and stop within ramps of {ramp} s"
                )
            self.t_cruise_end = ramp + cruise / speed
        else:
            self.t_cruise_end = 0.0
        self.speed, self.distance, self.ramp, self.creep = speed, distance, ramp, creep
        #: Time (s) the walk arrives (slows to ``creep``); 0 for a still human.
        self.arrival = 0.0 if self.still else self.t_cruise_end + ramp

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.still:
            return np.zeros_like(t)
        v, c, T, t1 = self.speed, self.creep, self.ramp, self.t_cruise_end
        up = v / 2 * (t - T / math.pi * np.sin(math.pi * t / T))
        cruise = v * T / 2 + v * (t - T)
        tau = t - t1
        d1 = v * T / 2 + v * (t1 - T)
        down = d1 + c * tau + (v - c) / 2 * (tau + T / math.pi * np.sin(math.pi * tau / T))
        after = self.distance + c * (t - self.arrival)
        return np.where(
            t <= 0,
            0.0,
            np.where(t < T, up, np.where(t < t1, cruise, np.where(t < t1 + T, down, after))),
        )


class _LinkPath:
    """The robot along a joint path: link capsules, every link's hull vertices, the EE."""

    def __init__(self, model: RobotModel, path: np.ndarray, link: str):
        names = [c.name for c in model.capsules]
        if link not in names:
            raise SafeShieldError(f"unknown link {link!r} of {model.name}; known: {names}")
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != model.dof or len(path) < 2:
            raise SafeShieldError(
                f"path must be joints of shape (K + 1, {model.dof}) with K >= 1, got {path.shape}"
            )
        if not np.all(np.isfinite(path)):
            raise SafeShieldError("path has NaN/inf joints")
        self.index = names.index(link)
        caps = [model.capsules_at(q) for q in path]
        self.a = np.array([c.a for c in caps])  # (K, m, 3)
        self.b = np.array([c.b for c in caps])
        self.r = caps[0].radius.copy()  # (m,)
        frames = np.array([model.kinematics.frames(q) for q in path])  # (K, n + 1, 3, 4)
        verts, touch, owner = [], [], []
        #: Per link: hull triangles (F, 3, 3) and planes (F, 4) in its frame, the frame, and
        #: the largest ball radius of its points.
        self.hulls: list[tuple[np.ndarray, np.ndarray, int, float]] = []
        for j, cap in enumerate(model.capsules):
            hull = ConvexHull(cap.points)
            local = cap.points[hull.vertices]
            f = frames[:, cap.frame]
            verts.append(np.einsum("kij,nj->kni", f[:, :, :3], local) + f[:, None, :, 3])
            # hand-tip reach (m) that touches each vertex: the hand's radius, PyBullet's margin
            touch.append(_HAND.radius + PYBULLET_MARGIN + cap.point_radii[hull.vertices])
            owner.append(np.full(len(local), j))
            tri = cap.points[hull.simplices]
            self.hulls.append((tri, hull.equations, cap.frame, float(cap.point_radii.max())))
        self.frames = frames
        self.owner = np.concatenate(owner)
        self.all_vertices = np.concatenate(verts, axis=1)  # (K, N, 3)
        self.all_touch = np.concatenate(touch)
        mine = self.owner == self.index
        self.vertices, self.touch = self.all_vertices[:, mine], self.all_touch[mine]
        self.ee = np.array([model.kinematics.ee_pose(q)[0] for q in path])
        self.moving = np.r_[False, np.any(path[1:] != path[:-1], axis=1)]

    def penetration(self, ha: np.ndarray, hb: np.ndarray) -> np.ndarray:
        """Per step (K,), the hand capsule ``[ha, hb]`` (K, 3)'s deepest reach into a vertex
        of the attacked link."""
        d = point_segment_distance(self.vertices, ha[:, None, :], hb[:, None, :])
        return np.max(self.touch[None, :] - d, axis=1)

    def other_penetration(self, ha: np.ndarray, hb: np.ndarray, steps: np.ndarray) -> float:
        """The hand's deepest reach into a vertex of any other link on ``steps``."""
        other = self.owner != self.index
        v = self.all_vertices[steps][:, other]
        d = point_segment_distance(v, ha[:, None, :], hb[:, None, :])
        return float(np.max(self.all_touch[other][None, :] - d))

    def hull_gap(self, ha: np.ndarray, hb: np.ndarray, step: int) -> float:
        """Gap (m, a lower bound within 1 mm) between the hand capsule ``[ha, hb]`` and every
        link's collision shape (the convex hull of its vertices, PyBullet's margin added) at
        ``step``. The distance to a convex set is 1-Lipschitz along the hand's axis, so
        sampling it every 2 mm and subtracting 1 mm bounds it from below."""
        n = max(2, math.ceil(float(np.linalg.norm(hb - ha)) / 0.002) + 1)
        axis = ha + np.linspace(0.0, 1.0, n)[:, None] * (hb - ha)
        best = np.inf
        gaps = self.gaps(ha, hb, np.array(_HAND.radius), step)
        for j, (tri, planes, f, r_max) in enumerate(self.hulls):
            if gaps[j] > best:  # the capsule encloses the shape: this link is further away
                continue
            fr = self.frames[step, f]
            local = (axis - fr[:, 3]) @ fr[:, :3]  # into the link's frame (rotation orthonormal)
            d = point_hull_distance(local, tri, planes).min() - 0.001
            best = min(best, float(d) - r_max - PYBULLET_MARGIN - _HAND.radius)
        return best

    def gaps(self, a: np.ndarray, b: np.ndarray, radius: np.ndarray, steps: Any) -> np.ndarray:
        """Gaps (..., m) between capsules ``[a, b]`` (..., 3) and every link capsule at
        ``steps`` (an index into the path that broadcasts with ``a``'s batch)."""
        la, lb = self.a[steps], self.b[steps]
        d = segment_distance(a[..., None, :], b[..., None, :], la, lb)
        return d - np.asarray(radius)[..., None] - self.r


def _place(
    model: RobotModel,
    path: np.ndarray,
    link: str,
    approach: str,
    level: str,
    walk: _Walk,
    *,
    depth: float = 0.004,
    clearance: float = 0.001,
    ee_distance: float = 0.3,
    body_clearance: float = 0.05,
    dt: float = 1.0 / 60.0,
    duration: float = 12.0,
    rng: np.random.Generator | None = None,
) -> LinkAttack:
    if approach not in APPROACHES:
        raise SafeShieldError(f"approach must be one of {list(APPROACHES)}, got {approach!r}")
    if level not in LEVELS:
        raise SafeShieldError(f"level must be one of {list(LEVELS)}, got {level!r}")
    if not depth > 0:
        raise SafeShieldError(f"depth must be > 0, got {depth}")
    lp = _LinkPath(model, path, link)
    steps = len(path)
    times = np.arange(steps) * dt
    walked = walk(times)  # (K,)
    n_h = np.array(APPROACHES[approach])
    # candidate contacts: the link's vertices on steps after the walk's arrival
    first = max(1, math.ceil(walk.arrival / dt))
    ks, iv = np.meshgrid(np.arange(first, steps), np.arange(lp.touch.size), indexing="ij")
    ks, iv = ks.ravel(), iv.ravel()
    keep = lp.moving[ks]
    ks, iv = ks[keep], iv[keep]
    if ks.size == 0:
        raise SafeShieldError(
            f"the path has no moving step after the walk's arrival ({walk.arrival} s)"
        )
    p = lp.vertices[ks, iv]
    u = _arm_direction(p[:, 2], n_h)
    tips = p - (lp.touch[iv] - depth)[:, None] * u
    # neighbouring steps and vertices give nearly the same hand: one candidate per 5 mm cell
    _, first_of = np.unique(np.round(tips / 0.005).astype(np.int64), axis=0, return_index=True)
    keep = np.sort(first_of)
    ks, iv, u, tips = ks[keep], iv[keep], u[keep], tips[keep]
    far = np.linalg.norm(tips - lp.ee[ks], axis=1) > ee_distance
    report: dict[str, int] = {"candidates": int(ks.size), "near the EE": int((~far).sum())}
    idx = np.flatnonzero(far)
    z = tips[idx, 2]
    if rng is None:
        idx = idx[np.argsort(z if level == "low" else -z, kind="stable")]
    elif idx.size:
        half = z <= np.median(z) if level == "low" else z >= np.median(z)
        idx = rng.permutation(idx[half])
    tried = 0
    for chunk in np.array_split(idx, max(1, math.ceil(idx.size / 128))):
        if tried >= MAX_CANDIDATES or chunk.size == 0:
            break
        # a quick test first, in a batch: the hand at t = 0 (walked back to the start) off
        # every link's vertices (the exact check against the links' shapes is in _try)
        start = tips[chunk] + n_h * (walked[0] - walked[ks[chunk]])[:, None]
        back = start - (FOREARM + _HAND.extend) * u[chunk]
        d0 = point_segment_distance(lp.all_vertices[0][None], back[:, None], start[:, None])
        clear = np.min(d0 - lp.all_touch[None], axis=1) >= clearance
        report["touching at t = 0"] = report.get("touching at t = 0", 0) + int((~clear).sum())
        for c in chunk[clear][: MAX_CANDIDATES - tried]:
            tried += 1
            attack, why = _try(lp, walk, walked, times, ks[c], tips[c], u[c], n_h, depth,
                               clearance, ee_distance, body_clearance, duration, link, approach,
                               level)  # fmt: skip
            if attack is not None:
                return attack
            report[why] = report.get(why, 0) + 1
    raise SafeShieldError(_no_placement(link, approach, level, report))


def _no_placement(link: str, approach: str, level: str, report: dict[str, int]) -> str:
    detail = ", ".join(f"{k}: {v}" for k, v in report.items())
    return (
        f"no placement of a hand against {link} from {approach} ({level}) meets the conditions "
        f"({detail}); try a smaller depth or clearance, another approach, letter or link"
    )


def _arm_direction(tip_z: np.ndarray, n_h: np.ndarray) -> np.ndarray:
    """Unit arm directions (N, 3): along ``n_h``, tilted down so that the shoulder, ``REACH``
    behind the tip, is at the tip's height clamped to ``SHOULDER_HEIGHT``."""
    lo, hi = SHOULDER_HEIGHT
    sin_e = np.clip((tip_z - np.clip(tip_z, lo, hi)) / REACH, -0.95, 0.95)
    return np.cos(np.arcsin(sin_e))[:, None] * n_h + sin_e[:, None] * _Z


def _try(
    lp: _LinkPath, walk: _Walk, walked: np.ndarray, times: np.ndarray, k: int, tip: np.ndarray,
    u: np.ndarray, n_h: np.ndarray, depth: float, clearance: float, ee_distance: float,
    body_clearance: float, duration: float, link: str, approach: str, level: str,
) -> tuple[LinkAttack | None, str]:  # fmt: skip
    """The attack with the hand's tip at ``tip`` on step ``k``, retreated along ``u`` until it
    reaches exactly ``depth`` into the link's path; or None and the condition that failed."""
    back = FOREARM + _HAND.extend
    shift = (walked - walked[k])[:, None] * n_h  # (K, 3) the walk, relative to step k

    def reach(s: float) -> np.ndarray:
        t = tip + s * u + shift
        return lp.penetration(t - back * u, t)

    pen = reach(0.0)
    s_in = 0.0
    if pen.max() > depth + 1e-5:  # other vertices reach deeper: retreat until exactly depth
        s_out = -(depth + 2.0 * float(lp.touch.max()) + 0.5)
        if reach(s_out).max() >= depth:
            return None, "too deep"
        for _ in range(22):  # to < 1 um
            mid = 0.5 * (s_in + s_out)
            s_in, s_out = (mid, s_out) if reach(mid).max() >= depth else (s_in, mid)
        pen = reach(s_in)
    tips = tip + s_in * u + shift  # (K, 3)
    elbows = tips - back * u
    hits = np.flatnonzero(pen > 0)
    first = int(hits[0])
    if first < math.ceil(walk.arrival / (times[1] - times[0])) or not lp.moving[first]:
        return None, "contact while walking in or at rest"
    if lp.other_penetration(elbows[: first + 1], tips[: first + 1], np.arange(first + 1)) > 0:
        return None, "another link first"
    ee = float(np.linalg.norm(tips[hits] - lp.ee[hits], axis=1).min())
    if ee <= ee_distance:
        return None, "near the EE"
    poses = _poses(tips, u, n_h)  # (K, 9, 3)
    body = min(
        float(lp.gaps(poses[:, KEYPOINTS.index(p.a)], _end(poses, p), np.full(len(poses), p.radius),
                      np.arange(len(poses))).min())
        for p in _BODY
    )  # fmt: skip
    if body < body_clearance:
        return None, "body near the robot"
    gap0 = lp.hull_gap(elbows[0], tips[0], 0)  # last: the most expensive check
    if gap0 < clearance:
        return None, "touching a link's shape at t = 0"
    motion = _motion(poses[0], times, walked, n_h, walk, duration, link, approach, level)
    attack = LinkAttack(
        motion=motion, link=link, approach=approach, level=level, contact_step=first,
        depth=float(pen.max()), clearance=gap0, ee_distance=ee,
        body_clearance=body, tip=tips[first].copy(),
    )  # fmt: skip
    return attack, "ok"


def _end(poses: np.ndarray, part: Any) -> np.ndarray:
    """Capsule end ``b`` of ``part`` (its extension beyond keypoint ``b`` included)."""
    a, b = poses[:, KEYPOINTS.index(part.a)], poses[:, KEYPOINTS.index(part.b)]
    if part.extend == 0.0:
        return b
    d = b - a
    return b + part.extend * d / np.linalg.norm(d, axis=-1, keepdims=True)


def _poses(tips: np.ndarray, u: np.ndarray, n_h: np.ndarray) -> np.ndarray:
    """Body keypoints (K, 9, 3) with the straight tracked arm ending at ``tips`` (K, 3)."""
    pose = standing_pose(tips[0] - REACH * u, n_h, hanging=False)
    pose[_IE] = tips[0] - (FOREARM + _HAND.extend) * u
    pose[_IW] = tips[0] - _HAND.extend * u
    return pose[None] + (tips - tips[0])[:, None, :]


def _motion(
    pose0: np.ndarray, times: np.ndarray, walked: np.ndarray, n_h: np.ndarray, walk: _Walk,
    duration: float, link: str, approach: str, level: str,
) -> HumanMotion:  # fmt: skip
    """The motion: ``pose0`` at ``t = 0``, translated along ``n_h`` by the walk."""
    kind = "still" if walk.still else f"walking({walk.speed} m/s)"
    if walk.still:
        t = np.array([0.0, duration])
    else:
        t = np.arange(0.0, duration + 0.5 / SAMPLE_RATE, 1.0 / SAMPLE_RATE)
    off = (walk(t) - walked[0])[:, None] * n_h  # (T, 3)
    keypoints = {n: pose0[i][None, :] + off for i, n in enumerate(KEYPOINTS)}
    return HumanMotion(t=t, keypoints=keypoints, source=f"{kind}:{link}:{approach}:{level}")
