"""The human played back kinematically in PyBullet as collision capsules, and the ground-truth
contact monitor (robot links against those capsules).

The capsules are the *physical* body (radii of a person with clothes); they lie inside the
shield's inflated occupancy model, whose inflations (0.205 m forearm incl. hand, 0.08 m upper
arm) are larger than the radii here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.human.motion import person_prefixes
from safeshield_env.sim.simulation import Simulation


@dataclass(frozen=True)
class PartSpec:
    """A capsule from keypoint ``a`` to keypoint ``b`` extended by ``extend`` m beyond ``b``."""

    name: str
    a: str
    b: str
    radius: float
    extend: float = 0.0


#: Physical body parts. The hand is the forearm's extension beyond the wrist (0.15 m + 0.04 m
#: radius < 0.205 m hand length of the occupancy model).
PARTS: tuple[PartSpec, ...] = (
    PartSpec("upper_arm", "shoulder", "elbow", 0.05),
    PartSpec("forearm", "elbow", "wrist", 0.04, extend=0.15),
    PartSpec("other_upper_arm", "other_shoulder", "other_elbow", 0.05),
    PartSpec("other_forearm", "other_elbow", "other_wrist", 0.04, extend=0.15),
    PartSpec("torso", "pelvis", "neck", 0.13),
    PartSpec("head", "head", "head", 0.10),
)


def quats_z_to(d: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w), shape (..., 4), rotating +z onto the unit vectors ``d``."""
    # q = (z x d, 1 + z.d), normalised; for d = -z any axis in the xy plane works.
    q = np.stack([-d[..., 1], d[..., 0], np.zeros(d.shape[:-1]), 1.0 + d[..., 2]], axis=-1)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    flip = n[..., 0] < 1e-9
    q[flip] = (1.0, 0.0, 0.0, 0.0)
    n[flip] = 1.0
    return q / n


class HumanBody:
    """Kinematic capsules following a world-frame motion.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    motion : MotionSource
        Placed motion (world frame, canonical keypoint names; several people's names
        prefixed per person, :class:`~safeshield_env.human.scene.Scene`).
    robot_body : int
        Robot body id: dynamic collisions with it are disabled (the human is not pushed and does
        not push); contacts are *measured* with closest-point queries instead.
    """

    def __init__(self, sim: Simulation, motion: MotionSource, robot_body: int):
        self.sim = sim
        self.motion = motion
        names = motion.names
        # Every person of a scene (person 0 unprefixed, then p1/..., human.motion) gets a body.
        self.parts = [
            dataclasses.replace(s, name=p + s.name, a=p + s.a, b=p + s.b)
            for p in person_prefixes(names)
            for s in PARTS
            if p + s.a in names and p + s.b in names
        ]
        self._names = names
        self._ia = np.array([names.index(s.a) for s in self.parts], dtype=int)
        self._ib = np.array([names.index(s.b) for s in self.parts], dtype=int)
        self._ext = np.array([s.extend for s in self.parts])
        # Capsule length fixed at the clip's mean bone length; bone lengths of FK sources are
        # constant, of marker sources nearly so.
        kp = motion.keypoints
        self.lengths = np.array(
            [
                float(np.mean(np.linalg.norm(kp[s.b] - kp[s.a], axis=1))) + s.extend
                for s in self.parts
            ]
        )
        self.bodies: list[int] = []
        for spec, length in zip(self.parts, self.lengths):
            if length < 1e-6:
                body = sim.add_shape("sphere", spec.radius)
            else:
                body = sim.add_shape("capsule", spec.radius, length)
            sim.disable_collisions(robot_body, body)
            self.bodies.append(body)
        self.robot_body = robot_body
        self.segments = np.zeros((len(self.parts), 2, 3))

    def poses(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Capsule centres ``(N, P, 3)``, orientations ``(N, P, 4)`` and segments
        ``(N, P, 2, 3)`` at the env ``times`` (one spline evaluation for all of them)."""
        pos = self.motion.positions_many(np.asarray(times, dtype=float))  # (N, K, 3)
        a, b = pos[:, self._ia], pos[:, self._ib]
        d = b - a
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        u = np.divide(d, n, out=np.zeros_like(d), where=n > 1e-9)
        u[n[..., 0] <= 1e-9] = (0.0, 0.0, 1.0)
        b = b + u * self._ext[:, None]
        return 0.5 * (a + b), quats_z_to(u), np.stack([a, b], axis=-2)

    def set_pose(self, centres: np.ndarray, quats: np.ndarray) -> None:
        """Move the capsules (one row of :meth:`poses`)."""
        self.sim.set_base_poses(self.bodies, centres, quats)

    def update(self, time: float) -> np.ndarray:
        """Move the capsules to the motion at env ``time``; returns the segments ``(P, 2, 3)``."""
        c, q, seg = self.poses(np.array([time]))
        self.set_pose(c[0], q[0])
        self.segments = seg[0]
        return self.segments

    def in_contact(self) -> bool:
        """Whether any robot link touches any human capsule now (PyBullet closest points)."""
        return self.sim.touching(self.robot_body, self.bodies)

    def distance(self, max_distance: float = 2.0) -> float:
        """Smallest robot-human distance (m), capped at ``max_distance``."""
        return self.sim.min_distance(self.robot_body, self.bodies, max_distance)
