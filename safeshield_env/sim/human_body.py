"""The human played back kinematically in PyBullet as collision capsules, and the ground-truth
contact monitor (robot links against those capsules).

Every part is posed from the keypoints of the same instant: at every physics substep the part
is the capsule whose ends ARE its two current keypoints (the forearm's far end the hand's tip,
:attr:`~safeshield_env.human.body.PartSpec.extend` beyond the wrist along the forearm), of the
part's radius. The shield models the same segment (between the same keypoints' reachable sets)
inflated by at least that radius plus extension, so the simulated body lies inside the shield's
model by construction, whatever the motion source does to bone lengths.

PyBullet's collision shapes cannot change length, so each part owns a *ladder* of fixed
capsules, all created with the body (so that a physics snapshot taken after construction
restores every reset bit-identically): rung ``k`` holds two capsules of length
``l_k = MIN_PIECE * 2**k``. A part of length ``L`` with ``l_k <= L < 2 l_k`` is covered exactly
by rung ``k``'s two pieces, one anchored at each end: each lies inside the segment (``l_k <=
L``) and together they cover it (``2 l_k > L``). Below the smallest rung two spheres at the ends
stand in (the segment between them, shorter than ``MIN_PIECE``, is covered up to
``MIN_PIECE**2 / (8 r)``, under 0.3 mm). Parts longer than twice the largest rung (5.12 m) keep
the two longest pieces at their ends, still inside the segment. The pieces not in use are parked
far below the floor and left out of every contact query.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.human.body import PARTS, PartSpec, simulated_parts
from safeshield_env.sim.simulation import ContactPoint, Simulation

__all__ = ["MIN_PIECE", "PARTS", "RUNGS", "BodyPoses", "HumanBody", "PartSpec", "quats_z_to"]

#: Length (m) of the shortest capsule piece (rung 0); rung ``k`` is ``MIN_PIECE * 2**k``.
MIN_PIECE = 0.01
#: Number of rungs: 0.01 m to 2.56 m.
RUNGS = 9
#: Where unused pieces wait (the position every body is created at).
PARK = (0.0, 0.0, -5.0)


def quats_z_to(d: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w), shape (..., 4), rotating +z onto the unit vectors ``d``."""
    # q = (z x d, 1 + z.d), normalised; for d = -z any axis in the xy plane works.
    q = np.stack([-d[..., 1], d[..., 0], np.zeros(d.shape[:-1]), 1.0 + d[..., 2]], axis=-1)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    flip = n[..., 0] < 1e-9
    q[flip] = (1.0, 0.0, 0.0, 0.0)
    n[flip] = 1.0
    return q / n


def rung_of(length: np.ndarray) -> np.ndarray:
    """The ladder rung (int array) covering parts of ``length`` m: the ``k`` with
    ``MIN_PIECE 2**k <= length < MIN_PIECE 2**(k+1)``, clipped to the ladder; -1 (two spheres)
    below ``MIN_PIECE``."""
    length = np.asarray(length, dtype=float)
    with np.errstate(divide="ignore"):
        k = np.floor(np.log2(np.maximum(length, 1e-300) / MIN_PIECE)).astype(np.int64)
    # log2's rounding at a power of two: make l_k <= L (inside) and L < 2 l_k (covering) exact
    k = np.where(MIN_PIECE * np.exp2(k) > length, k - 1, k)
    k = np.where(MIN_PIECE * np.exp2(k + 1) <= length, k + 1, k)
    return np.clip(k, -1, RUNGS - 1)


@dataclass(frozen=True)
class BodyPoses:
    """Where every part's pieces go at ``N`` instants (:meth:`HumanBody.poses`).

    Attributes
    ----------
    segments : ndarray, shape (N, P, 2, 3)
        Each part's segment: its first keypoint and its far end (the second keypoint plus the
        extension).
    rungs : ndarray of int, shape (N, P)
        The ladder rung in use (-1: the two end spheres).
    centres : ndarray, shape (N, P, 2, 3)
        Centres of the two pieces (anchored at the segment's first and far end).
    quats : ndarray, shape (N, P, 4)
        Orientation of both pieces (+z along the segment).
    """

    segments: np.ndarray
    rungs: np.ndarray
    centres: np.ndarray
    quats: np.ndarray


