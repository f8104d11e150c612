"""Vicon Nexus global-segment CSV export (``Objects`` section).

Layout (``/work/shared/data/mocap/vicon_csv``)::

    Objects                                    section title
    100                                        frame rate, Hz
    ,,Global Angle collar:collar,,,,,, ...     segment names, one per 6-column group
    Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ, ...     channel labels
    ,,rad,rad,rad,mm,mm,mm, ...                units
    1,0,0.098,...                              one row per frame; empty cell = sample lost

Only the translations (TX TY TZ, or X Y Z in marker trajectory exports) are used. The data
is z up (head ~0.7 m above the hip segment), right handed, millimetres; the up axis is
nevertheless taken from the median pelvis->neck/head direction. There are no feet, so the floor
is put 0.95 m below the first-frame pelvis by ``safeshield_env.human.motion.canonicalize``.
Segment ``hand`` is the wrist, ``collar`` the neck and ``hip`` the pelvis (or the mean of
``left_hip``/``right_hip``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from safeshield_env.errors import MotionFileError
from safeshield_env.human.loaders._common import (
    dominant_axis,
    normalize_name,
    require_arms,
    resolve_keypoints,
    up_to_z,
)

_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_AXES = (("tx", "ty", "tz"), ("x", "y", "z"))


def _segment_name(cell: str) -> str:
    # "Global Angle left_hand:left_hand" -> "left_hand"
    name = cell.strip().rsplit(":", 1)[-1]
    return name.removeprefix("Global Angle ").strip()


def _col(c: int) -> str:
    return f"column {c + 1}"


def parse_vicon_csv(text: str, where: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times and raw segment positions (metres, file axes; NaN where a sample is lost).

    Parameters
    ----------
    text : str
        File contents.
    where : str
        File name for messages.

    Returns
    -------
    t : ndarray, shape (T,)
    segments : dict of str to ndarray, shape (T, 3)
        Keyed by the segment names as spelled in the file.
    """
    rows = list(csv.reader(text.lstrip("\ufeff").splitlines()))
    if len(rows) < 6:
        raise MotionFileError(
            f"{where}: file ends at line {len(rows)}, before the data (expected title, "
            "frame rate, segment names, channel labels, units, then one row per frame)"
        )
    try:
        rate = float(rows[1][0])
    except (IndexError, ValueError):
        raise MotionFileError(
            f"{where}: line 2: expected the frame rate in Hz, got {','.join(rows[1])!r}"
        ) from None
    if not np.isfinite(rate) or rate <= 0:
        raise MotionFileError(f"{where}: line 2: frame rate {rate} is not > 0")
    names, labels, units = rows[2], rows[3], rows[4]
    if not labels or labels[0].strip().lower() != "frame":
        raise MotionFileError(f"{where}: line 4: first channel label must be 'Frame'")
    ncols = len(labels)

    # Segment groups: a name cell starts a group that runs to the next name cell.
    starts = [c for c, cell in enumerate(names) if cell.strip()]
    if not starts:
        raise MotionFileError(f"{where}: line 3: no segment names")
    columns: dict[str, tuple[int, int, int]] = {}
    scales: dict[str, float] = {}
    for i, c0 in enumerate(starts):
        c1 = starts[i + 1] if i + 1 < len(starts) else max(len(names), ncols)
        seg = _segment_name(names[c0])
        group = {labels[c].strip().lower(): c for c in range(c0, min(c1, ncols))}
        for axes in _AXES:
            if all(a in group for a in axes):
                cols = tuple(group[a] for a in axes)
                break
        else:
            raise MotionFileError(
                f"{where}: line 4: segment {seg!r} ({_col(c0)}) has no TX,TY,TZ (or X,Y,Z) "
                f"columns; its labels are {[labels[c] for c in range(c0, min(c1, ncols))]}"
            )
        unit = units[cols[0]].strip().lower() if cols[0] < len(units) else ""
        if unit not in _UNITS:
            raise MotionFileError(
                f"{where}: line 5, {_col(cols[0])}: unknown unit {unit!r} for segment {seg!r}; "
                f"expected one of {sorted(_UNITS)}"
            )
        if seg in columns:
            raise MotionFileError(f"{where}: line 3: segment {seg!r} appears twice")
        columns[seg] = cols  # type: ignore[assignment]
        scales[seg] = _UNITS[unit]

    used = [0] + [c for cols in columns.values() for c in cols]
    data: list[list[float]] = []
    for ln, row in enumerate(rows[5:], start=6):
        if not any(cell.strip() for cell in row):
            break  # a blank row ends the section (Nexus may append further sections)
        if len(row) < ncols:
            raise MotionFileError(
                f"{where}: line {ln}: has {len(row)} columns, expected {ncols} (truncated?)"
            )
        vals = []
        for c in used:
            cell = row[c].strip()
            if not cell:
                if c == 0:
                    raise MotionFileError(f"{where}: line {ln}, {_col(c)}: frame number missing")
                vals.append(np.nan)
                continue
            try:
                v = float(cell)
            except ValueError:
                v = np.inf  # reported below, outside the except (no chained traceback)
            if np.isinf(v):
                raise MotionFileError(
                    f"{where}: line {ln}, {_col(c)} ({labels[c].strip()}): "
                    f"{cell!r} is not a finite number"
                )
            vals.append(v)
        data.append(vals)
    if len(data) < 2:
        raise MotionFileError(f"{where}: fewer than 2 data rows (from line 6)")
    arr = np.asarray(data)
    frame = arr[:, 0]
    bad = np.flatnonzero(~(np.diff(frame) > 0))
    if bad.size:
        i = int(bad[0]) + 1
        raise MotionFileError(
            f"{where}: line {i + 6}, column 1: frame numbers must increase "
            f"({frame[i]:g} after {frame[i - 1]:g})"
        )
    if not np.all(np.isfinite(frame)):
        raise MotionFileError(f"{where}: column 1: frame numbers must be finite")
    t = (frame - frame[0]) / rate
    segments = {}
    for j, (seg, _cols) in enumerate(columns.items()):
        xyz = arr[:, 1 + 3 * j : 4 + 3 * j] * scales[seg]
        if np.isnan(xyz).any(axis=1).all():
            raise MotionFileError(
                f"{where}: segment {seg!r}: columns {[c + 1 for c in _cols]} are empty in every row"
            )
        segments[seg] = xyz
    return t, segments


