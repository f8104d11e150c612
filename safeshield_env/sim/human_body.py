"""The human played back kinematically in PyBullet as collision capsules, and the ground-truth
contact monitor (robot links against those capsules).

Every part is posed from the keypoints of the same instant: at every physics substep the part
is the capsule whose ends ARE its two current keypoints (the forearm's far end the hand's tip,
``safeshield_env.human.body.PartSpec.extend`` beyond the wrist along the forearm), of the
part's radius. The shield models the same segment (between the same keypoints' reachable sets)
inflated by at least that radius plus extension, so the simulated body lies inside the shield's
model by construction, whatever the motion source does to bone lengths.

PyBullet's collision shapes cannot change length, so each part owns a *ladder* of fixed
capsules, all created with the body (so that a physics snapshot taken after construction
restores every reset bit-identically): rung ``k`` is one body holding two capsules of length
``l_k = MIN_PIECE * 2**k``, the second sliding along the first's axis on a prismatic joint (so
one closest-point query covers the part). A part of length ``L`` with ``l_k <= L < 2 l_k`` is
covered exactly by rung ``k``'s two pieces, one anchored at each end: each lies inside the
segment (``l_k <= L``) and together they cover it (``2 l_k > L``). Below the smallest rung
two spheres at the ends stand in (the segment between them, shorter than ``MIN_PIECE``, is
covered up to ``MIN_PIECE**2 / (8 r)``, under 0.3 mm). Parts longer than twice the largest rung
(5.12 m) keep the two longest pieces at their ends, still inside the segment. The pieces not in
use are parked far below the floor and left out of every contact query.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.human.body import PARTS, PartSpec, simulated_parts
from safeshield_env.human.motion import HumanMotion
from safeshield_env.jit import jit
from safeshield_env.sim.simulation import ContactPoint, Simulation

__all__ = [
    "MIN_PIECE",
    "NEAR_MARGIN",
    "PARTS",
    "RUNGS",
    "BodyPoses",
    "HumanBody",
    "PartSpec",
    "quats_z_to",
]

#: Length (m) of the shortest capsule piece (rung 0); rung ``k`` is ``MIN_PIECE * 2**k``.
MIN_PIECE = 0.01
#: Number of rungs: 0.01 m to 2.56 m.
RUNGS = 9
#: Where unused pieces wait (the position every body is created at).
PARK = [0.0, 0.0, -5.0]
IDENTITY = [0.0, 0.0, 0.0, 1.0]


def quats_z_to(d: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w), shape (..., 4), rotating +z onto the unit vectors ``d``."""
    # q = (z x d, 1 + z.d), normalised; for d = -z any axis in the xy plane works.
    q = np.stack([-d[..., 1], d[..., 0], np.zeros(d.shape[:-1]), 1.0 + d[..., 2]], axis=-1)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    flip = n[..., 0] < 1e-9
    q[flip] = (1.0, 0.0, 0.0, 0.0)
    n[flip] = 1.0
    return q / n


