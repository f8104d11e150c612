"""Motion-capture sensor model: rate, bounded position noise, finite-difference velocity,
latency and dropout. The shield and the policies see only
[`Measurement`][safeshield_env.human.sensor.Measurement] objects.

Noise is drawn uniformly inside a ball of radius ``pos_noise`` so that the shield's bound
``dy >= pos_noise`` holds with certainty. Velocity is the backward difference of the two latest
noisy samples, so its error is bounded by
[`velocity_error_bound`][safeshield_env.human.sensor.velocity_error_bound]; the shield derives
``dv`` from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeshield_env.config import require
from safeshield_env.contracts import MotionSource


@dataclass(frozen=True)
class SensorConfig:
    """Sensor parameters.

    Attributes
    ----------
    rate_hz : float
        Sample rate (> 0), Hz.
    pos_noise : float
        Radius of the uniform position-noise ball (>= 0), m.
    latency : float
        Delay between sampling and availability (>= 0), s.
    dropout : float
        Probability in [0, 1) that a sample is lost.
    """

    rate_hz: float = 60.0
    pos_noise: float = 0.0
    latency: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        rate = self.rate_hz
        require(np.isfinite(rate) and rate > 0, "rate_hz", f"must be > 0, got {rate}")
        # Finite too: an infinite latency or noise radius would only fail later, inside reset().
        finite_pos = np.isfinite(self.pos_noise) and self.pos_noise >= 0
        require(finite_pos, "pos_noise", f"must be finite and >= 0, got {self.pos_noise}")
        finite_lat = np.isfinite(self.latency) and self.latency >= 0
        require(finite_lat, "latency", f"must be finite and >= 0, got {self.latency}")
        require(0 <= self.dropout < 1, "dropout", f"must be in [0, 1), got {self.dropout}")


def velocity_error_bound(dy: float, a_max: float, diff_dt: float) -> float:
    """Bound on ``|v_measured - v_true|`` of a backward difference over ``diff_dt``.

    Position noise ``<= dy`` at both samples contributes ``2 dy / diff_dt``; an acceleration
    ``<= a_max`` makes the mean velocity over the interval differ from the final one by at most
    ``a_max diff_dt / 2``.
    """
    return 2.0 * dy / diff_dt + 0.5 * a_max * diff_dt


@dataclass(frozen=True)
class Measurement:
    """One sensor sample of the human keypoints.

    Attributes
    ----------
    stamp : float
        Env time (s) at which the sample was taken; occupancy time counts from here.
    names : tuple of str
        Keypoint names, row order of ``pos`` and ``vel``.
    pos, vel : ndarray, shape (n, 3)
        Measured positions (m) and finite-difference velocities (m/s). NaN means unknown.
    diff_dt : float
        Interval (s) over which ``vel`` was differenced (longer after a dropped frame); the
        velocity error is at most ``2 dy / diff_dt + a_max diff_dt / 2``.
    """

    stamp: float
    names: tuple[str, ...]
    pos: np.ndarray
    vel: np.ndarray
    diff_dt: float

    def index(self, name: str) -> int:
        """Row of keypoint ``name``; KeyError naming the known keypoints otherwise."""
        try:
            return self.names.index(name)
        except ValueError:
            known = list(self.names)
            raise KeyError(f"keypoint {name!r} not measured; measured: {known}") from None


class Sensor:
    """Samples a (placed, world-frame) motion as a motion-capture system would.

    Parameters
    ----------
    motion : MotionSource
        Ground-truth motion in the world frame.
    config : SensorConfig
        Rate, noise, latency, dropout.
    rng : numpy.random.Generator
        The env's ``np_random``: the only random source.
    """

    def __init__(self, motion: MotionSource, config: SensorConfig, rng: np.random.Generator):
        self.motion = motion
        self.config = config
        self.rng = rng
        self.names = motion.names
        self._period = 1.0 / config.rate_hz
        self.reset(rng)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget all samples and pre-sample before t = 0, so that a measurement (with a
        differenced velocity) is available at t = 0 even with latency."""
        if rng is not None:
            self.rng = rng
        self._prev: tuple[float, np.ndarray] | None = None
        self._queue: list[Measurement] = []  # taken, not yet available (latency)
        self._latest: Measurement | None = None
        k0 = -int(np.ceil(self.config.latency * self.config.rate_hz - 1e-9)) - 1
        self._take(k0)  # first sample only seeds the difference
        self._k = k0 + 1  # index of the next sample, at time k * period
        self.advance(0.0)

    def _noisy(self, time: float) -> np.ndarray:
        p = self.motion.positions(time, self.names)
        r = self.config.pos_noise
        if r > 0:
            d = self.rng.normal(size=p.shape)
            d /= np.linalg.norm(d, axis=1, keepdims=True) + 1e-300
            d *= r * self.rng.random((p.shape[0], 1)) ** (1.0 / 3.0)
            p = p + d
        return p

    def _take(self, k: int) -> None:
        time = k * self._period
        p = self._noisy(time)
        if self._prev is None:
            self._prev = (time, p)
            return
        t_prev, p_prev = self._prev
        v = (p - p_prev) / (time - t_prev)
        self._prev = (time, p)
        self._queue.append(
            Measurement(stamp=time, names=self.names, pos=p, vel=v, diff_dt=time - t_prev)
        )

    def advance(self, now: float) -> Measurement | None:
        """Take every sample due up to ``now`` and return the latest one available at ``now``.

        A dropped sample is neither delivered nor used for differencing (the next velocity is
        differenced over the longer gap), as a tracker losing a frame would do.
        """
        eps = 1e-9
        while self._k * self._period <= now + eps:
            if self._k > 0 and self.rng.random() < self.config.dropout:  # never drop pre-samples
                self._k += 1
                continue
            self._take(self._k)
            self._k += 1
        while self._queue and self._queue[0].stamp + self.config.latency <= now + eps:
            self._latest = self._queue.pop(0)
        return self._latest

    @property
    def latest(self) -> Measurement | None:
        """The latest measurement available (None before the first one arrives)."""
        return self._latest
