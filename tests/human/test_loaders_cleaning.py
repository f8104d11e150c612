"""Cleaning of recorded motions: glitch rejection, gap margins, zero-phase low-pass, config."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.envs.config import make_config
from safeshield_env.errors import ConfigError, MotionFileError
from safeshield_env.human.loaders import (
    DEFAULT_CLEANING,
    HumanFilterConfig,
    clean_motion,
    load_motion,
    load_motion_with_report,
)
from safeshield_env.human.loaders.cleaning import (
    clean_keypoints,
    find_glitches,
    lowpass,
    residual_cutoff,
)
from safeshield_env.human.motion import HumanMotion
from safeshield_env.human.stats import motion_stats

FS = 100.0
NO_LOWPASS = HumanFilterConfig(cutoff_hz=None)


def _wrist(n: int = 600, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A smooth reaching-like wrist path at 100 Hz (m): a few slow sinusoids per axis."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    freq = rng.uniform(0.3, 1.5, (3, 3))
    amp = rng.uniform(0.05, 0.15, (3, 3))
    phase = rng.uniform(0, 2 * np.pi, (3, 3))
    x = np.stack(
        [
            sum(amp[i, j] * np.sin(2 * np.pi * freq[i, j] * t + phase[i, j]) for j in range(3))
            for i in range(3)
        ],
        axis=1,
    )
    return t, x + [0.3, -0.2, 1.1]


def _peak_accel(t: np.ndarray, x: np.ndarray) -> float:
    return motion_stats(HumanMotion(t, {"w": x})).keypoints["w"].accel_max


# ------------------------------------------------------------------------------ glitches


def test_synthetic_glitches_are_found_exactly():
    t, truth = _wrist()
    x = truth.copy()
    x[100] += [0.05, 0.0, 0.0]  # one-frame spike, 5 cm
    x[300:315] += [0.0, -0.06, 0.02]  # 15-frame mislabel, 6.3 cm
    bad, jumps = find_glitches(x, 1 / FS, DEFAULT_CLEANING)
    assert np.flatnonzero(bad).tolist() == [100, *range(300, 315)]
    assert jumps == 2


def test_spikes_are_removed_and_the_path_restored():
    t, truth = _wrist()
    x = truth.copy()
    x[100] += [0.05, 0.0, 0.0]
    x[300:315] += [0.0, -0.06, 0.02]
    t2, kps, report = clean_keypoints(t, {"w": x}, NO_LOWPASS, "synthetic")
    assert report.rejected == {"w": 16} and report.glitches == {"w": 2}
    # Filled by monotone cubic interpolation: close to the truth, and the accelerations of
    # the glitch (> 1000 m/s^2) are gone.
    assert np.abs(kps["w"] - truth).max() < 0.01
    assert _peak_accel(t, x) > 1000
    assert _peak_accel(t2, kps["w"]) < 3 * _peak_accel(t, truth)


def test_a_clean_signal_passes_almost_unchanged():
    t, x = _wrist()
    t2, kps, report = clean_keypoints(t, {"w": x}, DEFAULT_CLEANING, "clean")
    assert report.total_rejected == 0 and report.total_trimmed == 0
    np.testing.assert_array_equal(t2, t)
    # Content below 1.5 Hz, cutoff 8 Hz: position within 1 mm, peak acceleration within 5 %.
    assert np.abs(kps["w"] - x).max() < 1e-3
    assert _peak_accel(t, kps["w"]) == pytest.approx(_peak_accel(t, x), rel=0.05)


def test_fast_smooth_motion_is_not_taken_for_a_glitch():
    # A punch-like swing: 0.3 m at 2.5 Hz, peak acceleration 74 m/s^2, speed 4.7 m/s.
    t = np.arange(400) / FS
    x = np.stack([0.3 * np.sin(2 * np.pi * 2.5 * t), 0 * t, 0 * t + 1.2], axis=1)
    bad, jumps = find_glitches(x, 1 / FS, DEFAULT_CLEANING)
    assert jumps == 0 and not bad.any()


def test_permanent_offset_spreads_the_step_only():
    t, x = _wrist()
    x[250:] += [0.06, 0.0, 0.0]  # relabelled for good
    bad, jumps = find_glitches(x, 1 / FS, DEFAULT_CLEANING)
    assert jumps == 1 and np.flatnonzero(bad).tolist() == [249, 250]


def test_glitch_running_into_a_gap_is_rejected_up_to_the_gap():
    t, x = _wrist()
    x[395:400] += [0.0, 0.08, 0.0]  # the marker drifts off ...
    x[400:410] = np.nan  # ... and is lost
    bad, _ = find_glitches(x, 1 / FS, DEFAULT_CLEANING)
    assert np.flatnonzero(bad).tolist() == list(range(395, 400))
    x2 = x.copy()
    x2[410:413] += [0.0, 0.08, 0.0]  # found again at a wrong place first
    bad2, _ = find_glitches(x2, 1 / FS, DEFAULT_CLEANING)
    assert set(range(410, 413)) <= set(np.flatnonzero(bad2))


def test_samples_next_to_a_gap_are_filled_too():
    t, x = _wrist()
    x[200:205] = np.nan
    margin = int(round(DEFAULT_CLEANING.gap_margin_s * FS))
    _, kps, report = clean_keypoints(t, {"w": x}, NO_LOWPASS, "gap")
    assert report.trimmed == {"w": 2 * margin}
    assert not np.isnan(kps["w"]).any()
    off = HumanFilterConfig(cutoff_hz=None, gap_margin_s=0.0)
    assert clean_keypoints(t, {"w": x}, off, "gap")[2].trimmed == {"w": 0}


def test_cleaning_hardly_depends_on_the_frame():
    # The jump test uses norms, the filter is linear; only the per-axis running median and the
    # monotone per-axis fill of the 12 rejected frames (a few mm here) are not.
    t, x = _wrist()
    x[100] += [0.05, 0.0, 0.0]
    x[300:312] += [0.0, 0.06, 0.0]
    c, s = np.cos(0.7), np.sin(0.7)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    _, a, ra = clean_keypoints(t, {"w": x}, DEFAULT_CLEANING, "a")
    _, b, rb = clean_keypoints(t, {"w": x @ rot.T}, DEFAULT_CLEANING, "b")
    assert ra.rejected == rb.rejected == {"w": 13}
    np.testing.assert_allclose(b["w"], a["w"] @ rot.T, atol=5e-3)


# ------------------------------------------------------------------------------- low-pass


@pytest.mark.parametrize("order", [1, 2, 4])
@pytest.mark.parametrize("cutoff", [4.0, 8.0, 20.0])
def test_lowpass_is_minus_3_db_at_the_cutoff_and_zero_phase(order, cutoff):
    t = np.arange(4000) / FS
    x = np.sin(2 * np.pi * cutoff * t)[:, None]
    y = lowpass(x, FS, cutoff, order)[1000:3000, 0]
    ref = x[1000:3000, 0]
    gain = float(y @ ref / (ref @ ref))  # in-phase component: exactly the gain if no lag
    assert gain == pytest.approx(1 / np.sqrt(2), rel=0.01)
    assert np.abs(y - gain * ref).max() < 0.01  # no quadrature (phase) part


def test_cutoff_above_nyquist_names_the_field():
    t, x = _wrist()
    with pytest.raises(MotionFileError, match=r"human_filter\.cutoff_hz.*100 Hz"):
        clean_keypoints(t, {"w": x}, HumanFilterConfig(cutoff_hz=50.0), "f")
    clean_keypoints(t, {"w": x}, HumanFilterConfig(cutoff_hz=45.0), "f")  # below: fine


def test_residual_analysis_finds_a_cutoff_between_signal_and_noise():
    t, x = _wrist(n=1500)
    noisy = x + np.random.default_rng(1).normal(0, 1e-3, x.shape)
    fc, f, r = residual_cutoff(noisy, FS)
    assert 2.0 < fc < 20.0
    assert np.all(np.diff(r) <= 1e-9)  # the residual falls with the cutoff


# --------------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"cutoff_hz": -1.0}, "cutoff_hz"),
        ({"cutoff_hz": float("inf")}, "cutoff_hz"),
        ({"order": 0}, "order"),
        ({"window_s": 0.0}, "window_s"),
        ({"n_sigma": -3.0}, "n_sigma"),
        ({"jump_accel": 0.0}, "jump_accel"),
        ({"max_glitch_s": float("nan")}, "max_glitch_s"),
        ({"return_fraction": 1.0}, "return_fraction"),
        ({"gap_margin_s": -0.01}, "gap_margin_s"),
    ],
)
def test_bad_filter_config_names_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        HumanFilterConfig(**kwargs)


def test_env_config_field():
    assert make_config().human.filter == HumanFilterConfig(outliers=True, cutoff_hz=8.0)
    assert make_config(human_filter=None).human.filter is None
    assert make_config(human_filter=False).human.filter is None
    assert make_config(human_filter=True).human.filter == HumanFilterConfig()
    cfg = make_config(human_filter={"outliers": False, "cutoff_hz": None})
    assert cfg.human.filter == HumanFilterConfig(outliers=False, cutoff_hz=None)
    with pytest.raises(ConfigError, match=r"env\.human\.filter\.cutoff_hz"):
        make_config(human_filter={"cutoff_hz": -2.0})
    with pytest.raises(ConfigError, match=r"human\.filter.*'cutof'"):
        make_config(human_filter={"cutof": 8.0})


# ------------------------------------------------------------------------------- loaders


def _write_vicon(path, t, kps):
    """A minimal Vicon global-segment CSV of the given keypoints (mm)."""
    segs = {
        "hip": "pelvis", "collar": "neck", "head": "head",
        "left_shoulder": "left_shoulder", "left_elbow": "left_elbow", "left_hand": "left_wrist",
        "right_shoulder": "right_shoulder", "right_elbow": "right_elbow",
        "right_hand": "right_wrist",
    }  # fmt: skip
    names, labels, units = ["", ""], ["Frame", "Sub Frame"], ["", ""]
    for seg in segs:
        names += [f"Global Angle {seg}:{seg}"] + [""] * 5
        labels += ["RX", "RY", "RZ", "TX", "TY", "TZ"]
        units += ["rad"] * 3 + ["mm"] * 3
    rows = [["Objects"], ["100"], names, labels, units]
    for i in range(t.size):
        row = [str(i + 1), "0"]
        for kp in segs.values():
            row += ["0", "0", "0"] + [f"{1000 * v:.4f}" for v in kps[kp][i]]
        rows.append(row)
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    return path


def _person(n: int = 400) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t, w = _wrist(n)
    base = {
        "pelvis": (0.0, 0.0, 0.95), "neck": (0.0, 0.0, 1.45), "head": (0.03, 0.0, 1.62),
        "left_shoulder": (0.0, 0.18, 1.42), "left_elbow": (0.02, 0.2, 1.14),
        "left_wrist": (0.2, 0.2, 0.97), "right_shoulder": (0.0, -0.18, 1.42),
        "right_elbow": (0.05, -0.2, 1.14),
    }  # fmt: skip
    kps = {k: np.tile(v, (n, 1)) for k, v in base.items()}
    kps["right_wrist"] = w - w[0] + [0.3, -0.2, 1.0]
    return t, kps


def test_vicon_files_are_cleaned_by_default_and_not_with_none(tmp_path):
    t, kps = _person()
    kps["right_wrist"][150:160] += [0.0, 0.06, 0.0]
    path = _write_vicon(tmp_path / "glitch.csv", t, kps)
    cleaned, report = load_motion_with_report(path)
    assert report is not None and report.rejected["right_wrist"] == 10
    raw = load_motion(path, cleaning=None)
    assert motion_stats(raw).keypoints["right_wrist"].accel_max > 1000
    t0, w0 = _person()
    truth = _peak_accel(t0, w0["right_wrist"])
    assert motion_stats(cleaned).keypoints["right_wrist"].accel_max < 1.5 * truth
    assert load_motion_with_report(path, cleaning=None)[1] is None
    # The file cache keys on the cleaning: the default load still gives the cleaned motion.
    np.testing.assert_array_equal(load_motion(path).keypoints["right_wrist"],
                                  cleaned.keypoints["right_wrist"])  # fmt: skip


def test_deepmimic_and_npz_are_never_cleaned(tmp_path):
    a = load_motion("deepmimic:punch")
    b = load_motion("deepmimic:punch", cleaning=None)
    for k in a.keypoints:
        np.testing.assert_array_equal(a.keypoints[k], b.keypoints[k])
    t, x = _wrist()
    x[100] += [0.05, 0.0, 0.0]
    np.savez(tmp_path / "m.npz", t=t, wrist=x, elbow=x, shoulder=x)
    m = load_motion(tmp_path / "m.npz")
    np.testing.assert_array_equal(m.keypoints["wrist"], x)
    cleaned, report = clean_motion(m, DEFAULT_CLEANING)  # on request it is
    assert report.rejected["wrist"] == 1 and cleaned.keypoints["wrist"][100, 0] < x[100, 0]


@pytest.mark.parametrize("name", ["CollaborativeHammering_0.csv", "HumanRobotHandover_0.csv"])
def test_shared_vicon_glitches_are_gone(shared_data, name):
    path = shared_data / "mocap" / "vicon_csv" / name
    raw = motion_stats(load_motion(path, cleaning=None))
    motion, report = load_motion_with_report(path)
    clean = motion_stats(motion)
    assert report.total_rejected > 0
    worst_raw = max(k.accel_max for k in raw.keypoints.values())
    worst = max(k.accel_max for k in clean.keypoints.values())
    assert worst_raw > 500  # the marker glitches
    assert worst < 50  # a person handing over or holding a workpiece
    for n, k in clean.keypoints.items():  # nothing gets faster by cleaning
        assert k.speed_max <= raw.keypoints[n].speed_max + 1e-9, n