def _rotate_z(q: np.ndarray) -> np.ndarray:
    """The unit vector +z rotated by quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


def rung_of(length: np.ndarray) -> np.ndarray:
    """The ladder rung (int array) covering parts of ``length`` m: the ``k`` with
    ``MIN_PIECE 2**k <= length < MIN_PIECE 2**(k+1)``, clipped to the ladder; -1 (two spheres)
    below ``MIN_PIECE``."""
    # frexp: x = m 2**e with m in [0.5, 1), so floor(log2 x) = e - 1 exactly (no log rounding)
    _, e = np.frexp(np.asarray(length, dtype=float) / MIN_PIECE)
    return np.clip(e - 1, -1, RUNGS - 1)


@jit
def _pose_pieces(pos, ia, ib, ext, single, piece_len):
    """``HumanBody.poses``'s geometry from the keypoints ``pos`` (N, K, 3): each part's
    segment (its far end extended along it), rung, pieces' start centre, slide and orientation.
    Compiled (the same operations as ``rung_of`` and ``quats_z_to``, in the same order):
    numpy's per-call overhead on these (4, 10)-sized arrays was ~0.1 ms per control step."""
    n_t, n_p = pos.shape[0], ia.shape[0]
    segments = np.empty((n_t, n_p, 2, 3))
    rungs = np.empty((n_t, n_p), dtype=np.int64)
    starts = np.empty((n_t, n_p, 3))
    slides = np.empty((n_t, n_p))
    quats = np.empty((n_t, n_p, 4))
    for t in range(n_t):
        for p in range(n_p):
            a, b = pos[t, ia[p]], pos[t, ib[p]]
            d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
            n = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if n > 1e-9:
                u0, u1, u2 = d0 / n, d1 / n, d2 / n
            else:
                u0, u1, u2 = 0.0, 0.0, 1.0
            e = ext[p]
            segments[t, p, 0] = a
            segments[t, p, 1, 0] = b[0] + u0 * e
            segments[t, p, 1, 1] = b[1] + u1 * e
            segments[t, p, 1, 2] = b[2] + u2 * e
            length = n + e
            if single[p]:
                k = -1
            else:
                k = min(max(math.frexp(length / MIN_PIECE)[1] - 1, -1), RUNGS - 1)
            rungs[t, p] = k
            piece = piece_len[k] if k >= 0 else 0.0
            half = 0.5 * piece
            starts[t, p, 0] = a[0] + u0 * half
            starts[t, p, 1] = a[1] + u1 * half
            starts[t, p, 2] = a[2] + u2 * half
            slides[t, p] = max(length - piece, 0.0)
            q0, q1, q3 = -u1, u0, 1.0 + u2
            nq = np.sqrt(q0 * q0 + q1 * q1 + q3 * q3)  # its z component is 0
            if nq < 1e-9:
                q0, q1, q3, nq = 1.0, 0.0, 0.0, 1.0
            quats[t, p, 0] = q0 / nq
            quats[t, p, 1] = q1 / nq
            quats[t, p, 2] = 0.0
            quats[t, p, 3] = q3 / nq
    return segments, rungs, starts, slides, quats


#: Slack (m) of ``HumanBody.near`` beyond the spheres and the part's radius, against
#: rounding: a part this much farther from every link's sphere is never queried.
NEAR_MARGIN = 0.01


@jit
def _near_parts(frames, centres, radii, base, segments, reach):
    """``HumanBody.near``: per part, whether any link's bounding sphere (``centres`` in the
    link frames ``frames`` (L, 7), ``radii``; the base's ``base`` in the world) comes within
    ``reach`` of the part's segment (``segments`` (P, 2, 3))."""
    n_l, n_p = frames.shape[0], segments.shape[0]
    world = np.empty((n_l + 1, 4))
    world[n_l, :] = base
    for j in range(n_l):
        x, y, z, w = frames[j, 3], frames[j, 4], frames[j, 5], frames[j, 6]
        v0, v1, v2 = centres[j, 0], centres[j, 1], centres[j, 2]
        # v + 2 w (q x v) + 2 q x (q x v): the centre rotated into the world
        t0, t1, t2 = 2.0 * (y * v2 - z * v1), 2.0 * (z * v0 - x * v2), 2.0 * (x * v1 - y * v0)
        world[j, 0] = frames[j, 0] + v0 + w * t0 + (y * t2 - z * t1)
        world[j, 1] = frames[j, 1] + v1 + w * t1 + (z * t0 - x * t2)
        world[j, 2] = frames[j, 2] + v2 + w * t2 + (x * t1 - y * t0)
        world[j, 3] = radii[j]
    out = np.zeros(n_p, dtype=np.bool_)
    for p in range(n_p):
        a, b = segments[p, 0], segments[p, 1]
        d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        dd = d0 * d0 + d1 * d1 + d2 * d2
        for j in range(n_l + 1):
            c0, c1, c2 = world[j, 0] - a[0], world[j, 1] - a[1], world[j, 2] - a[2]
            t = (c0 * d0 + c1 * d1 + c2 * d2) / dd if dd > 1e-18 else 0.0
            t = min(max(t, 0.0), 1.0)
            e0, e1, e2 = c0 - t * d0, c1 - t * d1, c2 - t * d2
            r = world[j, 3] + reach[p]
            if e0 * e0 + e1 * e1 + e2 * e2 <= r * r:
                out[p] = True
                break
    return out


