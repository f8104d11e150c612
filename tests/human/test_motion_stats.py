"""Motion statistics of played-back motions and their check against per-class bounds."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.errors import ConfigError
from safeshield_env.human.motion import KEYPOINT_CLASS, HumanMotion, HumanPlacement, place
from safeshield_env.human.stats import (
    check_bounds,
    format_stats,
    keypoint_class,
    motion_stats,
    motion_stats_report,
)


def _circle(r: float = 0.3, w: float = 4.0, rate: float = 100.0, dur: float = 3.0) -> HumanMotion:
    """A wrist on a horizontal circle (speed r w, acceleration r w^2) and a still elbow."""
    t = np.arange(int(dur * rate) + 1) / rate
    wrist = np.stack([r * np.cos(w * t), r * np.sin(w * t), 0 * t + 1.0], axis=1)
    elbow = np.tile([0.0, 0.0, 1.2], (t.size, 1))
    return HumanMotion(t, {"wrist": wrist, "elbow": elbow, "shoulder": elbow + [0, 0, 0.3]})


def test_speed_and_acceleration_of_a_circle():
    s = motion_stats(_circle())
    w = s.keypoints["wrist"]
    j = list(s.keypoints).index("wrist")
    inner = (s.grid > 0.5) & (s.grid < 2.5)
    np.testing.assert_allclose(s.speed[inner, j], 1.2, rtol=1e-3)
    np.testing.assert_allclose(s.accel[inner, j], 4.8, rtol=1e-3)
    # The natural spline's zero end acceleration makes it overshoot near the ends a little.
    assert w.speed_max == pytest.approx(1.2, rel=0.01)
    assert 4.8 <= w.accel_max < 1.3 * 4.8
    assert s.keypoints["elbow"].speed_max == pytest.approx(0.0, abs=1e-12)
    assert w.end_speed == pytest.approx(1.2, rel=0.01)  # not looping: playback stops there


def test_placement_speed_scales_speed_and_acceleration():
    m = _circle()
    base = motion_stats(place(m, HumanPlacement(loop=False)))
    fast = motion_stats(place(m, HumanPlacement(loop=False, speed=2.0)))
    a, b = base.keypoints["wrist"], fast.keypoints["wrist"]
    assert b.speed_max == pytest.approx(2 * a.speed_max, rel=1e-6)
    assert b.accel_max == pytest.approx(4 * a.accel_max, rel=1e-6)
    assert fast.span[1] - fast.span[0] == pytest.approx(0.5 * (base.span[1] - base.span[0]))


def test_looping_includes_the_blend_back_to_the_first_frame():
    m = _circle(dur=2.2)  # ends 0.8 rad * 4 short of a full turn: the blend must cover it
    clip = motion_stats(place(m, HumanPlacement(loop=False)))
    loop = motion_stats(place(m, HumanPlacement(loop=True)))
    assert loop.loop and loop.keypoints["wrist"].end_speed == 0.0
    assert loop.span[1] - loop.span[0] == pytest.approx(2.2 + 0.5)
    assert loop.keypoints["wrist"].accel_max > 1.5 * clip.keypoints["wrist"].accel_max


def test_maximum_acceleration_is_exact_at_the_samples():
    # A spline's acceleration is piecewise linear: its maximum is at a sample; the dense
    # sampling of HumanMotion.max_acceleration can only find less.
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 2, 40))
    m = HumanMotion(t, {"wrist": rng.normal(0, 0.05, (40, 3))})
    exact = motion_stats(m, samples_per_interval=1).keypoints["wrist"].accel_max
    dense = m.max_acceleration()["wrist"]
    assert exact >= dense - 1e-9
    assert exact == pytest.approx(np.linalg.norm(m.derivatives_many(t, 2)[:, 0], axis=1).max())


def test_check_bounds_reports_which_keypoint_exceeds_which_bound():
    s = motion_stats(_circle())
    bounds = {"hand": {"v_max": 1.0, "a_max": 10.0}, "elbow": {"a_max": 1.0}}
    c = check_bounds(s, bounds, "test")
    assert not c.ok
    [e] = c.exceedances
    assert (e.keypoint, e.bound_key, e.quantity, e.bound) == ("wrist", "hand", "v_max", 1.0)
    assert e.ratio == pytest.approx(1.2, rel=0.01)
    assert e.time_fraction > 0.9  # the wrist is above 1 m/s nearly all the time
    assert c.applied["shoulder"] == {}  # no bound for the class: not checked
    # A keypoint's own entry wins over its class's; None is unbounded.
    ok = check_bounds(s, {"hand": {"v_max": 1.0}, "wrist": {"v_max": None, "a_max": 7.0}})
    assert ok.ok and ok.applied["wrist"] == {"a_max": 7.0}


@pytest.mark.parametrize(
    ("bounds", "match"),
    [
        ({"hand": {"v_max": -1.0}}, r"bounds\['hand'\]\.v_max"),
        ({"hand": {"a_max": "fast"}}, r"bounds\['hand'\]\.a_max"),
        ({"hand": {"vmax": 2.0}}, r"unknown key 'vmax'"),
        ({"hand": 2.0}, r"bounds\['hand'\]: expected a mapping"),
    ],
)
def test_malformed_bounds_name_the_entry(bounds, match):
    with pytest.raises(ConfigError, match=match):
        check_bounds(motion_stats(_circle()), bounds)


def test_keypoint_classes_agree_with_the_shield():
    for name, cls in KEYPOINT_CLASS.items():
        assert keypoint_class(name) == cls, name
    assert keypoint_class("left_wrist") == "hand" and keypoint_class("right_elbow") == "elbow"
    assert keypoint_class("left_knee") is None


def test_table_formats():
    s = motion_stats(_circle())
    checks = [check_bounds(s, {"hand": {"v_max": 1.0}}, "strict"), check_bounds(s, {}, "none")]
    md = format_stats(s, checks, "markdown")
    lines = md.splitlines()
    header = next(ln for ln in lines if ln.startswith("| keypoint"))
    assert header.split(" | ")[-2:] == ["strict", "none |"]
    wrist = next(ln for ln in lines if ln.startswith("| wrist"))
    assert "**1.2**" in wrist and "v 1.20x" in wrist and wrist.endswith("| - |")
    assert "strict: 1 bound(s) exceeded" in md and "none: within all bounds" in md
    text = format_stats(s, checks, "text")
    assert "|" not in text and "**" not in text
    assert any(ln.startswith("wrist") and "v 1.20x" in ln for ln in text.splitlines())


def test_report_from_a_file(tmp_path):
    m = _circle()
    np.savez(tmp_path / "c.npz", t=m.t, **m.keypoints)
    out = motion_stats_report(tmp_path / "c.npz", bounds={"sara": {"hand": {"v_max": 2.0}}})
    assert "c.npz" in out and "sara: within all bounds" in out
    placed = motion_stats_report(
        tmp_path / "c.npz",
        placement=HumanPlacement(speed=2.0, loop=False),
        bounds={"sara": {"hand": {"v_max": 2.0}}},
    )
    assert "wrist (hand): speed max 2.4" in placed
