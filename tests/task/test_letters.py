"""Letter demonstrations: generator, loader of 2-D handwriting files, reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeshield_env.config import from_mapping
from safeshield_env.errors import ConfigError, DemoDataError
from safeshield_env.task.letters import (
    DT,
    LETTERS,
    PAPER_COUNTS,
    Demos,
    LetterTaskConfig,
    generate_demos,
    load_demo_file,
    reference,
)

#: The shared handwriting file, relative to the shared data folder.
PBDLIB = ("letters", "pbdlib_2Dletters_SMC.npz")


def _speed(d: np.ndarray) -> np.ndarray:
    return np.linalg.norm(d[:, 3:], axis=1)


def _nearest(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest sample of a (densely sampled) path."""
    return np.min(np.linalg.norm(points[:, None, :] - path[None, :, :], axis=2), axis=1)


@pytest.fixture(scope="module")
def demo_sets() -> dict[str, Demos]:
    return {letter: generate_demos(letter, seed=0) for letter in LETTERS}


# --- generator -------------------------------------------------------------------------------


@pytest.mark.parametrize("letter", LETTERS)
def test_counts_shapes_and_flags(demo_sets, letter):
    demos = demo_sets[letter]
    n_full, n_partial = PAPER_COUNTS[letter]
    assert isinstance(demos, list) and len(demos) == n_full + n_partial
    assert demos.is_full == (True,) * n_full + (False,) * n_partial
    assert len(demos.full) == n_full and len(demos.partial) == n_partial
    assert demos.letter == letter and demos.dt == DT
    for d in demos:
        assert d.ndim == 2 and d.shape[1] == 6 and d.shape[0] > 30
        assert np.all(np.isfinite(d))


@pytest.mark.parametrize("letter", LETTERS)
def test_full_demos_start_and_end_at_rest_partial_ones_do_not(demo_sets, letter):
    demos = demo_sets[letter]
    for d in demos.full:
        assert _speed(d)[0] == 0.0 and _speed(d)[-1] == 0.0
        # C2 at the ends too: the speed grows from rest gradually, no jump in acceleration.
        assert _speed(d)[1] < 0.02 and _speed(d)[-2] < 0.02
    for d in demos.partial:
        # A slice of a drawing: it starts part-way or ends early, i.e. while moving (a cut can
        # fall near a corner of M, where the pen is slow but not at rest).
        assert max(_speed(d)[0], _speed(d)[-1]) > 0.01


