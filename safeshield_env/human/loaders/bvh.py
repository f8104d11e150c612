"""BVH (Biovision hierarchy) files with forward kinematics.

Each joint's rotation is the intrinsic product of its rotation channels in the order its
``CHANNELS`` line lists them (``Zrotation Xrotation Yrotation`` -> ``Rz Rx Ry``), in degrees.
Position channels add to the joint's ``OFFSET`` (Blender's convention). A joint's world
transform is its parent's composed with (``OFFSET`` + positions, local rotation).

BVH has no unit field: the unit is the candidate of ``UNIT_CANDIDATES`` that makes the rest
pose's upper arm closest to 0.29 m. The shared CMU files (cgspeed's conversion, subject 62) are
in centimetres (factor 0.01: upper arm 0.28 m, forearm 0.24 m, about 1.6 m tall), not the
0.056444 m/unit of CMU's original ASF/AMC. The up axis is the rest pose's dominant pelvis->head
direction (y for CMU), turned to +z by a proper rotation. The floor is the lowest joint or end
site over the clip (toe end sites, a few cm above the true floor).

cgspeed's conversions start with a T-pose frame and then blend into the motion within a few
frames (arms swinging 80 deg in 40 ms, an artefact); ``drop_rest_pose_lead_in`` removes it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from safeshield_env.errors import MotionFileError
from safeshield_env.human.loaders._common import (
    dominant_axis,
    require_arms,
    resolve_keypoints,
    up_to_z,
)

#: Candidate metres-per-unit factors: metres, centimetres, inches, CMU ASF units, millimetres.
UNIT_CANDIDATES: tuple[float, ...] = (1.0, 0.01, 0.0254, 0.0254 / 0.45, 0.001)
_UPPER_ARM_M = 0.29
_CHANNELS = {f"{a}{k}" for a in "xyz" for k in ("position", "rotation")}


@dataclass
class Joint:
    """One BVH joint: name, parent index, offset, channel names and first motion column."""

    name: str
    parent: int | None
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    column: int = 0
    line: int = 0


@dataclass
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    joints : list of Joint
        In file order (parents before children).
    end_sites : list of (int, ndarray)
        Parent joint index and offset of each ``End Site``.
    frame_time : float
        Seconds per frame.
    motion : ndarray, shape (F, C)
        Channel values per frame.
    hierarchy_lines : int
        Number of lines before ``MOTION`` (for messages).
    """

    joints: list[Joint]
    end_sites: list[tuple[int, np.ndarray]]
    frame_time: float
    motion: np.ndarray
    hierarchy_lines: int


class _Tokens:
    def __init__(self, lines: list[str], where: str):
        self.toks = [(tok, ln) for ln, line in enumerate(lines, 1) for tok in line.split()]
        self.i = 0
        self.where = where
        self.last_line = len(lines)

    def error(self, msg: str, line: int | None = None) -> MotionFileError:
        return MotionFileError(f"{self.where}: line {line or self.last_line}: {msg}")

    def next(self, what: str) -> tuple[str, int]:
        if self.i >= len(self.toks):
            raise self.error(f"hierarchy ends early, expected {what}")
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def expect(self, word: str) -> int:
        tok, ln = self.next(repr(word))
        if tok.lower() != word.lower():
            raise self.error(f"expected {word!r}, got {tok!r}", ln)
        return ln

    def number(self, what: str) -> float:
        tok, ln = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            v = np.nan
        if not np.isfinite(v):
            raise self.error(f"{what}: {tok!r} is not a finite number", ln)
        return v

    def rest_of_line(self, ln: int) -> str:
        words = []
        while self.i < len(self.toks):
            tok, tln = self.toks[self.i]
            if tln != ln or tok == "{":
                break
            words.append(tok)
            self.i += 1
        if not words:
            raise self.error("joint name missing", ln)
        return " ".join(words)


def _parse_joint(tk: _Tokens, name: str, parent: int | None, ln: int, bvh: Bvh, col: list[int]):
    tk.expect("{")
    idx = len(bvh.joints)
    joint = Joint(name=name, parent=parent, offset=np.zeros(3), line=ln)
    bvh.joints.append(joint)
    have_offset = False
    while True:
        tok, tln = tk.next("'}'")
        word = tok.upper()
        if word == "OFFSET":
            joint.offset = np.array([tk.number(f"OFFSET of {name!r}") for _ in range(3)])
            have_offset = True
        elif word == "CHANNELS":
            n_tok, nln = tk.next("channel count")
            if not n_tok.isdigit():
                raise tk.error(f"CHANNELS of {name!r}: count {n_tok!r} is not an integer", nln)
            chans = []
            for _ in range(int(n_tok)):
                c, cln = tk.next(f"channel name of {name!r}")
                if c.lower() not in _CHANNELS:
                    raise tk.error(
                        f"CHANNELS of {name!r}: unknown channel {c!r} (or fewer names than "
                        f"the count {n_tok})",
                        cln,
                    )
                chans.append(c.lower())
            joint.channels = chans
            joint.column = col[0]
            col[0] += len(chans)
        elif word == "JOINT":
            _parse_joint(tk, tk.rest_of_line(tln), idx, tln, bvh, col)
        elif word == "END":
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            off = np.array([tk.number(f"End Site OFFSET under {name!r}") for _ in range(3)])
            tk.expect("}")
            bvh.end_sites.append((idx, off))
        elif word == "}":
            if not have_offset:
                raise tk.error(f"joint {name!r} has no OFFSET", ln)
            return
        else:
            raise tk.error(f"unexpected {tok!r} in joint {name!r}", tln)


