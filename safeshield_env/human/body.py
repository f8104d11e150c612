"""The simulated person's physical dimensions (no PyBullet): which keypoints each body part
joins, its radius, and the hand's length beyond the wrist.

The contact monitor's body (``safeshield_env.sim.human_body.HumanBody``) poses every part
from the keypoints of the same instant: the part is the capsule between its two current
keypoints (the forearm extended by ``PartSpec.extend`` beyond the wrist), radius
``PartSpec.radius``. The shield models a part as the capsule between its joints' reachable
sets inflated by the part's inflation, so the simulated part lies inside the shield's model
exactly when ``radius + extend <= inflation`` (the extension is measured from the wrist, which
is inside the wrist's reachable set): ``reach`` is the figure to compare.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from safeshield_env.human.motion import person_prefixes


@dataclass(frozen=True)
class PartSpec:
    """A capsule from keypoint ``a`` to keypoint ``b`` extended by ``extend`` m beyond ``b``.

    Attributes
    ----------
    name : str
        The part, named as the shield's ``safeshield_env.shield.config.BODY_PARTS``.
    a, b : str
        The keypoints it joins (the same keypoint twice: a sphere, the head).
    radius : float
        Capsule radius, m.
    extend : float
        Length added beyond ``b`` along ``a -> b``, m (the hand beyond the wrist).
    """

    name: str
    a: str
    b: str
    radius: float
    extend: float = 0.0

    @property
    def reach(self) -> float:
        """How far (m) the part's surface gets from the segment between its keypoints:
        ``radius + extend``. The shield's inflation of the part must be at least this."""
        return self.radius + self.extend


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


def simulated_parts(names: tuple[str, ...] | list[str]) -> tuple[PartSpec, ...]:
    """The parts the env simulates for a motion with keypoints ``names`` (both keypoints
    present), for every person of a scene: person 0 unprefixed, then ``p1/...``
    (``safeshield_env.human.motion.person_prefixes``), a part's names carrying its
    person's prefix as the shield's parts do."""
    return tuple(
        dataclasses.replace(s, name=p + s.name, a=p + s.a, b=p + s.b)
        for p in person_prefixes(names)
        for s in PARTS
        if p + s.a in names and p + s.b in names
    )
