"""Demonstrations from files: 2-D handwriting and 3-D [x, xdot] arrays, any letter, the env."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env  # noqa: F401  (registers the env ids)
from safeshield_env.errors import DemoDataError
from safeshield_env.task.letters import (
    DT,
    LetterTaskConfig,
    file_letters,
    generate_demos,
    load_demo_file,
    make_demos,
    reference,
)


def _stroke(n: int = 150, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """A smooth 2-D 'A'-like stroke (up, down) and its velocity, rest at both ends."""
    t = np.arange(n) * dt
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    ds = 0.5 * np.pi / t[-1] * np.sin(np.pi * t / t[-1])
    x = np.stack([2.0 * s - 1.0, 1.5 * np.sin(np.pi * s)], axis=1)
    v = np.stack([2.0 * ds, 1.5 * np.pi * np.cos(np.pi * s) * ds], axis=1)
    return x, v


def _world(n: int = 150, dt: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The stroke as 3-D world points (m) in front of the robot, with velocities."""
    x2, v2 = _stroke(n, dt)
    pos = np.stack([0.5 + 0.01 * x2[:, 0], 0.1 * x2[:, 0], 0.4 + 0.1 * x2[:, 1]], axis=1)
    vel = np.stack([0.01 * v2[:, 0], 0.1 * v2[:, 0], 0.1 * v2[:, 1]], axis=1)
    return pos, vel


def test_any_letter_from_a_2d_file_is_lifted_scaled_and_resampled(tmp_path):
    x, _ = _stroke()
    path = tmp_path / "letters.npz"
    np.savez(path, A_x=np.stack([x, x * 1.1]), dt=np.array(0.01))
    assert file_letters(path) == ("A",)
    cfg = LetterTaskConfig(height=0.2)
    demos = load_demo_file("A", path, cfg)
    assert demos.letter == "A" and len(demos) == 2 and all(demos.is_full)
    d = demos[0]
    assert d.shape[1] == 6 and np.allclose(d[:, 0], cfg.center[0])  # in the plane x = 0.5
    assert np.median([np.ptp(e[:, 2]) for e in demos]) == pytest.approx(0.2, rel=1e-3)
    # Resampled to the control period, timed to the configured mean speed.
    speed = np.concatenate([np.linalg.norm(e[:, 3:], axis=1) for e in demos])
    assert speed.mean() == pytest.approx(cfg.mean_speed, rel=0.05)
    fd = np.diff(d[:, :3], axis=0) / DT
    assert np.abs(fd - 0.5 * (d[1:, 3:] + d[:-1, 3:])).max() < 1e-3
    assert load_demo_file("a", path, cfg)[0].shape == d.shape  # case-insensitive fallback


@pytest.mark.parametrize("layout", ["x_dx", "xi", "x_only"])
def test_3d_state_arrays_are_taken_in_the_world_frame(tmp_path, layout):
    pos, vel = _world()
    arrays = {
        "x_dx": {"G_x": pos[None], "G_dx": vel[None]},
        "xi": {"G_xi": np.concatenate([pos, vel], axis=1)[None]},
        "x_only": {"G_x": pos[None]},
    }[layout]
    path = tmp_path / "g.npz"
    np.savez(path, dt=np.array(0.01), **arrays)
    [d] = load_demo_file("G", path)
    duration = (pos.shape[0] - 1) * 0.01
    assert d.shape == (int(duration / DT + 1e-9) + 1, 6)
    # At the common sample times (every 0.05 s) the file's states come back exactly.
    k = np.arange(0, d.shape[0], 3)  # k * DT = 0.05 k'
    j = np.rint(k * DT / 0.01).astype(int)
    np.testing.assert_allclose(d[k, :3], pos[j], atol=1e-9)
    tol = 1e-9 if layout != "x_only" else 5e-3  # spline derivative vs the true velocity
    np.testing.assert_allclose(d[k, 3:], vel[j], atol=tol)