def parse_bvh(text: str, where: str) -> Bvh:
    """Parse BVH text; [`MotionFileError`][safeshield_env.human.loaders.MotionFileError] naming the
    file and line on any defect."""
    lines = text.lstrip("\ufeff").splitlines()
    motion_at = next(
        (i for i, line in enumerate(lines) if line.strip().upper().startswith("MOTION")), None
    )
    if motion_at is None:
        raise MotionFileError(f"{where}: no MOTION section (expected after the HIERARCHY)")
    tk = _Tokens(lines[:motion_at], where)
    tk.expect("HIERARCHY")
    bvh = Bvh(joints=[], end_sites=[], frame_time=0.0, motion=np.zeros((0, 0)),
              hierarchy_lines=motion_at)  # fmt: skip
    ln = tk.expect("ROOT")
    col = [0]
    _parse_joint(tk, tk.rest_of_line(ln), None, ln, bvh, col)
    if tk.i < len(tk.toks):
        tok, tln = tk.toks[tk.i]
        raise tk.error(f"unexpected {tok!r} after the ROOT joint (one skeleton supported)", tln)
    n_chan = col[0]

    def header(i: int, key: str) -> str:
        line = lines[i] if i < len(lines) else ""
        m = re.match(rf"\s*{key}\s*:\s*(\S+)\s*$", line, re.IGNORECASE)
        if m is None:
            raise MotionFileError(f"{where}: line {i + 1}: expected '{key}: <value>'")
        return m.group(1)

    n_tok = header(motion_at + 1, "Frames")
    if not n_tok.isdigit() or int(n_tok) < 1:
        raise MotionFileError(f"{where}: line {motion_at + 2}: frame count {n_tok!r} is not >= 1")
    n_frames = int(n_tok)
    dt_tok = header(motion_at + 2, "Frame Time")
    try:
        dt = float(dt_tok)
    except ValueError:
        dt = np.nan
    if not (np.isfinite(dt) and dt > 0):
        raise MotionFileError(f"{where}: line {motion_at + 3}: frame time {dt_tok!r} is not > 0")
    rows = []
    for i in range(motion_at + 3, len(lines)):
        parts = lines[i].split()
        if not parts:
            continue
        if len(rows) == n_frames:
            raise MotionFileError(
                f"{where}: line {i + 1}: more frame lines than the declared {n_frames}"
            )
        if len(parts) != n_chan:
            raise MotionFileError(
                f"{where}: line {i + 1}: frame has {len(parts)} values, the hierarchy declares "
                f"{n_chan} channels"
            )
        try:
            row = np.array(parts, dtype=float)
        except ValueError:
            row = np.full(n_chan, np.nan)
        if not np.all(np.isfinite(row)):
            raise MotionFileError(f"{where}: line {i + 1}: non-numeric or non-finite value")
        rows.append(row)
    if len(rows) < n_frames:
        raise MotionFileError(
            f"{where}: line {len(lines)}: file ends after {len(rows)} of the declared "
            f"{n_frames} frames (truncated?)"
        )
    bvh.frame_time = dt
    bvh.motion = np.asarray(rows).reshape(n_frames, n_chan)
    return bvh


def rest_positions(bvh: Bvh) -> np.ndarray:
    """Joint positions ``(J, 3)`` in file units with every channel zero (the rest pose)."""
    pos = np.zeros((len(bvh.joints), 3))
    for j, joint in enumerate(bvh.joints):
        pos[j] = joint.offset + (pos[joint.parent] if joint.parent is not None else 0.0)
    return pos


