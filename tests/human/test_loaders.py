"""Motion loaders: DeepMimic clips, Vicon CSV, BVH, npz; real shared data and tiny written files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeshield_env.errors import MotionFileError
from safeshield_env.human import DEEPMIMIC_CLIPS, HumanMotion, HumanPlacement, load_motion, place
from safeshield_env.human.loaders import deepmimic
from tests.conftest import SHARED_DATA

SHARED = SHARED_DATA / "mocap"  # honours $SAFESHIELD_SHARED_DATA (tests/conftest.py)
VICON = sorted((SHARED / "vicon_csv").glob("*.csv"))
BVH = sorted((SHARED / "bvh").glob("*.bvh"))
EMITTED = {
    "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist",
    "pelvis", "neck", "head",
}  # fmt: skip
# Clips that do not start standing (no first-frame height estimate).
LYING = {"crawl", "getup_facedown", "getup_faceup"}


def _seg(m: HumanMotion, a: str, b: str) -> float:
    return float(np.median(np.linalg.norm(m.keypoints[a] - m.keypoints[b], axis=1)))


def _check_human_frame(m: HumanMotion) -> None:
    """Canonical frame: pelvis over the origin at frame 0, left shoulder to the +y side."""
    kp = m.keypoints
    assert set(kp) == EMITTED
    np.testing.assert_allclose(kp["pelvis"][0, :2], 0.0, atol=1e-9)
    lr = kp["left_shoulder"][0] - kp["right_shoulder"][0]
    assert lr[1] > 0.15 and abs(lr[0]) < 1e-9  # facing +x: left is +y


def _check_anatomy(m: HumanMotion, standing: bool = True, both_arms: bool = True) -> None:
    """Plausible adult: head height (frame 0) + ~0.1 m of skull in [1.4, 2.0], arm segments."""
    if standing:
        assert 1.4 <= m.keypoints["head"][0, 2] + 0.1 <= 2.0
    sides = ("left", "right") if both_arms else ("right",)
    for s in sides:
        assert 0.2 <= _seg(m, f"{s}_shoulder", f"{s}_elbow") <= 0.4
        assert 0.2 <= _seg(m, f"{s}_elbow", f"{s}_wrist") <= 0.35


def _flexion_handedness(m: HumanMotion) -> float:
    """Fraction of bent-elbow frames whose flexion axis points to the person's right.

    For any real arm the axis (upper arm x forearm) points to the person's right; an axis swap
    that mirrors the data (y-up -> z-up done as a swap) or swapped left/right labels flip it.
    """
    kp = m.keypoints
    lr = kp["left_shoulder"] - kp["right_shoulder"]
    votes = []
    for s in ("left", "right"):
        u = kp[f"{s}_elbow"] - kp[f"{s}_shoulder"]
        f = kp[f"{s}_wrist"] - kp[f"{s}_elbow"]
        cos = np.sum(u * f, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(f, axis=1)
        bent = cos < np.cos(np.radians(30))
        votes.append(np.sum(-np.cross(u, f) * lr, axis=1)[bent] > 0)
    return float(np.mean(np.concatenate(votes)))


# --------------------------------------------------------------------------------- deepmimic


@pytest.mark.parametrize("clip", DEEPMIMIC_CLIPS)
def test_deepmimic_clip_loads_in_human_frame(clip):
    m = load_motion(f"deepmimic:{clip}")
    _check_human_frame(m)
    _check_anatomy(m, standing=clip not in LYING)
    assert m.source == f"deepmimic:{clip}"
    assert m.t[0] == 0.0 and m.duration > 0.5
    # Rigid forward kinematics at URDF scale 0.25: constant segment lengths.
    ua = np.linalg.norm(m.keypoints["right_elbow"] - m.keypoints["right_shoulder"], axis=1)
    np.testing.assert_allclose(ua, 0.25 * 1.099152, atol=1e-4)
    # Floor of the clip data (y = 0) is z = 0: nothing far below it, lying clips near it.
    zmin = min(a[:, 2].min() for a in m.keypoints.values())
    assert zmin > -0.1
    if clip in LYING:
        assert m.keypoints["pelvis"][0, 2] < 0.3


def test_deepmimic_fk_matches_urdf_geometry():
    # Identity pose: joint positions are the URDF joint origins times 0.25 (y up).
    frame = np.zeros(44)
    frame[0] = 0.1
    frame[1:4] = [0.0, 0.9, 0.0]
    for i in (4, 8, 12, 16, 21, 25, 30, 35, 39):
        frame[i] = 1.0  # w of each quaternion
    frames = np.stack([frame, frame])
    frames[1, 29] = np.pi / 2  # right elbow bent 90 deg in frame 1
    kp = deepmimic.forward_kinematics(frames)
    s = deepmimic.URDF_SCALE
    root = np.array([0.0, 0.9, 0.0])
    chest = root + s * np.array([0.0, 0.944604, 0.0])
    np.testing.assert_allclose(kp["pelvis"][0], root, atol=1e-6)
    np.testing.assert_allclose(kp["neck"][0], chest + s * np.array([0, 0.895576, 0]), atol=1e-6)
    r_sh = chest + s * np.array([-0.0962, 0.974, 0.73244])
    np.testing.assert_allclose(kp["right_shoulder"][0], r_sh, atol=1e-6)
    np.testing.assert_allclose(
        kp["right_elbow"][0], r_sh + s * np.array([0, -1.099152, 0]), atol=1e-6
    )
    np.testing.assert_allclose(
        kp["right_wrist"][0], r_sh + s * np.array([0, -1.099152 - 1.035788, 0]), atol=1e-6
    )
    np.testing.assert_allclose(kp["left_shoulder"][0] * [1, 1, -1], r_sh, atol=1e-6)
    # Index 29 drives the right elbow only: the right wrist swings, keeping the forearm length.
    moved = {k: not np.allclose(a[0], a[1]) for k, a in kp.items()}
    assert moved == {k: k == "right_wrist" for k in kp}
    fa = np.linalg.norm(kp["right_wrist"][1] - kp["right_elbow"][1])
    assert fa == pytest.approx(s * 1.035788, abs=1e-6)


def test_deepmimic_walk_travels_forward():
    # Facing from the shoulders and travel direction agree: the walker goes along +x.
    m = load_motion("deepmimic:walk")
    d = m.keypoints["pelvis"][-1] - m.keypoints["pelvis"][0]
    assert d[0] > 0.5 and abs(d[1]) < 0.2 * d[0]


def test_deepmimic_unknown_clip_lists_available():
    with pytest.raises(MotionFileError, match=r"deepmimic:moonwalk.*'walk'"):
        load_motion("deepmimic:moonwalk")


def test_deepmimic_cached_and_independent():
    a = load_motion("deepmimic:kick")
    a.keypoints["right_wrist"][:] = 0.0
    hits = deepmimic._load_cached.cache_info().hits
    b = load_motion("deepmimic:kick")
    # the second load is served from the cache (no forward kinematics), as a fresh copy
    assert deepmimic._load_cached.cache_info().hits == hits + 1
    assert not np.allclose(b.keypoints["right_wrist"], 0.0)


def test_elbow_flexion_handedness_deepmimic():
    ms = [load_motion(f"deepmimic:{c}") for c in ("walk", "kick", "punch", "jump", "crawl")]
    assert np.mean([_flexion_handedness(m) for m in ms]) > 0.85


def test_place_renames_tracked_arm():
    m = load_motion("deepmimic:punch")
    w = place(m, HumanPlacement(offset=(1.0, 0.0, 0.0), yaw_deg=180.0, arm="left"))
    np.testing.assert_allclose(w.keypoints["wrist"][0, 2], m.keypoints["left_wrist"][0, 2])
    assert {"shoulder", "elbow", "wrist", "other_wrist"} <= set(w.keypoints)


# ------------------------------------------------------------------------- real shared data


@pytest.mark.skipif(not VICON, reason=f"no Vicon CSV under {SHARED}")
@pytest.mark.parametrize("path", VICON, ids=lambda p: p.name)
def test_vicon_shared_files(path):
    m = load_motion(path)
    _check_human_frame(m)
    # CollaborativeHammering's left arm segments are poorly fitted (upper arm 0.17-0.34 m);
    # the tracked (right) arm and the mean of both must be plausible.
    _check_anatomy(m, both_arms=False)
    ua = np.mean([_seg(m, f"{s}_shoulder", f"{s}_elbow") for s in ("left", "right")])
    assert 0.2 <= ua <= 0.4
    np.testing.assert_allclose(np.diff(m.t), 0.01, atol=1e-9)  # 100 Hz
    assert m.duration > 10.0
    # The up axis is right: the head stays well above the pelvis throughout.
    assert np.all(m.keypoints["head"][:, 2] - m.keypoints["pelvis"][:, 2] > 0.5)
    assert _flexion_handedness(m) > 0.8
    # Gaps (2.6 s of the hammering left hand) are filled without tearing the forearm.
    fa = np.linalg.norm(m.keypoints["left_wrist"] - m.keypoints["left_elbow"], axis=1)
    assert fa.min() > 0.15 and fa.max() < 0.4


@pytest.mark.skipif(not BVH, reason=f"no BVH under {SHARED}")
@pytest.mark.parametrize("path", BVH, ids=lambda p: p.name)
def test_bvh_shared_files(path):
    m = load_motion(path)
    _check_human_frame(m)
    _check_anatomy(m)
    np.testing.assert_allclose(np.diff(m.t), 1 / 120, rtol=1e-3)
    # Floor from the toe end sites: a standing pelvis 0.75-1.05 m up.
    assert 0.75 < m.keypoints["pelvis"][0, 2] < 1.05
    assert _flexion_handedness(m) > 0.9
    # The T-pose frame and its blend were dropped: no jump at the start.
    early = HumanMotion(m.t[:24], {"w": m.keypoints["right_wrist"][:24]})
    assert early.max_acceleration()["w"] < 60.0


# --------------------------------------------------------------------------- tiny Vicon CSV
# Parser tests that compare exact positions load with cleaning=None (the glitch rejection and
# low-pass have their own tests, tests/human/test_loaders_cleaning.py).

VICON_SEGMENTS = {
    "collar": "neck",
    "head": "head",
    "left_shoulder": "left_shoulder",
    "left_elbow": "left_elbow",
    "left_hand": "left_wrist",
    "right_shoulder": "right_shoulder",
    "right_elbow": "right_elbow",
    "right_hand": "right_wrist",
    "hip": "pelvis",
}


def _person(n: int = 50, rate: float = 100.0) -> dict[str, np.ndarray]:
    """A person in the human frame (facing +x, pelvis at (0, 0, 0.95) at t = 0), waving."""
    t = np.arange(n) / rate
    base = {
        "pelvis": (0.0, 0.0, 0.95),
        "neck": (0.0, 0.0, 1.45),
        "head": (0.03, 0.0, 1.62),
        "left_shoulder": (0.0, 0.18, 1.42),
        "left_elbow": (0.02, 0.2, 1.14),
        "left_wrist": (0.2, 0.2, 0.97),
        "right_shoulder": (0.0, -0.18, 1.42),
        "right_elbow": (0.05, -0.2, 1.14),
    }
    out = {k: np.tile(v, (n, 1)) for k, v in base.items()}
    ang = 0.8 * np.sin(2 * np.pi * 0.7 * t)
    out["right_wrist"] = out["right_elbow"] + 0.26 * np.stack(
        [np.cos(ang), np.zeros(n), np.sin(ang)], axis=1
    )
    drift = np.stack([0.2 * t, 0.1 * t, 0 * t], axis=1)  # the person steps sideways
    return {k: v + drift for k, v in out.items()}


def _to_file_frame(kp: dict[str, np.ndarray], yaw_deg: float, offset, up: str = "z"):
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    out = {k: v @ rot.T + offset for k, v in kp.items()}
    if up == "y":  # (x, y, z)_z-up -> y-up file: x, z, -y
        out = {k: np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1) for k, v in out.items()}
    return out


def _vicon_rows(kp_file: dict[str, np.ndarray], rate=100.0, unit="mm", segments=None):
    segments = segments or VICON_SEGMENTS
    scale = {"mm": 1000.0, "m": 1.0}[unit]
    names, labels, units = ["", ""], ["Frame", "Sub Frame"], ["", ""]
    for seg in segments:
        names += [f"Global Angle {seg}:{seg}"] + [""] * 5
        labels += ["RX", "RY", "RZ", "TX", "TY", "TZ"]
        units += ["rad"] * 3 + [unit] * 3
    rows = [["Objects"], [f"{rate:g}"], names, labels, units]
    n = len(next(iter(kp_file.values())))
    for i in range(n):
        row = [str(i + 1), "0"]
        for kp in segments.values():
            row += ["0.1", "0.2", "0.3"] + [f"{x * scale:.6f}" for x in kp_file[kp][i]]
        rows.append(row)
    return rows


def _write_csv(path: Path, rows) -> Path:
    path.write_text("\ufeff" + "\n".join(",".join(r) for r in rows) + "\n")
    return path


def _col(segment: str, axis: str, segments=None) -> int:
    return 2 + 6 * list(segments or VICON_SEGMENTS).index(segment) + 3 + "xyz".index(axis)


def test_vicon_tiny_roundtrip_to_human_frame(tmp_path):
    truth = _person()
    rows = _vicon_rows(_to_file_frame(truth, yaw_deg=-90.0, offset=(0.4, -0.9, -0.7)))
    m = load_motion(_write_csv(tmp_path / "a.csv", rows), cleaning=None)
    assert set(m.keypoints) == EMITTED
    np.testing.assert_allclose(m.t, np.arange(50) / 100.0)
    for k, v in truth.items():
        np.testing.assert_allclose(m.keypoints[k], v, atol=1e-6, err_msg=k)


def test_vicon_metres_and_y_up_give_the_same_motion(tmp_path):
    truth = _person()
    mm = load_motion(_write_csv(tmp_path / "mm.csv", _vicon_rows(_to_file_frame(truth, 30, 0))))
    rows = _vicon_rows(_to_file_frame(truth, 30, 0, up="y"), unit="m")
    m = load_motion(_write_csv(tmp_path / "m.csv", rows))
    for k in truth:
        np.testing.assert_allclose(m.keypoints[k], mm.keypoints[k], atol=1e-6, err_msg=k)


def test_vicon_left_right_hips_give_pelvis(tmp_path):
    truth = _person()
    f = _to_file_frame(truth, 0, 0)
    f["lhip"] = f["pelvis"] + [0, 0.1, 0]
    f["rhip"] = f["pelvis"] - [0, 0.1, 0]
    segs = {k: v for k, v in VICON_SEGMENTS.items() if v != "pelvis"}
    segs |= {"left_hip": "lhip", "right_hip": "rhip"}
    m = load_motion(_write_csv(tmp_path / "h.csv", _vicon_rows(f, segments=segs)), cleaning=None)
    np.testing.assert_allclose(m.keypoints["pelvis"], truth["pelvis"], atol=1e-6)


def test_vicon_gaps_interpolated(tmp_path):
    truth = _person(n=80)
    bob = 0.08 * np.sin(2 * np.pi * 1.5 * np.arange(80) / 100.0)  # the person bobs up and down
    truth = {k: v + np.stack([0 * bob, 0 * bob, bob], axis=1) for k, v in truth.items()}
    rows = _vicon_rows(_to_file_frame(truth, 0, 0))
    # The left hand is lost for 0.4 s while the body moves: filled relative to the elbow it
    # stays exact (an absolute interpolation would be off by ~6 cm). The hip is lost at the
    # start (those frames go) and mid-clip (interpolated).
    for i in range(20, 60):
        for a in "xyz":
            rows[5 + i][_col("left_hand", a)] = ""
    for i in (0, 1, 50):
        rows[5 + i][_col("hip", "z")] = ""
    m = load_motion(_write_csv(tmp_path / "g.csv", rows), cleaning=None)
    assert m.t.size == 78
    np.testing.assert_allclose(m.t, np.arange(2, 80) / 100.0)
    shift = truth["pelvis"][2] - [0, 0, 0.95]  # canonical origin is now frame 2's pelvis
    kp = m.keypoints
    np.testing.assert_allclose(kp["left_wrist"], truth["left_wrist"][2:] - shift, atol=1e-6)
    np.testing.assert_allclose(m.keypoints["pelvis"], truth["pelvis"][2:] - shift, atol=2e-3)


def _bad_csv(tmp_path, mutate, name="bad.csv"):
    rows = _vicon_rows(_to_file_frame(_person(n=20), 0, 0))
    rows = mutate(rows) or rows
    path = _write_csv(tmp_path / name, rows)
    with pytest.raises(MotionFileError) as err:
        load_motion(path)
    assert name in str(err.value)
    return str(err.value)


def test_vicon_bad_inputs(tmp_path):
    def empty_column(rows):
        for r in rows[5:]:
            r[_col("left_elbow", "y")] = ""

    assert "left_elbow" in _bad_csv(tmp_path, empty_column)

    def truncated_row(rows):
        rows[-1] = rows[-1][:20]

    assert "line 25" in _bad_csv(tmp_path, truncated_row)
    assert "before the data" in _bad_csv(tmp_path, lambda rows: rows[:4])

    def no_translation(rows):
        rows[3][_col("head", "x")] = "QX"

    msg = _bad_csv(tmp_path, no_translation)
    assert "line 4" in msg and "'head'" in msg

    def text_cell(rows):
        rows[9][_col("right_hand", "z")] = "oops"

    msg = _bad_csv(tmp_path, text_cell)
    assert f"line 10, column {_col('right_hand', 'z') + 1}" in msg and "oops" in msg

    def bad_rate(rows):
        rows[1] = ["fast"]

    assert "line 2" in _bad_csv(tmp_path, bad_rate)

    def repeated_frame(rows):
        rows[8][0] = rows[7][0]

    assert "line 9" in _bad_csv(tmp_path, repeated_frame)

    def bad_unit(rows):
        rows[4] = [u.replace("mm", "furlong") for u in rows[4]]

    assert "line 5" in _bad_csv(tmp_path, bad_unit)

    def no_hand(rows):
        rows[2] = [c.replace("left_hand", "left_paw") for c in rows[2]]

    assert "left_wrist" in _bad_csv(tmp_path, no_hand)

    def mostly_missing(rows):
        for r in rows[5:18]:
            r[_col("head", "x")] = ""

    assert "'head'" in _bad_csv(tmp_path, mostly_missing)


# ------------------------------------------------------------------------------- tiny BVH

_ZXY = "Zrotation Xrotation Yrotation"


def _bvh_text(frames: list[list[float]] | None = None, arm_order: str = _ZXY, unit=1.0,
              drop_joint: str | None = None) -> str:  # fmt: skip
    """A small CMU-style skeleton (cm, y up, facing +z, left = +x); LeftShoulder is the clavicle.

    ``frames`` give (root position, then per joint its 3 rotations in channel order); default:
    two rest frames with the hips 95 cm up, feet (end sites) on the floor.
    """

    def j(name, off, children="", end=None):
        if name == drop_joint:
            return ""
        o = " ".join(f"{v * unit:g}" for v in off)
        es = f"End Site {{ OFFSET {' '.join(f'{v * unit:g}' for v in end)} }}" if end else ""
        order = arm_order if name in ("LeftArm", "RightArm") else _ZXY
        return f"JOINT {name}\n{{\nOFFSET {o}\nCHANNELS 3 {order}\n{children}{es}\n}}\n"

    def arm(side, sgn):
        hand = j(f"{side}Hand", (sgn * 25, 0, 0), end=(sgn * 8, 0, 0))
        fore = j(f"{side}ForeArm", (sgn * 28, 0, 0), hand)
        return j(f"{side}Shoulder", (sgn * 3, 28, 0), j(f"{side}Arm", (sgn * 15, 0, 0), fore))

    def leg(side, sgn):
        foot = j(f"{side}Foot", (0, -40, 0), end=(0, -8, 12))
        return j(f"{side}UpLeg", (sgn * 10, -5, 0), j(f"{side}Leg", (0, -42, 0), foot))

    head = j("Neck", (0, 30, 0), j("Head", (0, 10, 0), end=(0, 15, 0)))
    spine = j("Spine", (0, 20, 0), head + arm("Left", 1) + arm("Right", -1))
    body = spine + leg("Left", 1) + leg("Right", -1)
    text = (
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\n"
        f"CHANNELS 6 Xposition Yposition Zposition {_ZXY}\n{body}}}\n"
    )
    n_ch = 6 + 3 * (text.count("JOINT"))
    if frames is None:
        frames = [[0.0, 95.0 * unit, 0.0] + [0.0] * (n_ch - 3)] * 2
    lines = [" ".join(f"{v:g}" for v in f) for f in frames]
    return text + f"MOTION\nFrames: {len(frames)}\nFrame Time: 0.008333\n" + "\n".join(lines) + "\n"


def _joint_col(text: str, name: str) -> int:
    """First motion column of joint ``name`` in a text made by :func:`_bvh_text`."""
    names = [w.split()[1] for w in text.splitlines() if w.startswith(("ROOT", "JOINT"))]
    return 6 + 3 * (names.index(name) - 1)


def _write(tmp_path: Path, text: str, name="s.bvh") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bvh_rest_pose_geometry_units_and_axes(tmp_path):
    m = load_motion(_write(tmp_path, _bvh_text()))
    kp = {k: v[0] for k, v in m.keypoints.items()}
    # cm -> m, y up -> z up, facing +x; the floor is the toe end sites (95 cm below the hips).
    np.testing.assert_allclose(kp["pelvis"], [0, 0, 0.95], atol=1e-9)
    np.testing.assert_allclose(kp["left_shoulder"], [0, 0.18, 1.43], atol=1e-9)  # LeftArm
    np.testing.assert_allclose(kp["left_elbow"], [0, 0.46, 1.43], atol=1e-9)
    np.testing.assert_allclose(kp["right_wrist"], [0, -0.71, 1.43], atol=1e-9)
    np.testing.assert_allclose(kp["head"], [0, 0, 1.55], atol=1e-9)
    # The same skeleton in metres gives the same motion.
    m2 = load_motion(_write(tmp_path, _bvh_text(unit=0.01), "metres.bvh"))
    for k in m.keypoints:
        np.testing.assert_allclose(m2.keypoints[k], m.keypoints[k], atol=1e-9)


@pytest.mark.parametrize(
    "order, direction",
    [(_ZXY, [0, 0, 1]), ("Xrotation Yrotation Zrotation", [1, 0, 0])],
)
def test_bvh_euler_order_follows_channels_line(tmp_path, order, direction):
    # Z = 90 and X = 90 (values given in channel order). ZXY: Rz Rx -> the arm points up;
    # XYZ: Rx Rz -> the arm points forward (+z in the file, +x in the human frame).
    text = _bvh_text(arm_order=order)
    col = _joint_col(text, "LeftArm")
    frame = [0.0, 95.0, 0.0] + [0.0] * (6 + 3 * 17 - 3)
    vals = {"Z": 90.0, "X": 90.0, "Y": 0.0}
    for k, ch in enumerate(order.split()):
        frame[col + k] = vals[ch[0]]
    m = load_motion(_write(tmp_path, _bvh_text([frame, frame], arm_order=order)))
    d = m.keypoints["left_elbow"][0] - m.keypoints["left_shoulder"][0]
    np.testing.assert_allclose(d, 0.28 * np.array(direction), atol=1e-9)


def test_bvh_drops_t_pose_lead_in(tmp_path):
    text = _bvh_text()
    col = _joint_col(text, "LeftArm")
    n_ch = 6 + 3 * 17
    frames = []
    for k in range(40):
        f = [0.0, 95.0, 0.0] + [0.0] * (n_ch - 3)
        if k > 0:  # frame 0: T-pose; then the arm hangs down, moving slowly
            f[col] = -80.0 + 0.1 * k
        frames.append(f)
    m = load_motion(_write(tmp_path, _bvh_text(frames)), cleaning=None)
    assert m.t.size == 40 - 7  # the rest frame, the first ordinary step and 0.05 s of settling
    d = m.keypoints["left_elbow"][0] - m.keypoints["left_shoulder"][0]
    ang = np.degrees(np.arctan2(d[2], d[1]))
    assert ang == pytest.approx(-80.0 + 0.1 * 7, abs=1e-6)


def _bad_bvh(tmp_path, text, name="bad.bvh") -> str:
    with pytest.raises(MotionFileError) as err:
        load_motion(_write(tmp_path, text, name))
    assert name in str(err.value)
    return str(err.value)


def test_bvh_bad_inputs(tmp_path):
    good = _bvh_text()
    lines = good.splitlines()
    motion_line = lines.index("MOTION") + 1  # 1-based
    assert "no MOTION" in _bad_bvh(tmp_path, good.split("MOTION")[0])
    # A frame line with a missing value: the message names its line.
    short = lines[:]
    short[motion_line + 2] = short[motion_line + 2].rsplit(" ", 1)[0]
    assert f"line {motion_line + 3}" in _bad_bvh(tmp_path, "\n".join(short))
    # Fewer frame lines than declared (truncated file).
    assert "truncated" in _bad_bvh(tmp_path, "\n".join(lines[:-1]))
    # Non-numeric value.
    txt = lines[:]
    txt[motion_line + 3] = txt[motion_line + 3].replace("95", "x95", 1)
    assert f"line {motion_line + 4}" in _bad_bvh(tmp_path, "\n".join(txt))
    # Missing joints: no forearm means no elbow.
    msg = _bad_bvh(tmp_path, _bvh_text(drop_joint="LeftForeArm"))
    assert "left_elbow" in msg and "hierarchy (lines 1-" in msg
    # Hierarchy errors.
    bad_ch = good.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation", 1)
    assert "Wrotation" in _bad_bvh(tmp_path, bad_ch)
    assert "HIERARCHY" in _bad_bvh(tmp_path, good.replace("HIERARCHY", "HIERARCHIE"))
    no_brace = good.replace("}\nMOTION", "MOTION")
    assert "line" in _bad_bvh(tmp_path, no_brace)
    bad_dt = good.replace("Frame Time: 0.008333", "Frame Time: 0")
    assert f"line {motion_line + 2}" in _bad_bvh(tmp_path, bad_dt)
    bad_offset = good.replace("OFFSET 0 20 0", "OFFSET 0 twenty 0")
    assert "twenty" in _bad_bvh(tmp_path, bad_offset)


# ------------------------------------------------------------------------------------- npz


def test_npz_taken_as_world_coordinates(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    wrist = np.stack([0.5 + 0.1 * t, -0.3 + 0 * t, 1.0 + 0 * t], axis=1)
    p = tmp_path / "h.npz"
    np.savez(p, t=t, wrist=wrist, elbow=wrist - [0.25, 0, 0], shoulder=wrist - [0.5, 0, 0])
    m = load_motion(p)
    np.testing.assert_array_equal(m.t, t)
    np.testing.assert_array_equal(m.keypoints["wrist"], wrist)
    assert place(m, None) is m


def test_npz_bad_inputs(tmp_path):
    t = np.linspace(0.0, 1.0, 5)
    cases = {
        "no_t.npz": ({"wrist": np.zeros((5, 3))}, "'t'"),
        "shape.npz": ({"t": t, "wrist": np.zeros((5, 2))}, "'wrist'"),
        "rows.npz": ({"t": t, "elbow": np.zeros((4, 3))}, "'elbow'"),
        "t2d.npz": ({"t": t[:, None], "wrist": np.zeros((5, 3))}, "'t'"),
        "text.npz": ({"t": t, "wrist": np.full((5, 3), "a")}, "'wrist'"),
        "order.npz": ({"t": t[::-1], "wrist": np.zeros((5, 3))}, "'t'"),
        "nan.npz": ({"t": t, "wrist": np.full((5, 3), np.nan)}, "'wrist'"),
        "only_t.npz": ({"t": t}, "no keypoint"),
    }
    for name, (arrays, field) in cases.items():
        p = tmp_path / name
        np.savez(p, **arrays)
        with pytest.raises(MotionFileError) as err:
            load_motion(p)
        assert name in str(err.value) and field in str(err.value), name
    p = tmp_path / "pickled.npz"
    np.savez(p, t=t, wrist=np.array([object()] * 5))
    with pytest.raises(MotionFileError, match="pickled.npz"):
        load_motion(p)
    p = tmp_path / "garbage.npz"
    p.write_bytes(b"not a zip file at all")
    with pytest.raises(MotionFileError, match="garbage.npz"):
        load_motion(p)


# ------------------------------------------------------------------------------- dispatch


def test_paths_and_suffixes(tmp_path):
    with pytest.raises(MotionFileError, match="nowhere.bvh.*does not exist"):
        load_motion(tmp_path / "nowhere.bvh")
    with pytest.raises(MotionFileError, match=r"motion.txt.*\.csv"):
        load_motion(tmp_path / "motion.txt")
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(MotionFileError, match="dir.csv"):
        load_motion(tmp_path / "dir.csv")
    p = tmp_path / "latin1.csv"
    p.write_bytes(b"Objects\n100\n\xff\xfe\n")
    with pytest.raises(MotionFileError, match="latin1.csv.*UTF-8"):
        load_motion(str(p))


def test_file_cache_follows_content(tmp_path):
    p = _write(tmp_path, _bvh_text())
    a = load_motion(p)
    a.keypoints["pelvis"][:] = 7.0  # callers get copies, not the cache
    assert load_motion(p).keypoints["pelvis"][0, 2] == pytest.approx(0.95)
    text = _bvh_text()
    col = _joint_col(text, "LeftArm")
    frame = [0.0, 95.0, 0.0] + [0.0] * (6 + 3 * 17 - 3)
    frame[col] = 90.0  # arm up: the edited file must be re-parsed
    p.write_text(_bvh_text([frame, frame]))
    up = load_motion(p).keypoints
    assert up["left_elbow"][0, 2] == pytest.approx(1.43 + 0.28)