@pytest.mark.parametrize("letter", LETTERS)
def test_speeds_are_realistic_drawing_speeds(demo_sets, letter):
    for d in demo_sets[letter].full:
        s = _speed(d)
        moving = s[len(s) // 10 : -len(s) // 10]  # without the start-up and slow-down
        assert 0.1 <= np.median(moving) <= 0.5
        assert 0.15 <= s.mean() <= 0.4
        assert s.max() < 0.6


@pytest.mark.parametrize("letter", LETTERS)
def test_velocity_is_the_derivative_of_position_and_path_is_c2(demo_sets, letter):
    for d in demo_sets[letter]:
        # Trapezoidal rule: x_{k+1} - x_k = dt (v_k + v_{k+1}) / 2 up to O(jerk dt^3).
        fd = np.diff(d[:, :3], axis=0) / DT
        mid = 0.5 * (d[1:, 3:] + d[:-1, 3:])
        assert np.abs(fd - mid).max() < 0.01
        acc = np.diff(d[:, 3:], axis=0) / DT
        assert np.linalg.norm(acc, axis=1).max() < 10.0  # m/s^2: a hand at M's corners
    # C2: the acceleration change between samples shrinks with the sample period (a jump in
    # acceleration would not). Same seed, same drawing, 4x finer sampling.
    fine = generate_demos(letter, LetterTaskConfig(dt=DT / 4), seed=0)
    for coarse_d, fine_d in zip(demo_sets[letter].full, fine.full):
        jump = [
            np.abs(np.diff(np.diff(x[:, 3:], axis=0) / dt, axis=0)).max()
            for x, dt in ((coarse_d, DT), (fine_d, DT / 4))
        ]
        assert jump[1] < jump[0] / 3


@pytest.mark.parametrize("letter", LETTERS)
def test_inside_the_workspace_in_front_of_the_robot(demo_sets, letter):
    cfg = LetterTaskConfig()
    for d in demo_sets[letter]:
        x = d[:, :3]
        assert np.all(np.abs(x[:, 0] - cfg.center[0]) < 0.03)  # near the vertical plane
        assert np.all(np.abs(x[:, 1] - cfg.center[1]) < 0.2)
        assert np.all(np.abs(x[:, 2] - cfg.center[2]) < 0.6 * cfg.height + 0.02)
        reach = np.linalg.norm(x - np.array([0.0, 0.0, 0.333]), axis=1)  # from the Panda shoulder
        assert np.all((reach > 0.35) & (reach < 0.75))
    full = demo_sets[letter].full[0]
    height = full[:, 2].max() - full[:, 2].min()
    assert 0.8 * cfg.height < height < 1.25 * cfg.height


def test_demonstrations_vary_but_the_generator_is_seeded(demo_sets):
    again = generate_demos("C", seed=0)
    assert all(np.array_equal(a, b) for a, b in zip(demo_sets["C"], again))
    other = generate_demos("C", seed=1)
    assert not np.array_equal(other[0], again[0])
    full = demo_sets["C"].full
    assert len({len(d) for d in full}) > 1  # timing differs
    ext = [np.ptp(d[:, 2]) for d in full]
    assert np.ptp(ext) > 1e-3  # amplitude differs
    rng = np.random.default_rng(7)
    a = generate_demos("S", seed=rng)
    b = generate_demos("S", seed=np.random.default_rng(7))
    assert np.array_equal(a[3], b[3])


@pytest.mark.parametrize("letter", LETTERS)
def test_partial_demos_are_contiguous_parts_of_the_letter(demo_sets, letter):
    demos = demo_sets[letter]
    ref, _ = reference(demos)
    starts_late = ends_early = 0
    for d in demos.partial:
        dist = _nearest(d[:, :3], ref[:, :3])
        assert dist.max() < 0.03
        # Covers a contiguous stretch of the reference's phase.
        idx = np.argmin(np.linalg.norm(d[:, None, :3] - ref[None, :, :3], axis=2), axis=1)
        assert idx[-1] > idx[0]
        starts_late += np.linalg.norm(d[0, :3] - ref[0, :3]) > 0.03
        ends_early += np.linalg.norm(d[-1, :3] - ref[-1, :3]) > 0.03
        assert 0.3 * len(ref) < len(d) < 0.9 * len(ref)
    assert starts_late >= 1 and ends_early >= 1


def test_plane_centre_size_and_tilt_are_configurable():
    cfg = LetterTaskConfig(center=(0.45, 0.1, 0.5), height=0.2, tilt_deg=20.0)
    d = generate_demos("S", cfg, seed=3).full[0]
    x = d[:, :3]
    assert abs(np.median(x[:, 1]) - 0.1) < 0.03 and abs(np.median(x[:, 2]) - 0.5) < 0.03
    right, up, normal = cfg.axes()
    assert np.isclose(right @ up, 0.0) and np.isclose(np.linalg.norm(up), 1.0)
    assert up[0] > 0  # tilted: the top leans away from the robot
    rel = x - np.asarray(cfg.center)
    assert np.abs(rel @ normal).max() < 0.02  # stays in the tilted plane
    assert 0.15 < np.ptp(rel @ up) < 0.25
    custom = generate_demos("M", seed=0, n_full=2, n_partial=1)
    assert custom.is_full == (True, True, False)


def test_bad_letter_and_counts_name_the_input():
    with pytest.raises(DemoDataError, match=r"'X'.*S, M, C"):
        generate_demos("X")
    with pytest.raises(DemoDataError, match="5"):
        generate_demos(5)  # type: ignore[arg-type]
    with pytest.raises(DemoDataError, match="n_full"):
        generate_demos("S", n_full=0, n_partial=0)


def test_bad_task_config_names_the_field():
    with pytest.raises(ConfigError, match="height"):
        LetterTaskConfig(height=-0.1)
    with pytest.raises(ConfigError, match="partial_range"):
        LetterTaskConfig(partial_range=(0.8, 0.5))
    with pytest.raises(ConfigError, match="up"):
        LetterTaskConfig(up=(0.0, 1.0, 0.0))
    with pytest.raises(ConfigError, match="task.mean_speed"):
        from_mapping(LetterTaskConfig, {"mean_speed": "fast"}, "task")
    with pytest.raises(ConfigError, match="bogus"):
        from_mapping(LetterTaskConfig, {"bogus": 1}, "task")
    cfg = from_mapping(LetterTaskConfig, {"center": [0.4, 0.0, 0.5], "height": 0.25}, "task")
    assert cfg.center == (0.4, 0.0, 0.5)


# --- reference -------------------------------------------------------------------------------


def test_reference_is_the_time_aligned_mean_of_the_full_demos(demo_sets):
    demos = demo_sets["C"]  # three full demonstrations
    ref, duration = reference(demos)
    n = int(round(np.mean([len(d) for d in demos.full])))
    assert ref.shape == (n, 6) and duration == pytest.approx((n - 1) * DT)
    assert np.allclose(ref[0, :3], np.mean([d[0, :3] for d in demos.full], axis=0))
    assert np.allclose(ref[-1, :3], np.mean([d[-1, :3] for d in demos.full], axis=0))
    assert np.allclose(ref[[0, -1], 3:], 0.0)
    # Velocities stay the derivative of the positions after the time alignment.
    fd = np.diff(ref[:, :3], axis=0) / DT
    assert np.abs(fd - 0.5 * (ref[1:, 3:] + ref[:-1, 3:])).max() < 0.02
    # Partial demonstrations do not enter: same result from the full ones alone.
    ref_full, _ = reference(demos.full)
    assert np.allclose(ref, ref_full)
    one, dur1 = reference([demos[0]])
    assert np.allclose(one, demos[0]) and dur1 == pytest.approx((len(demos[0]) - 1) * DT)


def test_reference_rejects_bad_input():
    with pytest.raises(DemoDataError, match="no demonstrations"):
        reference([])
    with pytest.raises(DemoDataError, match=r"\[0\]"):
        reference([np.zeros((10, 3))])


# --- pbdlib loader ---------------------------------------------------------------------------


def test_loader_on_the_shared_handwriting_file(shared_data):
    path = shared_data.joinpath(*PBDLIB)
    cfg = LetterTaskConfig()
    for letter, n in (("S", 15), ("M", 12), ("C", 14)):
        demos = load_demo_file(letter, path, cfg)
        assert len(demos) == n and all(demos.is_full)
        assert len({len(d) for d in demos}) == 1  # time-aligned: one common duration
        heights = [np.ptp(d[:, 2]) for d in demos]
        assert np.median(heights) == pytest.approx(cfg.height, rel=1e-3)
        speeds = np.concatenate([_speed(d) for d in demos])
        assert speeds.mean() == pytest.approx(cfg.mean_speed, rel=0.05)
        x = np.concatenate(demos)[:, :3]
        assert np.allclose(x[:, 0], cfg.center[0])  # lifted into the plane
        assert np.abs(x[:, 2] - cfg.center[2]).max() < 0.6 * cfg.height + 0.02
        fd = np.diff(demos[0][:, :3], axis=0) / DT
        assert np.abs(fd - 0.5 * (demos[0][1:, 3:] + demos[0][:-1, 3:])).max() < 0.02
        ref, _ = reference(demos)
        assert ref.shape == demos[0].shape


def _write_tiny(path: Path, **arrays: np.ndarray) -> Path:
    np.savez(path, **arrays)
    return path


def test_loader_lifts_scales_and_resamples_a_tiny_file(tmp_path):
    # Two demos of a vertical 2-unit line drawn with a smooth profile over 1.99 s.
    t = np.arange(200) * 0.01
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    line = np.stack([np.zeros_like(s), 2.0 * s - 1.0], axis=1)
    x = np.stack([line, line + [0.1, 0.0]])
    path = _write_tiny(
        tmp_path / "tiny.npz", M_x=x, M_dx=np.gradient(x, 0.01, axis=1), dt=np.array(0.01)
    )
    cfg = LetterTaskConfig(center=(0.5, 0.0, 0.45), height=0.3)
    demos = load_demo_file("M", path, cfg, duration=2.5)
    assert len(demos) == 2 and demos[0].shape == (int(2.5 / DT) + 1, 6)
    d0, d1 = demos
    assert np.ptp(d0[:, 2]) == pytest.approx(0.3, rel=1e-6)
    assert np.allclose(d0[:, 0], 0.5) and np.allclose(d0[[0, -1], 2], [0.3, 0.6], atol=1e-9)
    # Common scale and centre: the second demo is offset by 0.1 units * 0.15 m/unit along y.
    assert np.allclose(d1[:, 1] - d0[:, 1], 0.015)
    peak = 0.3 * np.pi / (2 * 2.5)  # the cosine profile's peak speed after scaling
    assert _speed(d0).max() == pytest.approx(peak, rel=1e-3)


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"S_x": np.zeros((2, 20, 2))}, "'M_x' missing"),
        ({"M_x": np.zeros((20, 2))}, r"'M_x' has shape \(20, 2\)"),
        ({"M_x": np.full((1, 20, 2), np.nan)}, "'M_x' has NaN"),
        ({"M_x": np.ones((1, 20, 2)), "M_dx": np.ones((1, 19, 2))}, "'M_dx' has shape"),
        ({"M_x": np.ones((1, 20, 2))}, "zero vertical extent"),
        ({"M_x": np.random.default_rng(0).normal(size=(1, 20, 2)), "dt": np.array(-1.0)}, "'dt'"),
    ],
)
def test_loader_errors_name_the_file_and_array(tmp_path, arrays, match):
    path = _write_tiny(tmp_path / "bad.npz", **arrays)
    with pytest.raises(DemoDataError, match=match) as info:
        load_demo_file("M", path)
    assert str(path) in str(info.value)


def test_loader_missing_or_unreadable_file(tmp_path):
    with pytest.raises(DemoDataError, match="nope.npz not found"):
        load_demo_file("S", tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(DemoDataError, match="junk.npz"):
        load_demo_file("S", junk)
    good = _write_tiny(tmp_path / "good.npz", S_x=np.ones((1, 20, 2)))
    with pytest.raises(DemoDataError, match=r"'Q_x' missing.*letters in the file: \['S'\]"):
        load_demo_file("Q", good)