class HumanBody:
    """Kinematic capsules following a world-frame motion, posed from its current keypoints.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    motion : MotionSource
        Placed motion (world frame, canonical keypoint names).
    robot_body : int
        Robot body id: dynamic collisions with it are disabled (the human is not pushed and does
        not push); contacts are *measured* with closest-point queries instead.

    Attributes
    ----------
    parts : tuple of PartSpec
        The simulated parts (those whose keypoints the motion has).
    segments : ndarray, shape (P, 2, 3)
        The parts' segments at the last :meth:`set_pose`.
    """

    def __init__(self, sim: Simulation, motion: MotionSource, robot_body: int):
        self.sim = sim
        self.motion = motion
        names = motion.names
        self.parts: tuple[PartSpec, ...] = simulated_parts(names)
        self._ia = np.array([names.index(s.a) for s in self.parts], dtype=int)
        self._ib = np.array([names.index(s.b) for s in self.parts], dtype=int)
        self._ext = np.array([s.extend for s in self.parts])
        self._piece_half = 0.5 * MIN_PIECE * np.exp2(np.arange(RUNGS))  # (R,)
        #: Per part, per rung + 1 (index 0: the end spheres), the two pieces' body ids (a
        #: one-keypoint part, the head, has one sphere, twice).
        self._ladder: list[list[tuple[int, int]]] = []
        for spec in self.parts:
            if spec.a == spec.b and spec.extend == 0.0:
                ball = sim.add_shape("sphere", spec.radius)
                self._ladder.append([(ball, ball)])
                continue
            rungs = [(sim.add_shape("sphere", spec.radius), sim.add_shape("sphere", spec.radius))]
            for k in range(RUNGS):
                length = MIN_PIECE * 2.0**k
                rungs.append(tuple(sim.add_shape("capsule", spec.radius, length) for _ in "ab"))
            self._ladder.append(rungs)
        self._single = np.array([len(r) == 1 for r in self._ladder])
        for rungs in self._ladder:
            for pair in rungs:
                for body in set(pair):
                    sim.disable_collisions(robot_body, body)
        self.robot_body = robot_body
        # Rung in use per part (-1: spheres). Every piece starts parked (as in a snapshot taken
        # after construction), so parking the previous rung on a change is always consistent.
        self._active = np.full(len(self.parts), -1)
        self._bodies = [rungs[0][0] for rungs in self._ladder]
        self.segments = np.zeros((len(self.parts), 2, 3))
        self._park = np.tile(PARK, (2, 1))

    def poses(self, times: np.ndarray) -> BodyPoses:
        """The parts' segments and pieces at the env ``times`` (one spline evaluation)."""
        pos = self.motion.positions_many(np.asarray(times, dtype=float))  # (N, K, 3)
        a, b = pos[:, self._ia], pos[:, self._ib]
        d = b - a
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        u = np.divide(d, n, out=np.zeros_like(d), where=n > 1e-9)
        u[n[..., 0] <= 1e-9] = (0.0, 0.0, 1.0)
        b = b + u * self._ext[:, None]
        length = n[..., 0] + self._ext
        rungs = np.where(self._single, -1, rung_of(length))
        half = np.where(rungs >= 0, self._piece_half[np.maximum(rungs, 0)], 0.0)[..., None]
        centres = np.stack([a + u * half, b - u * half], axis=-2)
        return BodyPoses(np.stack([a, b], axis=-2), rungs, centres, quats_z_to(u))

    def set_pose(self, poses: BodyPoses, i: int = 0) -> None:
        """Move the pieces to row ``i`` of :meth:`poses`, parking the rungs that go out of use."""
        rungs = poses.rungs[i]
        centres, quats = poses.centres[i], poses.quats[i]
        move = self.sim.set_base_poses
        bodies = []
        for p, (ladder, k) in enumerate(zip(self._ladder, rungs.tolist())):
            if self._single[p]:
                move([ladder[0][0]], centres[p, :1], quats[p : p + 1])
                bodies.append(ladder[0][0])
                continue
            if k != self._active[p]:
                move(ladder[self._active[p] + 1], self._park)
                self._active[p] = k
            pair = ladder[k + 1]
            move(pair, centres[p], np.stack([quats[p], quats[p]]))
            bodies.extend(pair)
        self._bodies = bodies
        self.segments = poses.segments[i]

    def update(self, time: float) -> np.ndarray:
        """Move the pieces to the motion at env ``time``; returns the segments ``(P, 2, 3)``."""
        self.set_pose(self.poses(np.array([time])))
        return self.segments

    def active_bodies(self) -> list[tuple[PartSpec, int]]:
        """The pieces in use now, as ``(part, PyBullet body id)`` pairs (two per part, one for
        the head)."""
        out = []
        for p, (spec, ladder) in enumerate(zip(self.parts, self._ladder)):
            pair = ladder[0] if self._single[p] else ladder[self._active[p] + 1]
            out.extend((spec, body) for body in dict.fromkeys(pair))
        return out

    def closest_points(self, max_distance: float) -> list[tuple[PartSpec, ContactPoint]]:
        """Robot-human closest-point pairs within ``max_distance`` (m), with the human part."""
        return [
            (spec, pt)
            for spec, body in self.active_bodies()
            for pt in self.sim.closest_points(self.robot_body, body, max_distance)
        ]

    def in_contact(self) -> bool:
        """Whether any robot link touches any human part now (PyBullet closest points)."""
        return self.sim.touching(self.robot_body, self._bodies)

    def distance(self, max_distance: float = 2.0) -> float:
        """Smallest robot-human distance (m), capped at ``max_distance``."""
        return self.sim.min_distance(self.robot_body, self._bodies, max_distance)
