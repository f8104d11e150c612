"""Motion-capture sensor: bounded noise, velocity error bound, latency, dropout, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.errors import ConfigError
from safeshield_env.human import (
    HumanMotion,
    Measurement,
    Sensor,
    SensorConfig,
    velocity_error_bound,
)


def _motion() -> HumanMotion:
    """A scripted arm (world frame) from t = -1 s, so that pre-samples are not clamped."""
    t = np.linspace(-1.0, 5.0, 601)
    w = 2 * np.pi * 0.8
    wrist = np.stack(
        [0.5 + 0.3 * np.sin(w * t), 0.2 * np.cos(w * t), 1.0 + 0.1 * np.sin(2 * w * t)], 1
    )
    elbow = np.stack([0.3 + 0.05 * t, -0.1 + 0 * t, 1.1 + 0 * t], 1)
    shoulder = np.tile([0.0, 0.0, 1.4], (t.size, 1))
    return HumanMotion(t=t, keypoints={"shoulder": shoulder, "elbow": elbow, "wrist": wrist})


MOTION = _motion()
# Largest acceleration of the interpolated truth, with a margin for the sampling grid of
# max_acceleration (the spline's acceleration peaks between its grid points).
A_MAX = 1.02 * max(MOTION.max_acceleration().values())


def _truth(time: float) -> tuple[np.ndarray, np.ndarray]:
    h = 1e-5
    p = MOTION.positions(time)
    v = (MOTION.positions(time + h) - MOTION.positions(time - h)) / (2 * h)
    return p, v


def _run(cfg: SensorConfig, seed: int = 0, duration: float = 3.0, step: float | None = None):
    """Distinct measurements seen when advancing the sensor in small steps."""
    sensor = Sensor(MOTION, cfg, np.random.default_rng(seed))
    step = step or 0.25 / cfg.rate_hz
    out: list[tuple[float, Measurement]] = [(0.0, sensor.latest)]
    for now in np.arange(step, duration, step):
        m = sensor.advance(float(now))
        if m is not out[-1][1]:
            out.append((float(now), m))
    return out


def test_first_measurement_available_at_time_zero():
    for latency in (0.0, 0.05, 0.1):
        s = Sensor(MOTION, SensorConfig(latency=latency), np.random.default_rng(0))
        m = s.latest
        assert m is not None and m.stamp <= -latency + 1e-9
        assert np.isfinite(m.vel).all() and m.diff_dt == pytest.approx(1 / 60)


def test_position_noise_bounded_and_uniform_in_ball():
    r = 0.02
    errs = []
    for _, m in _run(SensorConfig(pos_noise=r), duration=4.0):
        errs.append(np.linalg.norm(m.pos - _truth(m.stamp)[0], axis=1))
    errs = np.concatenate(errs)
    assert errs.max() <= r + 1e-12
    # Uniform in the ball: E|d| = 3r/4, and samples come close to the surface.
    assert errs.max() > 0.95 * r
    assert 0.7 * r < errs.mean() < 0.8 * r


def test_no_noise_measures_truth():
    for _, m in _run(SensorConfig(), duration=1.0):
        np.testing.assert_allclose(m.pos, _truth(m.stamp)[0], atol=1e-12)


@pytest.mark.parametrize("dy, dropout", [(0.0, 0.0), (0.005, 0.0), (0.005, 0.4)])
def test_velocity_error_within_bound(dy, dropout):
    ratios = []
    for _, m in _run(SensorConfig(pos_noise=dy, dropout=dropout), duration=4.0):
        v_true = _truth(m.stamp)[1]
        err = np.linalg.norm(m.vel - v_true, axis=1)
        bound = velocity_error_bound(dy, A_MAX, m.diff_dt)
        assert np.all(err <= bound + 1e-9), (m.stamp, err, bound)
        ratios.append(err.max() / bound)
    # The bound is not vacuous: some errors come close to it.
    assert max(ratios) > 0.7


def test_latency_delays_availability():
    lat, rate = 0.05, 60.0
    period = 1.0 / rate
    seen = _run(SensorConfig(latency=lat, rate_hz=rate), step=0.003)
    sensor = Sensor(MOTION, SensorConfig(latency=lat, rate_hz=rate), np.random.default_rng(0))
    for now in np.arange(0.0, 2.0, 0.003):
        m = sensor.advance(float(now))
        # The newest sample taken at least `lat` ago: never newer, never a period older.
        assert now - lat - period - 1e-9 < m.stamp <= now - lat + 1e-9
        assert m.stamp * rate == pytest.approx(round(m.stamp * rate), abs=1e-6)
    # Each sample becomes available `lat` after it was taken (to the stepping resolution).
    for now, m in seen[1:]:
        assert -1e-9 <= now - (m.stamp + lat) < 0.003 + 1e-9
    # Without latency a sample arrives at its own stamp; with it, lat later (3 periods here).
    fresh = Sensor(MOTION, SensorConfig(rate_hz=rate), np.random.default_rng(0))
    late = Sensor(MOTION, SensorConfig(latency=lat, rate_hz=rate), np.random.default_rng(0))
    assert fresh.advance(1.0).stamp == pytest.approx(1.0)
    assert late.advance(1.0).stamp == pytest.approx(1.0 - 3 * period)


def test_dropout_skips_samples_and_grows_diff_dt():
    rate, p = 100.0, 0.4
    period = 1.0 / rate
    seen = [m for _, m in _run(SensorConfig(rate_hz=rate, dropout=p), duration=4.0)]
    stamps = np.array([m.stamp for m in seen])
    k = np.round(stamps * rate)
    np.testing.assert_allclose(stamps * rate, k, atol=1e-6)  # still on the sample grid
    lost = 1.0 - (k > 0).sum() / np.floor(4.0 * rate - 1)
    assert 0.3 < lost < 0.5
    # The velocity of each sample is differenced from the previous delivered one.
    for prev, m in zip(seen[1:], seen[2:], strict=False):
        assert m.diff_dt == pytest.approx(m.stamp - prev.stamp)
        np.testing.assert_allclose(m.vel * m.diff_dt, m.pos - prev.pos, atol=1e-12)
    gaps = np.array([m.diff_dt for m in seen[1:]])
    assert gaps.min() == pytest.approx(period) and gaps.max() >= 3 * period


def test_same_seed_same_measurements():
    cfg = SensorConfig(pos_noise=0.01, dropout=0.3, latency=0.02)
    a, b = _run(cfg, seed=5), _run(cfg, seed=5)
    assert len(a) == len(b)
    for (_, ma), (_, mb) in zip(a, b, strict=True):
        assert ma.stamp == mb.stamp
        np.testing.assert_array_equal(ma.pos, mb.pos)
        np.testing.assert_array_equal(ma.vel, mb.vel)
    c = _run(cfg, seed=6)
    assert [m.stamp for _, m in c] != [m.stamp for _, m in a]
    # reset() with a fresh generator of the same seed replays the sequence.
    s = Sensor(MOTION, cfg, np.random.default_rng(5))
    s.advance(1.0)
    s.reset(np.random.default_rng(5))
    np.testing.assert_array_equal(s.latest.pos, a[0][1].pos)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"rate_hz": float("nan")}, "rate_hz"),
        ({"pos_noise": -0.01}, "pos_noise"),
        ({"pos_noise": float("inf")}, "pos_noise"),
        ({"latency": -1.0}, "latency"),
        ({"latency": float("inf")}, "latency"),
        ({"dropout": float("nan")}, "dropout"),
        ({"dropout": 1.0}, "dropout"),
    ],
)
def test_sensor_config_rejects_bad_values(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        SensorConfig(**kwargs)


def test_measurement_index_names_known_keypoints():
    m = Sensor(MOTION, SensorConfig(), np.random.default_rng(0)).latest
    assert m.names[m.index("wrist")] == "wrist"
    with pytest.raises(KeyError, match="'head' not measured.*wrist"):
        m.index("head")