@jit
def _near_swept(frames, centres, radii, base, segments, grow, q, q_prev, levers, scale):
    """``HumanBody.near_within``: ``_near_parts`` with part ``p``'s reach ``grow[p]`` plus
    the robot's sweep ``scale sum_k |q_k - q_prev_k| levers_k``; returns the mask and that
    sweep."""
    sweep = 0.0
    for k in range(q.shape[0]):
        sweep += abs(q[k] - q_prev[k]) * levers[k]
    sweep *= scale
    reach = np.empty(grow.shape[0])
    for p in range(grow.shape[0]):
        reach[p] = grow[p] + sweep
    return _near_parts(frames, centres, radii, base, segments, reach), sweep


#: Acceleration bound (m/s^2) assumed for a keypoint whose motion source states none
#: (``motion_deviation_bounds``): about 100 g, several times a boxer's punch.
HUMAN_ACCEL_BOUND = 1000.0


@jit
def _part_sweeps(kp0, kp, ia, ib, ext, acc, jump, tau, reach):
    """``HumanBody.sweep_bounds``: per interval between consecutive rows of the keypoints
    ``kp0`` (K, 3) then ``kp`` (N, K, 3), ``tau`` s long, and per part, ``lin`` and ``dev``
    (N, P) such that every point of the part's capsule at ``s`` s into the interval lies within
    ``lin s / tau + dev`` of where it is at the interval's start (and within
    ``lin (tau - s) / tau + dev`` of where it is at its end).

    A keypoint of acceleration ``<= acc`` with velocity jumps ``<= jump`` (``(N, K)``: per
    interval) stays within
    ``acc tau^2 / 8 + jump tau / 4`` of the chord between its two samples (the linear
    interpolation error, Green's function of ``x''``), so within ``chord s / tau`` of that plus
    that of either sample. The segment's inner points follow its ends. The extended end
    ``b + e u`` (``u = (b - a) / |b - a|``) moves by at most ``|db| + e |du|``, and
    ``|du| <= |dw| / (|w| - delta)`` (Dunkl-Williams, ``w = b - a``, ``|dw| <= 2 delta``) while
    the keypoints' bound ``delta`` is below the shorter end ``|w|``: a factor
    ``1 + 2 e / (|w| - delta)`` on the keypoints' bound; else ``|du| <= 2`` (``+ 2 e``).
    Also ``reach + lin + dev`` (``HumanBody.near_within``'s ``grow``) and ``reach`` plus
    the sum of ``lin + dev`` over the intervals (``(P,)``: how far from its place at any
    sample a part can get over them all)."""
    n_i, n_p = kp.shape[0], ia.shape[0]
    lin = np.empty((n_i, n_p))
    dev = np.empty((n_i, n_p))
    grow = np.empty((n_i, n_p))
    whole = reach.copy()
    for t in range(n_i):
        for p in range(n_p):
            a, b = ia[p], ib[p]
            ca = cb = wa = wb = 0.0
            s0 = kp0 if t == 0 else kp[t - 1]
            s1 = kp[t]
            for c in range(3):
                x = s1[a, c] - s0[a, c]
                y = s1[b, c] - s0[b, c]
                u = s0[b, c] - s0[a, c]
                v = s1[b, c] - s1[a, c]
                ca += x * x
                cb += y * y
                wa += u * u
                wb += v * v
            chord = np.sqrt(max(ca, cb))
            off = max(
                acc[a] * tau * tau / 8.0 + jump[t, a] * tau / 4.0,
                acc[b] * tau * tau / 8.0 + jump[t, b] * tau / 4.0,
            )
            e = ext[p]
            f, plus = 1.0, 0.0
            if e != 0.0:
                slack = np.sqrt(min(wa, wb)) - (chord + off)
                if slack > 1e-3:
                    f = 1.0 + 2.0 * e / slack
                else:
                    plus = 2.0 * e
            # (a little slack against rounding: the bounds meet PyBullet's distances)
            lin[t, p] = f * chord * (1.0 + 1e-9) + 1e-9
            dev[t, p] = (f * off + plus) * (1.0 + 1e-9) + 1e-9
            grow[t, p] = reach[p] + lin[t, p] + dev[t, p]
            whole[p] += lin[t, p] + dev[t, p]
    return lin, dev, grow, whole


