"""DeepMimic humanoid clips shipped in the pybullet wheel (``pybullet_data/data/motions``).

Frame layout (checked against ``pybullet_envs/deep_mimic/env/humanoid_pose_interpolator.py``):
``[duration, root pos (3), root quat, chest quat, neck quat, right hip quat, right knee,
right ankle quat, right shoulder quat, right elbow, left hip quat, left knee, left ankle quat,
left shoulder quat, left elbow]``, 44 numbers, quaternions ``(w, x, y, z)``, 1-DoF joints in rad.

Keypoints come from pybullet's own forward kinematics of ``humanoid/humanoid.urdf`` at
``globalScaling=0.25``, the factor DeepMimic's env loads it with: the clips' root translations
are in metres at that scale (pelvis ~0.85-0.89 m when standing). The figure then stands ~1.6 m
(head centre 1.48 m), upper arm 0.275 m, forearm 0.259 m; no further scaling is applied, since
rescaling the body would have to rescale the root trajectory too. The data is y up with the
floor at y = 0; it is turned to z up by +90 deg about x (a proper rotation: left stays left).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np

from safeshield_env.assets import DATA_DIR
from safeshield_env.errors import MotionFileError
from safeshield_env.sim.humanoid import HUMANOID_URDF, posed_link_positions

#: URDF scaling used by pybullet's DeepMimic env (``humanoid_stable_pd.py``).
URDF_SCALE = 0.25
#: Clip names available in the wheel, e.g. ``"walk"`` for ``humanoid3d_walk.txt``.
CLIPS: tuple[str, ...] = (
    "backflip", "cartwheel", "crawl", "dance_a", "dance_b", "getup_facedown", "getup_faceup",
    "jump", "kick", "punch", "roll", "run", "spin", "spinkick", "walk",
)  # fmt: skip

_FRAME_LEN = 44
# (URDF joint name, first index in a frame, number of values); quaternions are stored w first.
_JOINTS: tuple[tuple[str, int, int], ...] = (
    ("chest", 8, 4),
    ("neck", 12, 4),
    ("right_hip", 16, 4),
    ("right_knee", 20, 1),
    ("right_ankle", 21, 4),
    ("right_shoulder", 25, 4),
    ("right_elbow", 29, 1),
    ("left_hip", 30, 4),
    ("left_knee", 34, 1),
    ("left_ankle", 35, 4),
    ("left_shoulder", 39, 4),
    ("left_elbow", 43, 1),
)
# Keypoint -> URDF link whose joint frame it is; "head" is the head link's centre of mass (the
# centre of its collision sphere), "pelvis" the root frame (hip-joint height).
_LINK_FRAME = {
    "pelvis": "root",
    "neck": "neck",
    "left_shoulder": "left_shoulder",
    "left_elbow": "left_elbow",
    "left_wrist": "left_wrist",
    "right_shoulder": "right_shoulder",
    "right_elbow": "right_elbow",
    "right_wrist": "right_wrist",
}
_LINK_COM = {"head": "neck"}
# y up -> z up: +90 deg about x.
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def clip_path(clip: str) -> Path:
    """Path of a clip file; [`MotionFileError`][safeshield_env.human.loaders.MotionFileError]
    listing the clips if unknown."""
    path = DATA_DIR / "data" / "motions" / f"humanoid3d_{clip}.txt"
    if clip not in CLIPS or not path.is_file():
        raise MotionFileError(
            f"deepmimic:{clip}: unknown clip (or missing from the pybullet wheel at {path}); "
            f"available: {list(CLIPS)}"
        )
    return path


def _read_frames(path: Path, spec: str) -> tuple[np.ndarray, bool]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MotionFileError(f"{spec}: cannot read {path}: {exc}") from None
    frames = data.get("Frames") if isinstance(data, dict) else None
    if not isinstance(frames, list) or len(frames) < 2:
        raise MotionFileError(f"{spec}: {path} has no 'Frames' list of >= 2 frames")
    for i, fr in enumerate(frames):
        if not isinstance(fr, list) or len(fr) != _FRAME_LEN:
            n = len(fr) if isinstance(fr, list) else type(fr).__name__
            raise MotionFileError(f"{spec}: Frames[{i}] has {n} values, expected {_FRAME_LEN}")
    try:
        arr = np.asarray(frames, dtype=float)
    except (TypeError, ValueError):
        raise MotionFileError(f"{spec}: 'Frames' holds non-numeric values") from None
    if not np.all(np.isfinite(arr)):
        raise MotionFileError(f"{spec}: 'Frames' holds NaN/inf values")
    if np.any(arr[:-1, 0] <= 0):
        i = int(np.flatnonzero(arr[:-1, 0] <= 0)[0])
        raise MotionFileError(f"{spec}: Frames[{i}] duration {arr[i, 0]} is not > 0")
    return arr, data.get("Loop") == "wrap"


def _xyzw(frame: np.ndarray, i: int) -> list[float]:
    w, x, y, z = frame[i : i + 4]
    q = np.array([x, y, z, w])
    return list(q / np.linalg.norm(q))


def forward_kinematics(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Keypoints ``{name: (T, 3)}`` (metres, the clip's y-up world) of DeepMimic frames: the
    humanoid URDF's own forward kinematics (``safeshield_env.sim.posed_link_positions``)."""
    targets = [[_xyzw(fr, i) if k == 4 else [float(fr[i])] for _, i, k in _JOINTS] for fr in frames]
    return posed_link_positions(
        HUMANOID_URDF,
        URDF_SCALE,
        frames[:, 1:4],
        np.array([_xyzw(fr, 4) for fr in frames]),
        [name for name, _, _ in _JOINTS],
        targets,
        _LINK_FRAME,
        _LINK_COM,
    )


@functools.cache
def _load_cached(clip: str) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
    # The env reloads its human on every reset: connect, URDF load and FK run once per clip
    # and process.
    spec = f"deepmimic:{clip}"
    frames, loop = _read_frames(clip_path(clip), spec)
    t = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    kps = {k: a @ _Y_UP_TO_Z_UP.T for k, a in forward_kinematics(frames).items()}
    for a in (t, *kps.values()):
        a.setflags(write=False)
    return t, kps, loop


def load_deepmimic(clip: str) -> tuple[np.ndarray, dict[str, np.ndarray], bool]:
    """Raw clip: times, keypoints (metres, z up, floor at z = 0) and whether it loops.

    Parameters
    ----------
    clip : str
        One of ``CLIPS``.

    Returns
    -------
    t : ndarray, shape (T,)
    keypoints : dict of str to ndarray, shape (T, 3)
        Fresh copies (the cache is not exposed).
    loop : bool
        The clip's ``"Loop": "wrap"`` flag.
    """
    t, kps, loop = _load_cached(clip)
    return t.copy(), {k: a.copy() for k, a in kps.items()}, loop
