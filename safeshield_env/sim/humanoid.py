"""Forward kinematics of a posed URDF in a private PyBullet client (the DeepMimic loader's).

The DeepMimic clips are joint-space motions of ``humanoid/humanoid.urdf``; their keypoints are
the world positions of link frames, computed here by PyBullet itself so that they agree with
the skeleton the clips were made for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from safeshield_env.sim.simulation import DATA_DIR, Simulation

#: The DeepMimic humanoid in the pybullet wheel.
HUMANOID_URDF: Path = DATA_DIR / "humanoid" / "humanoid.urdf"


def posed_link_positions(
    urdf: str | Path,
    scale: float,
    base_positions: np.ndarray,
    base_quats: np.ndarray,
    joints: Sequence[str],
    joint_targets: Sequence[Sequence[Sequence[float]]],
    frame_links: Mapping[str, str],
    com_links: Mapping[str, str] | None = None,
) -> dict[str, np.ndarray]:
    """Keypoints ``{name: (T, 3)}`` of a URDF posed frame by frame.

    Parameters
    ----------
    urdf : path
        The body (loaded with a fixed base at ``scale``, link order kept).
    scale : float
        URDF global scaling.
    base_positions, base_quats : ndarray, shapes (T, 3), (T, 4)
        Base pose per frame (quaternions ``x, y, z, w``).
    joints : sequence of str
        Names of the links whose joints are posed, in the order of each frame's targets.
    joint_targets : sequence of T sequences
        Per frame, one target per joint: a quaternion ``(x, y, z, w)`` for a spherical joint,
        ``[angle]`` for a revolute one.
    frame_links, com_links : mapping of keypoint name to link name
        Keypoints at a link's URDF frame (its joint's position), or at its centre of mass.

    Returns
    -------
    dict of str to ndarray, shape (T, 3)
    """
    com_links = dict(com_links or {})
    with Simulation() as sim:
        body = sim.load_urdf(urdf, fixed_base=True, scale=scale, keep_link_order=True, quiet=True)
        index = sim.joint_indices(body)
        missing = [
            n for n in (*joints, *frame_links.values(), *com_links.values()) if n not in index
        ]
        if missing:
            raise ValueError(f"{urdf} has no links {sorted(set(missing))}")
        jidx = [index[n] for n in joints]
        links = list(range(sim.num_joints(body)))
        out = {k: np.empty((len(base_positions), 3)) for k in (*frame_links, *com_links)}
        for f, (pos, quat, targets) in enumerate(zip(base_positions, base_quats, joint_targets)):
            sim.set_base_poses([body], np.asarray([pos]), np.asarray([quat]))
            sim.reset_multidof_joints(body, jidx, targets)
            frames = sim.link_positions(body, links)
            coms = sim.link_positions(body, links, centre_of_mass=True) if com_links else None
            for kp, link in frame_links.items():
                out[kp][f] = frames[index[link]]
            for kp, link in com_links.items():
                out[kp][f] = coms[index[link]]
    return out
