"""Helpers shared by the motion loaders: keypoint-name aliases, up-axis detection, gap filling."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation

from safeshield_env.errors import MotionFileError

#: Arm keypoints every loader must emit.
ARM_KEYPOINTS: tuple[str, ...] = tuple(
    f"{side}_{joint}" for side in ("left", "right") for joint in ("shoulder", "elbow", "wrist")
)
#: Trunk keypoints loaders emit where the source has them.
TRUNK_KEYPOINTS: tuple[str, ...] = ("pelvis", "neck", "head")

# Segment-name spellings, best first. "arm" precedes "shoulder" because CMU/Mixamo skeletons
# call the clavicle "LeftShoulder" and the shoulder joint "LeftArm"; a skeleton without an
# "arm"/"uparm" joint uses "shoulder" for the shoulder joint itself.
_ARM_PARTS: dict[str, tuple[str, ...]] = {
    "shoulder": ("arm", "uparm", "upperarm", "shldr", "shoulder", "humerus"),
    "elbow": ("forearm", "lowarm", "lowerarm", "elbow"),
    "wrist": ("wrist", "hand"),
}
_SIDE_PREFIXES = {"left": ("left", "l"), "right": ("right", "r")}
_TRUNK_ALIASES: dict[str, tuple[str, ...]] = {
    "pelvis": ("pelvis", "hips", "hip"),
    "neck": ("neck", "neck1", "collar"),
    "head": ("head",),
}

# Kinematic parent of each keypoint (gap filling interpolates relative to the nearest present
# ancestor, so a missing hand keeps following the elbow while the person walks).
PARENT: dict[str, str | None] = {
    "pelvis": None,
    "neck": "pelvis",
    "head": "neck",
    "left_shoulder": "neck",
    "right_shoulder": "neck",
    "left_elbow": "left_shoulder",
    "right_elbow": "right_shoulder",
    "left_wrist": "left_elbow",
    "right_wrist": "right_elbow",
}


def normalize_name(name: str) -> str:
    """Lower-case, drop a ``namespace:`` prefix and every non-alphanumeric character."""
    return re.sub(r"[^a-z0-9]", "", name.rsplit(":", 1)[-1].lower())


def candidate_names(keypoint: str) -> tuple[str, ...]:
    """Normalised source names that may hold ``keypoint``, best first."""
    if keypoint in _TRUNK_ALIASES:
        return _TRUNK_ALIASES[keypoint]
    side, _, joint = keypoint.partition("_")
    return tuple(p + part for part in _ARM_PARTS[joint] for p in _SIDE_PREFIXES[side])


def resolve_keypoints(names: Iterable[str]) -> dict[str, str]:
    """Map canonical keypoint names to the source names that hold them.

    Parameters
    ----------
    names : iterable of str
        Segment or joint names as spelled in the source.

    Returns
    -------
    dict of str to str
        ``{canonical: source_name}`` for every keypoint found (arm and trunk).
    """
    by_norm: dict[str, str] = {}
    for n in names:
        by_norm.setdefault(normalize_name(n), n)
    out: dict[str, str] = {}
    used: set[str] = set()
    for kp in ARM_KEYPOINTS + TRUNK_KEYPOINTS:
        for cand in candidate_names(kp):
            src = by_norm.get(cand)
            if src is not None and src not in used:
                out[kp] = src
                used.add(src)
                break
    return out


def require_arms(found: Mapping[str, str], available: Iterable[str], where: str) -> None:
    """Raise [`MotionFileError`][safeshield_env.human.loaders.MotionFileError] naming the arm
    keypoints the source lacks."""
    missing = [k for k in ARM_KEYPOINTS if k not in found]
    if missing:
        wanted = {k: candidate_names(k)[:4] for k in missing}
        raise MotionFileError(
            f"{where}: missing keypoints {missing} (looked for names like {wanted}); "
            f"available: {sorted(available)}"
        )


def up_to_z(up: np.ndarray) -> np.ndarray:
    """Proper rotation matrix taking the unit vector ``up`` to +z by the smallest angle.

    A proper rotation (det = +1) rather than an axis swap keeps left and right where they were;
    for y-up data it is +90 deg about x: (x, y, z) -> (x, -z, y).
    """
    up = np.asarray(up, dtype=float)
    up = up / np.linalg.norm(up)
    if np.allclose(up, [0.0, 0.0, 1.0]):
        return np.eye(3)
    if np.allclose(up, [0.0, 0.0, -1.0]):
        return np.diag([1.0, -1.0, -1.0])  # half turn about x
    rot, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [up])
    return rot.as_matrix()


def dominant_axis(v: np.ndarray) -> np.ndarray:
    """The signed coordinate axis closest to ``v`` (mocap "up" is always axis-aligned)."""
    v = np.asarray(v, dtype=float)
    axis = np.zeros(3)
    i = int(np.argmax(np.abs(v)))
    axis[i] = np.sign(v[i]) or 1.0
    return axis


def fill_gaps(
    t: np.ndarray, keypoints: dict[str, np.ndarray], where: str
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Fill NaN samples of motion-capture keypoints.

    Each keypoint's gaps are interpolated (monotone cubic, no overshoot) in its nearest present
    ancestor's translation frame, so a lost hand marker keeps moving with the elbow; the offset is
    held constant across gaps at the clip's ends. Root keypoints (no ancestor) are interpolated
    absolutely, and frames at the clip's ends where a root keypoint is missing are dropped.

    Parameters
    ----------
    t : ndarray, shape (T,)
        Sample times.
    keypoints : dict of str to ndarray, shape (T, 3)
        Positions with NaN rows for missing samples (a row is missing if any coordinate is).
    where : str
        File name for messages.

    Returns
    -------
    t, keypoints
        Possibly shortened times and NaN-free positions.

    Raises
    ------
    MotionFileError
        A keypoint with no sample at all, or more than half of its samples missing.
    """
    kps = {n: np.array(a, dtype=float) for n, a in keypoints.items()}
    for name, a in kps.items():
        bad = np.isnan(a).any(axis=1)
        a[bad] = np.nan
        if bad.all():
            raise MotionFileError(f"{where}: keypoint {name!r} has no samples (column is empty)")
        if bad.mean() > 0.5:
            raise MotionFileError(
                f"{where}: keypoint {name!r} misses {bad.sum()} of {bad.size} samples; "
                "too many to interpolate"
            )

    def ancestor(name: str) -> str | None:
        p = PARENT.get(name)
        while p is not None and p not in kps:
            p = PARENT.get(p)
        return p

    # Roots first: they decide which end frames survive.
    roots = [n for n in kps if ancestor(n) is None]
    keep = np.ones(t.size, dtype=bool)
    for n in roots:
        ok = ~np.isnan(kps[n][:, 0])
        idx = np.flatnonzero(ok)
        keep[: idx[0]] = False
        keep[idx[-1] + 1 :] = False
    if keep.sum() < 2:
        raise MotionFileError(f"{where}: fewer than 2 frames left after dropping missing samples")
    t = t[keep]
    kps = {n: a[keep] for n, a in kps.items()}
    done: set[str] = set()

    def fill(name: str) -> None:
        if name in done:
            return
        par = ancestor(name)
        if par is not None:
            fill(par)
        a = kps[name]
        ref = kps[par] if par is not None else np.zeros_like(a)
        rel = a - ref
        ok = ~np.isnan(rel[:, 0])
        if not ok.all():
            if ok.sum() == 1:
                rel[:] = rel[ok][0]
            else:
                interp = PchipInterpolator(t[ok], rel[ok], axis=0, extrapolate=False)
                rel[~ok] = interp(t[~ok])
                # Ends of the clip: hold the nearest offset rather than extrapolate.
                idx = np.flatnonzero(ok)
                rel[: idx[0]] = rel[idx[0]]
                rel[idx[-1] + 1 :] = rel[idx[-1]]
            kps[name] = ref + rel
        done.add(name)

    for n in list(kps):
        fill(n)
    return t, kps