def _spline_bounds(motion: HumanMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact acceleration bound per keypoint of a recording's playback, its velocity jumps
    and where they are: the cubic spline's acceleration is linear on every piece, so its
    largest norm is at a knot; a clamped (non-looping) clip holds its end frames, a velocity
    jump of the spline's end speed at its first and last time (a looping one closes on a
    periodic C2 spline: none)."""
    motion._spline()
    c = motion._coefficients  # (4, m, K * 3), highest power first
    dx = np.diff(motion._knots)[:, None]
    k = len(motion.names)
    a0 = 2.0 * c[1]
    a1 = 6.0 * c[0] * dx + a0
    acc = np.maximum(
        np.linalg.norm(a0.reshape(len(dx), k, 3), axis=-1).max(axis=0),
        np.linalg.norm(a1.reshape(len(dx), k, 3), axis=-1).max(axis=0),
    )
    jump = np.zeros(k)
    kinks = np.full((k, 2), np.nan)
    if not motion.loop:
        kinks[:] = motion._span
        v0 = c[2, 0]
        d = dx[-1, 0]
        v1 = 3.0 * c[0, -1] * d * d + 2.0 * c[1, -1] * d + c[2, -1]
        jump = np.maximum(
            np.linalg.norm(v0.reshape(k, 3), axis=-1), np.linalg.norm(v1.reshape(k, 3), axis=-1)
        )
    return acc, jump, kinks


def motion_deviation_bounds(motion: MotionSource) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per keypoint (``motion.names`` order): a bound on its acceleration norm (m/s^2), on
    its velocity jumps (m/s) and the two env times ``(K, 2)`` where they can be (NaN: none),
    whatever the time: what ``HumanBody.sweep_bounds`` needs.

    - a recording (``HumanMotion``): exact, from its spline (``_spline_bounds``);
    - a ``Scene``: its people's, concatenated;
    - ``ReachingMotion``: its recording's for the keypoints it plays as recorded, and
      ``HUMAN_ACCEL_BOUND`` for the reaching arm's elbow and wrist (inverse kinematics of a
      blended target, no closed form; its reaches keep 100 m/s^2 on a 1/240 s grid);
    - a source with an ``a_max`` array (per keypoint, e.g. the adversary
      ``safeshield_env.testing.adversary.ChasingHuman``, piecewise constant accelerations
      within it): that;
    - anything else: ``HUMAN_ACCEL_BOUND`` for every keypoint (stated, not proven).
    """
    from safeshield_env.human.reaching import ReachingMotion
    from safeshield_env.human.scene import Scene

    k = len(motion.names)
    if isinstance(motion, HumanMotion):
        return _spline_bounds(motion)
    if isinstance(motion, Scene):
        parts = [motion_deviation_bounds(p) for p in motion.people]
        return tuple(np.concatenate([b[i] for b in parts]) for i in range(3))  # type: ignore
    if isinstance(motion, ReachingMotion) and motion.body.names == motion.names:
        acc, jump, kinks = _spline_bounds(motion.body)
        acc = acc.copy()
        for name in ("elbow", "wrist"):
            i = motion.names.index(name)
            acc[i] = max(acc[i], HUMAN_ACCEL_BOUND)
        return acc, jump, kinks
    none = np.zeros(k), np.full((k, 2), np.nan)
    a_max = getattr(motion, "a_max", None)
    if a_max is not None and np.shape(a_max) == (k,):
        return (np.asarray(a_max, dtype=float).copy(), *none)
    return (np.full(k, HUMAN_ACCEL_BOUND), *none)


@dataclass(frozen=True)
class BodyPoses:
    """Where every part's pieces go at ``N`` instants (``HumanBody.poses``).

    Attributes
    ----------
    segments : ndarray, shape (N, P, 2, 3)
        Each part's segment: its first keypoint and its far end (the second keypoint plus the
        extension).
    rungs : ndarray of int, shape (N, P)
        The ladder rung in use (-1: the two end spheres).
    starts : ndarray, shape (N, P, 3)
        Centre of the piece anchored at the segment's first end.
    slides : ndarray, shape (N, P)
        Distance (m) from it to the centre of the piece anchored at the far end.
    quats : ndarray, shape (N, P, 4)
        Orientation of both pieces (+z along the segment).
    keypoints : ndarray, shape (N, K, 3), or None
        The motion's keypoints they were posed from (``HumanBody.sweep_bounds`` reads them).
    """

    segments: np.ndarray
    rungs: np.ndarray
    starts: np.ndarray
    slides: np.ndarray
    quats: np.ndarray
    keypoints: np.ndarray | None = None

    def __post_init__(self) -> None:
        # plain lists once for all rows: the per-substep loop passes them to PyBullet as they are
        rows = (
            self.rungs.tolist(),
            self.starts.tolist(),
            self.quats.tolist(),
            self.slides.tolist(),
        )
        object.__setattr__(self, "_rows", rows)