def load_vicon_csv(path: Path, text: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times and keypoints (metres, z up) of a Vicon segment CSV; lost samples stay NaN.

    [`load_motion`][safeshield_env.human.loaders.load_motion] fills them
    (``safeshield_env.human.loaders._common.fill_gaps``) after rejecting glitches.

    Parameters
    ----------
    path : Path
        The file, for messages.
    text : str
        Its contents.

    Returns
    -------
    t : ndarray, shape (T,)
    keypoints : dict of str to ndarray, shape (T, 3)
        Arm keypoints and ``pelvis``, ``neck``, ``head`` where the file has them; a row is NaN
        where any coordinate of the sample is lost.
    """
    where = str(path)
    t, segments = parse_vicon_csv(text, where)
    found = resolve_keypoints(segments)
    require_arms(found, segments, where)
    kps = {kp: segments[src] for kp, src in found.items()}
    if "pelvis" not in kps:
        by_norm = {normalize_name(s): s for s in segments}
        left = next((by_norm[n] for n in ("lefthip", "lhip") if n in by_norm), None)
        right = next((by_norm[n] for n in ("righthip", "rhip") if n in by_norm), None)
        if left and right:
            kps["pelvis"] = 0.5 * (segments[left] + segments[right])
    kps = {k: np.where(np.isnan(a).any(axis=1, keepdims=True), np.nan, a) for k, a in kps.items()}
    top = kps.get("neck", kps.get("head"))
    if top is not None and "pelvis" in kps:
        up = dominant_axis(np.nanmedian(top - kps["pelvis"], axis=0))
        rot = up_to_z(up)
        kps = {k: a @ rot.T for k, a in kps.items()}
    return t, kps
