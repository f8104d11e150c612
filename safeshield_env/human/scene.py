"""Several people as one [`MotionSource`][safeshield_env.contracts.MotionSource].

A [`Scene`][safeshield_env.human.scene.Scene] concatenates its people's keypoints; person 0 keeps
the canonical names (``shoulder``, ``elbow``, ``wrist``, ...), so the observation (which reads
person 0's tracked arm) and every agent trained on one person are unchanged, and person ``i > 0`` is
namespaced ``p{i}/wrist`` (``safeshield_env.human.motion.person_prefix``). The sensor measures every
keypoint of the scene; the shield and the simulated body build their parts per person from the
prefixes (``safeshield_env.human.motion.person_prefixes``). Keeping several people behind
the one contract leaves the env, the sensor and the shield without any "one human" case.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from safeshield_env.contracts import MotionSource, RobotView
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.motion import person_prefix


class Scene(MotionSource):
    """The people of a scene, person 0 first.

    Parameters
    ----------
    people : sequence of MotionSource
        World-frame motions with canonical (unprefixed) keypoint names.
    """

    def __init__(self, people: Sequence[MotionSource]):
        if len(people) == 0:
            raise SafeShieldError("a Scene needs at least one person")
        self.people: tuple[MotionSource, ...] = tuple(people)
        self.source = " + ".join(p.source for p in self.people)
        self.names = tuple(person_prefix(i) + n for i, p in enumerate(self.people) for n in p.names)
        self.keypoints = {
            person_prefix(i) + n: a
            for i, p in enumerate(self.people)
            for n, a in p.keypoints.items()
        }

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(len(times), len(names), 3)``: the people's, concatenated."""
        times = np.asarray(times, dtype=float)
        return np.concatenate([p.positions_many(times) for p in self.people], axis=1)

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` (default: all, in ``names`` order) at ``time``."""
        p = self.positions_many(np.array([float(time)]))[0]
        if names is None or names == self.names:
            return p
        return p[[self.names.index(n) for n in names]]

    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """Every person's reset hook, person 0 first, from the same ``rng``."""
        for p in self.people:
            p.on_env_reset(robot, rng)