class HumanBody:
    """Kinematic capsules following a world-frame motion, posed from its current keypoints.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    motion : MotionSource
        Placed motion (world frame, canonical keypoint names; several people's names
        prefixed per person, [`Scene`][safeshield_env.human.scene.Scene]).
    robot_body : int
        Robot body id: dynamic collisions with it are disabled (the human is not pushed and does
        not push); contacts are *measured* with closest-point queries instead.

    Attributes
    ----------
    parts : tuple of PartSpec
        The simulated parts (those whose keypoints the motion has).
    segments : ndarray, shape (P, 2, 3)
        The parts' segments at the last ``set_pose``.
    """

    def __init__(self, sim: Simulation, motion: MotionSource, robot_body: int):
        self.sim = sim
        self.motion = motion
        names = motion.names
        self.parts: tuple[PartSpec, ...] = simulated_parts(names)
        self._ia = np.array([names.index(s.a) for s in self.parts], dtype=int)
        self._ib = np.array([names.index(s.b) for s in self.parts], dtype=int)
        self._ext = np.array([s.extend for s in self.parts])
        self._piece = MIN_PIECE * np.exp2(np.arange(RUNGS))  # (R,)
        #: Per part, per rung + 1 (index 0: the end spheres), the body holding both pieces
        #: (``Simulation.add_shape_pair``); a one-keypoint part (the head) has one sphere.
        self._ladder: list[list[int]] = []
        for spec in self.parts:
            if spec.a == spec.b and spec.extend == 0.0:
                self._ladder.append([sim.add_shape("sphere", spec.radius)])
                continue
            rungs = [sim.add_shape_pair("sphere", spec.radius)]
            rungs += [sim.add_shape_pair("capsule", spec.radius, p) for p in self._piece]
            self._ladder.append(rungs)
        self._single = [len(r) == 1 for r in self._ladder]
        self._single_mask = np.array(self._single)
        every = [body for rungs in self._ladder for body in rungs]
        self._every = every
        for i, body in enumerate(every):
            sim.disable_collisions(robot_body, body)
            # Nor between the pieces themselves: the parked ones all wait at one place and the
            # active ones meet at the joints; under physics (control: dynamic) every such pair
            # was a contact to solve at every step (10x slower).
            for other in every[i + 1 :]:
                sim.disable_collisions(body, other)
        self.robot_body = robot_body
        # Where the robot's links can be: spheres around PyBullet's own boxes of their collision
        # shapes (margins included), so that ``near`` never rules out a contact that a
        # closest-point query would find (tests/sim/test_human_body.py attacks it).
        self._link_centres, self._link_radii, self._base_sphere = sim.link_bounding_spheres(
            robot_body
        )
        self._reach = np.array([s.radius for s in self.parts]) + NEAR_MARGIN
        # Rung in use per part (-1: spheres). Every piece starts parked (as in a snapshot taken
        # after construction), so parking the previous rung on a change is always consistent.
        self._active = [-1] * len(self.parts)
        self._bodies = [rungs[0] for rungs in self._ladder]
        self.segments = np.zeros((len(self.parts), 2, 3))
        self._no_jumps: dict[int, np.ndarray] = {}

    def poses(self, times: np.ndarray) -> BodyPoses:
        """The parts' segments and pieces at the env ``times`` (one spline evaluation)."""
        return self.poses_between(times)

    def poses_between(self, times: np.ndarray) -> BodyPoses:
        """``poses`` at instants other than the physics substeps' (the contact monitor's
        checks between them)."""
        pos = self.motion.positions_many(np.asarray(times, dtype=float))  # (N, K, 3)
        return BodyPoses(
            *_pose_pieces(pos, self._ia, self._ib, self._ext, self._single_mask, self._piece),
            keypoints=pos,
        )

    def set_pose(self, poses: BodyPoses, i: int = 0, defer: bool = False) -> None:
        """Move the pieces to row ``i`` of ``poses``, parking the rungs that go out of use;
        ``defer``: only when something next looks at them (``Simulation.defer``;
        ``segments`` is the new pose at once)."""
        if defer:
            self.segments = poses.segments[i]
            self.sim.defer(self, self._every, lambda: self._place(poses, i))
            return
        self.sim.cancel(self)
        self._place(poses, i)

    def _place(self, poses: BodyPoses, i: int) -> None:
        rungs, starts, quats, slides = (rows[i] for rows in poses._rows)  # type: ignore[attr-defined]
        sim, active, ladder, single = self.sim, self._active, self._ladder, self._single
        bodies = self._bodies
        for p, k in enumerate(rungs):
            if single[p]:
                sim.place(ladder[p][0], starts[p], quats[p])
                continue
            if k != active[p]:
                sim.place(ladder[p][active[p] + 1], PARK, IDENTITY)
                active[p] = k
                bodies[p] = ladder[p][k + 1]
            sim.place_pair(bodies[p], starts[p], quats[p], slides[p])
        self.segments = poses.segments[i]

    def update(self, time: float) -> np.ndarray:
        """Move the pieces to the motion at env ``time``; returns the segments ``(P, 2, 3)``."""
        self.set_pose(self.poses(np.array([time])))
        return self.segments

    def active_bodies(self) -> list[tuple[PartSpec, int]]:
        """The bodies in use now, one per part (holding its two pieces), as ``(part, PyBullet
        body id)`` pairs."""
        self.sim.flush(self)
        return [
            (spec, ladder[0] if single else ladder[k + 1])
            for spec, ladder, single, k in zip(self.parts, self._ladder, self._single, self._active)
        ]

    def piece_segments(self) -> list[tuple[PartSpec, np.ndarray, float]]:
        """Where PyBullet has every piece in use now: ``(part, (2, 3) axis end points, radius)``
        per piece (a sphere's two ends coincide), read back from the simulation."""
        out = []
        for p, (spec, body) in enumerate(self.active_bodies()):
            k = -1 if self._single[p] else self._active[p]
            half = 0.0 if k < 0 else 0.5 * self._piece[k]
            frames = [self.sim.base_pose(body)]
            if not self._single[p]:
                frames.append(self.sim.link_state(body, 0)[:2])
            for pos, quat in frames:
                axis = _rotate_z(np.asarray(quat))
                out.append((spec, np.stack([pos - half * axis, pos + half * axis]), spec.radius))
        return out

    def closest_points(self, max_distance: float) -> list[tuple[PartSpec, ContactPoint]]:
        """Robot-human closest-point pairs within ``max_distance`` (m), with the human part."""
        return [
            (spec, pt)
            for spec, body in self.active_bodies()
            for pt in self.sim.closest_points(self.robot_body, body, max_distance)
        ]

    def near(self, link_frames: np.ndarray, poses: BodyPoses, i: int = 0) -> np.ndarray:
        """The parts (bool ``(P,)``) that some robot link could touch with the links at
        ``link_frames`` (``(L, 7)`` URDF frames, ``Simulation.link_frames``) and the body at
        row ``i`` of ``poses``: those within ``NEAR_MARGIN`` plus their radius of a link's
        bounding sphere (``Simulation.link_bounding_spheres``). No other part can be in
        contact, so the monitor poses and queries the body only where some part is near (the
        closest-point queries and the placements cost ~60 us a physics step)."""
        return _near_parts(
            link_frames,
            self._link_centres,
            self._link_radii,
            self._base_sphere,
            poses.segments[i],
            self._reach,
        )

    def near_within(
        self,
        link_frames: np.ndarray,
        poses: BodyPoses,
        i: int,
        grow: np.ndarray,
        q: np.ndarray,
        q_prev: np.ndarray,
        levers: np.ndarray,
        scale: float = 1.0,
    ) -> tuple[np.ndarray, float]:
        """``near`` with part ``p``'s reach ``grow[p]`` (m, its own radius and slack
        included: ``reach`` plus the part's motion) plus the robot's sweep
        ``scale sum_k |q_k - q_prev_k| levers_k`` (m): the parts some link could touch
        anywhere between two samples (the contact monitor's test), and that sweep."""
        return _near_swept(
            link_frames,
            self._link_centres,
            self._link_radii,
            self._base_sphere,
            poses.segments[i],
            grow,
            q,
            q_prev,
            levers,
            float(scale),
        )

    @property
    def reach(self) -> np.ndarray:
        """Per part, how far beyond a link's bounding sphere ``near`` looks (m): its radius
        plus ``NEAR_MARGIN``."""
        return self._reach

    @property
    def link_spheres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robot's bounding spheres ``near`` tests: per link the centre in its URDF
        frame ``(L, 3)`` and the radius ``(L,)``, and the base's in the world ``(4,)``."""
        return self._link_centres, self._link_radii, self._base_sphere

    def deviation_bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``motion_deviation_bounds`` of the current motion (cached while it is the same)."""
        motion = self.motion
        key = getattr(motion, "_coefficients", None)
        body = getattr(motion, "body", None)
        key2 = getattr(body, "_coefficients", None)
        cached = getattr(self, "_dev_cache", None)
        stale = cached is None or cached[0] is not motion
        if stale or cached[1] is not key or cached[2] is not key2:
            bounds = motion_deviation_bounds(motion)
            # (re-read: computing the bounds may build the spline)
            key = getattr(motion, "_coefficients", None)
            key2 = getattr(body, "_coefficients", None)
            self._dev_cache = (motion, key, key2, bounds)
            cached = self._dev_cache
        return cached[3]

    def sweep_bounds(
        self, first: np.ndarray, keypoints: np.ndarray, tau: float, start: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """How far every part can move between consecutive rows of ``first`` ``(K, 3)`` then
        ``keypoints`` ``(N, K, 3)`` (the motion's, ``tau`` s apart from env time ``start``):
        ``(lin, dev)``
        ``(N, P)``, every point of part
        ``p`` at ``s`` s into interval ``n`` within ``lin[n, p] s / tau + dev[n, p]`` of its
        place at the interval's start, and within ``lin (tau - s) / tau + dev`` of its place
        at the end (``_part_sweeps``, with ``deviation_bounds``); ``grow``, ``reach``
        plus both (what ``near_within`` takes); and ``whole`` ``(P,)``, ``reach`` plus the
        sum of both over the intervals."""
        acc, jump, kinks = self.deviation_bounds()
        n = len(keypoints)
        if not np.count_nonzero(jump):
            jumps = self._no_jumps.get(n)
            if jumps is None:
                jumps = self._no_jumps[n] = np.zeros((n, len(acc)))
        else:
            # a jump counts in the intervals holding its time (a little wider: rounding)
            ta = start + tau * np.arange(n)[:, None] - 1e-9
            tb = ta + tau + 2e-9
            inside = np.zeros((n, len(acc)), dtype=bool)
            for c in range(2):
                inside |= (kinks[None, :, c] >= ta) & (kinks[None, :, c] <= tb)
            jumps = np.where(inside, jump[None, :], 0.0)
        return _part_sweeps(
            first, keypoints, self._ia, self._ib, self._ext, acc, jumps, float(tau), self._reach
        )

    def distances(self, parts: np.ndarray, caps: np.ndarray) -> np.ndarray:
        """Per part (``(P,)``): the smallest robot distance (m) for the ``parts`` (bool mask),
        capped at ``caps[p]`` (a capped value only says "at least this"); NaN for the
        others."""
        out = np.full(len(self.parts), np.nan)
        sim, robot, bodies = self.sim, self.robot_body, self._bodies
        sim.flush(self)
        for p in np.flatnonzero(parts).tolist():
            out[p] = sim.min_distance(robot, [bodies[p]], float(caps[p]))
        return out

    def in_contact(self, parts: np.ndarray | None = None) -> bool:
        """Whether any robot link touches any human part now (PyBullet closest points); only
        the ``parts`` (bool mask, ``near``) when given."""
        self.sim.flush(self)
        bodies = self._bodies
        if parts is not None:
            bodies = [b for b, near in zip(bodies, parts.tolist()) if near]
        return self.sim.touching(self.robot_body, bodies)

    def distance(self, max_distance: float = 2.0) -> float:
        """Smallest robot-human distance (m), capped at ``max_distance``."""
        self.sim.flush(self)
        return self.sim.min_distance(self.robot_body, self._bodies, max_distance)