def forward_kinematics(bvh: Bvh, motion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions of joints ``(F, J, 3)`` and end sites ``(F, E, 3)`` (file units/axes)."""
    n = motion.shape[0]
    rots: list[Rotation] = []
    pos = np.zeros((n, len(bvh.joints), 3))
    for j, joint in enumerate(bvh.joints):
        trans = np.tile(joint.offset, (n, 1))
        order, angles = "", []
        for k, ch in enumerate(joint.channels):
            v = motion[:, joint.column + k]
            if ch.endswith("position"):
                trans[:, "xyz".index(ch[0])] += v
            else:
                order += ch[0].upper()  # upper case: intrinsic, applied in listed order
                angles.append(v)
        local = (
            Rotation.from_euler(order, np.stack(angles, axis=1), degrees=True)
            if order
            else Rotation.identity(n)
        )
        if joint.parent is None:
            rots.append(local)
            pos[:, j] = trans
        else:
            parent = rots[joint.parent]
            rots.append(parent * local)
            pos[:, j] = pos[:, joint.parent] + parent.apply(trans)
    ends = np.zeros((n, len(bvh.end_sites), 3))
    for e, (j, off) in enumerate(bvh.end_sites):
        ends[:, e] = pos[:, j] + rots[j].apply(np.tile(off, (n, 1)))
    return pos, ends


def drop_rest_pose_lead_in(
    bvh: Bvh, factor: float = 3.0, settle_s: float = 0.05, max_s: float = 1.0
) -> int:
    """Index of the first frame to keep: skips a leading rest (T-) pose and the blend out of it.

    Only if frame 0 is a rest pose (most rotations < 0.5 deg, none > 10 deg: cgspeed's T-pose
    bends the legs a few degrees) and the first step is a jump (more than ``factor`` times the
    clip's median per-frame change), frames are dropped up to the first ordinary step plus
    ``settle_s`` (the blend rings for a few frames after its last jump), ``max_s`` at most.
    """
    rot_cols = [
        j.column + k
        for j in bvh.joints
        for k, ch in enumerate(j.channels)
        if ch.endswith("rotation")
    ]
    m = bvh.motion[:, rot_cols]
    if m.shape[0] < 3 or not rot_cols:
        return 0
    rest = np.abs(m[0])
    if np.median(rest) >= 0.5 or rest.max() >= 10.0:
        return 0
    # Largest per-frame change of any rotation, wrapped to [-180, 180).
    step = np.abs((np.diff(m, axis=0) + 180.0) % 360.0 - 180.0).max(axis=1)
    limit = factor * float(np.median(step))
    if step[0] <= limit:
        return 0
    k = int(np.argmax(step <= limit)) if np.any(step <= limit) else step.size
    k += int(round(settle_s / bvh.frame_time))
    return min(k, int(max_s / bvh.frame_time), m.shape[0] - 2)


def unit_scale(bvh: Bvh, found: dict[str, str], where: str) -> float:
    """Metres per file unit: the candidate giving the rest-pose upper arm closest to 0.29 m."""
    rest = rest_positions(bvh)
    index = {j.name: i for i, j in enumerate(bvh.joints)}
    lengths = [
        np.linalg.norm(rest[index[found[f"{s}_elbow"]]] - rest[index[found[f"{s}_shoulder"]]])
        for s in ("left", "right")
    ]
    arm = float(np.mean(lengths))
    if not arm > 0:
        raise MotionFileError(f"{where}: rest-pose upper arm has zero length")
    return min(UNIT_CANDIDATES, key=lambda u: abs(np.log(arm * u / _UPPER_ARM_M)))


def load_bvh(path: str | Path, text: str) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Times, keypoints (metres, z up) and floor height of a BVH file.

    Parameters
    ----------
    path : str or Path
        The file, for messages.
    text : str
        Its contents.

    Returns
    -------
    t : ndarray, shape (T,)
    keypoints : dict of str to ndarray, shape (T, 3)
    ground : float
        z of the floor (the lowest joint or end site over the clip).
    """
    where = str(path)
    bvh = parse_bvh(text, where)
    names = [j.name for j in bvh.joints]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        line = next(j.line for j in bvh.joints[::-1] if j.name == dup)
        raise MotionFileError(f"{where}: line {line}: joint name {dup!r} appears twice")
    found = resolve_keypoints(names)
    require_arms(found, names, f"{where}: hierarchy (lines 1-{bvh.hierarchy_lines})")
    found.setdefault("pelvis", bvh.joints[0].name)
    scale = unit_scale(bvh, found, where)
    index = {j.name: i for i, j in enumerate(bvh.joints)}
    rest = rest_positions(bvh)
    top = rest[index[found.get("head", found.get("neck", found["left_shoulder"]))]]
    # File units and axes -> metres, z up, in one linear map.
    to_world = up_to_z(dominant_axis(top - rest[index[found["pelvis"]]])) * scale

    first = drop_rest_pose_lead_in(bvh)
    motion = bvh.motion[first:]
    if motion.shape[0] < 2:
        raise MotionFileError(f"{where}: fewer than 2 frames of motion")
    pos, ends = forward_kinematics(bvh, motion)
    pos, ends = pos @ to_world.T, ends @ to_world.T
    kps = {kp: pos[:, index[src]] for kp, src in found.items()}
    ground = float(min(pos[..., 2].min(), ends[..., 2].min() if ends.size else np.inf))
    t = np.arange(motion.shape[0]) * bvh.frame_time
    return t, kps, ground