def test_full_flags_choose_the_reference(tmp_path):
    pos, vel = _world()
    xi = np.concatenate([pos, vel], axis=1)
    part = xi.copy()
    part[:, :3] += 0.05  # a 'partial' demonstration elsewhere
    path = tmp_path / "f.npz"
    np.savez(path, Z_xi=np.stack([xi, part]), Z_full=np.array([True, False]))
    demos = load_demo_file("Z", path)
    assert demos.is_full == (True, False)
    ref, _ = reference(demos)
    np.testing.assert_allclose(ref[:, :3], demos[0][:, :3], atol=1e-12)


@pytest.mark.parametrize(
    ("arrays", "match"),
    [
        ({"B_x": np.zeros((2, 20, 2))}, r"'A_x' missing.*letters in the file: \['B'\]"),
        ({"A_x": np.zeros((2, 20, 4))}, r"'A_x' has shape \(2, 20, 4\)"),
        ({"A_xi": np.zeros((2, 20, 5))}, r"'A_xi' has shape \(2, 20, 5\)"),
        ({"A_x": np.zeros((2, 20, 3)), "A_dx": np.zeros((2, 20, 2))}, "'A_dx' has shape"),
        ({"A_x": np.full((1, 20, 3), np.inf)}, "'A_x' has NaN/inf"),
        ({"A_x": np.array([[["a", "b", "c"]] * 5])}, "'A_x' must be numeric"),
        ({"A_x": np.zeros((2, 20, 3)), "A_full": np.array([1, 0])}, "'A_full' must be 2 bool"),
        ({"A_x": np.zeros((2, 20, 3)), "A_full": np.array([False, False])}, "no demonstration"),
        ({"A_x": np.ones((1, 20, 3)), "dt": np.array([0.01, 0.02])}, "'dt' must be one"),
    ],
)
def test_errors_name_the_file_and_the_array(tmp_path, arrays, match):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(DemoDataError, match=match) as info:
        load_demo_file("A", path)
    assert str(path) in str(info.value)


def test_bad_letter_names_and_missing_files(tmp_path):
    with pytest.raises(DemoDataError, match="nothere.npz not found"):
        load_demo_file("A", tmp_path / "nothere.npz")
    with pytest.raises(DemoDataError, match="letters and digits"):
        load_demo_file("A_x", tmp_path / "nothere.npz")


def test_make_demos_dispatches_on_the_source(tmp_path):
    gen = make_demos("S", seed=3)
    ref = generate_demos("S", seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(gen, ref))
    with pytest.raises(DemoDataError, match="unknown letter 'A'"):
        make_demos("A")  # without a file only the generated letters
    pos, vel = _world()
    np.savez(tmp_path / "a.npz", A_xi=np.concatenate([pos, vel], axis=1)[None])
    assert make_demos("A", source=tmp_path / "a.npz").letter == "A"


def test_env_draws_a_letter_from_a_file(tmp_path):
    pos, vel = _world()
    path = tmp_path / "a.npz"
    np.savez(path, A_xi=np.concatenate([pos, vel], axis=1)[None], dt=np.array(0.01))
    env = gym.make("SafeShield/DrawLetter-v0", letter="A", demos=str(path), human_motion=None)
    try:
        base = env.unwrapped
        assert base.demos.letter == "A"
        np.testing.assert_allclose(base.ref[0, :3], pos[0], atol=1e-9)
        obs, _ = env.reset(seed=0)
        np.testing.assert_allclose(obs[:3], pos[0], atol=0.02)  # the EE starts at the letter
        env.step(np.zeros(3, np.float32))
    finally:
        env.close()
    with pytest.raises(DemoDataError, match="unknown letter 'A'"):
        gym.make("SafeShield/DrawLetter-v0", letter="A", human_motion=None)


def test_shared_handwriting_file_as_env_demos(shared_data: Path):
    path = shared_data / "letters" / "pbdlib_2Dletters_SMC.npz"
    assert set(file_letters(path)) == {"S", "M", "C"}
    env = gym.make("SafeShield/DrawLetter-v0", letter="C", demos=str(path), human_motion=None)
    try:
        demos = env.unwrapped.demos
        assert len(demos) == 14 and demos.source.endswith(":C_x")
        assert np.allclose(np.concatenate(demos)[:, 0], env.unwrapped.cfg.task.drawing.center[0])
    finally:
        env.close()
