"""A recorded body whose tracked arm reaches into the robot's workspace at random times.

The co-worker of the ``reaching`` scenario picks parts from a table shared with the robot: a
recorded body ([`HumanMotion`][safeshield_env.human.motion.HumanMotion], placed) plays as recorded,
and at random times its tracked wrist leaves the recorded motion for a target in the robot's
workspace on a minimum-jerk path, holds there, and comes back on another one. The shoulder
stays on the recorded body; the elbow follows from two-bone inverse kinematics with the
recording's own bone lengths (constant), bent towards the recorded elbow. Every reach is
drawn in [`ReachingMotion.on_env_reset`][safeshield_env.human.reaching.ReachingMotion.on_env_reset]
from the env's ``np_random``.

The reach speeds come from the shared co-worker recordings (``ReachConfig.speed``); the
motion stays inside its bounds by construction: after drawing an episode's reaches, any reach
on which a keypoint of the arm exceeds ``max_speed`` or ``max_accel`` is slowed down and
checked again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from safeshield_env.config import require
from safeshield_env.contracts import MotionSource, RobotView
from safeshield_env.human.motion import HumanMotion

#: Peak speed of a minimum-jerk path over distance D in time T: 1.875 D / T.
MJ_PEAK_SPEED = 1.875
#: Grid (s) on which an episode's reaches are checked against the bounds.
CHECK_STEP = 1.0 / 240.0
#: Times a reach is slowed down before it is dropped (it then never happens).
MAX_SLOWDOWNS = 8


@dataclass(frozen=True)
class SpeedDistribution:
    """A log-normal distribution of peak wrist speeds, truncated to ``[low, high]`` (m/s).

    Attributes
    ----------
    median, sigma : float
        Median (m/s) and standard deviation of the logarithm.
    low, high : float
        Truncation (m/s); draws outside are drawn again.
    source : str
        Where the figures come from.
    """

    median: float = 0.76
    sigma: float = 0.50
    low: float = 0.3
    high: float = 1.8
    source: str = ""

    def __post_init__(self) -> None:
        require(self.median > 0, "median", f"must be > 0, got {self.median}")
        require(self.sigma >= 0, "sigma", f"must be >= 0, got {self.sigma}")
        require(0 < self.low <= self.high, "low", "need 0 < low <= high")

    def draw(self, rng: np.random.Generator) -> float:
        """One peak speed (m/s)."""
        for _ in range(100):
            v = float(self.median * math.exp(self.sigma * rng.standard_normal()))
            if self.low <= v <= self.high:
                return v
        return float(min(max(self.median, self.low), self.high))


@dataclass(frozen=True)
class ReachConfig:
    """When, where and how fast the co-worker reaches.

    Attributes
    ----------
    first : (float, float)
        Window (s) of env time in which the first reach starts (uniform).
    pause_min, pause_mean : float
        Pause (s) between the end of one reach and the start of the next: ``pause_min`` plus
        an exponential draw of mean ``pause_mean - pause_min``.
    hold : (float, float)
        Time (s) the hand stays at the target (uniform), picking the part.
    targets_low, targets_high : (x, y, z)
        World box (m) of the wrist's targets; a target beyond the arm's reach is pulled in
        towards the shoulder (the hand then stops short).
    speed : SpeedDistribution
        Peak wrist speed of every out and back movement.
    min_duration : float
        Shortest out or back movement (s).
    reach_fraction : float
        Largest shoulder-wrist distance as a fraction of the arm's length (a straight arm's
        inverse kinematics is singular).
    horizon : float
        Reaches are drawn up to this env time (s); after it the body plays as recorded.
    max_speed, max_accel : float
        Bounds (m/s, m/s^2) every keypoint of the arm keeps during a reach (below the default
        shield's 2.0 m/s and 163 m/s^2).
    """

    first: tuple[float, float] = (0.3, 2.0)
    pause_min: float = 0.5
    pause_mean: float = 2.0
    hold: tuple[float, float] = (0.4, 1.2)
    targets_low: tuple[float, float, float] = (0.52, -0.15, 0.30)
    targets_high: tuple[float, float, float] = (0.66, 0.15, 0.60)
    speed: SpeedDistribution = field(default_factory=SpeedDistribution)
    min_duration: float = 0.3
    reach_fraction: float = 0.95
    horizon: float = 30.0
    max_speed: float = 1.9
    max_accel: float = 100.0

    def __post_init__(self) -> None:
        require(0 <= self.first[0] <= self.first[1], "first", "need 0 <= first[0] <= first[1]")
        require(0 <= self.pause_min <= self.pause_mean, "pause_min", "need 0 <= min <= mean")
        require(0 <= self.hold[0] <= self.hold[1], "hold", "need 0 <= hold[0] <= hold[1]")
        lo, hi = np.asarray(self.targets_low), np.asarray(self.targets_high)
        require(bool(np.all(lo <= hi)), "targets_low", "must be <= targets_high")
        require(self.min_duration > 0, "min_duration", f"must be > 0, got {self.min_duration}")
        require(0 < self.reach_fraction < 1, "reach_fraction", "must be in (0, 1)")
        require(self.horizon > 0, "horizon", f"must be > 0, got {self.horizon}")
        require(self.max_speed > 0 and self.max_accel > 0, "max_speed", "bounds must be > 0")


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 t^3 - 15 t^4 + 6 t^5`` on ``tau`` clipped to [0, 1]."""
    t = np.clip(tau, 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def two_bone(
    shoulder: np.ndarray,
    target: np.ndarray,
    pole: np.ndarray,
    l1: np.ndarray,
    l2: np.ndarray,
    reach: float = 0.95,
) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and wrist ``(..., 3)`` of arms reaching for ``target``, elbows towards ``pole``.

    The shoulder-wrist distance is softly saturated (smooth, so the path stays C2) below
    ``reach (l1 + l2)``; the bone lengths ``l1`` (upper arm) and ``l2`` (forearm) are kept.
    """
    d_vec = target - shoulder
    d = np.linalg.norm(d_vec, axis=-1)
    u = d_vec / np.maximum(d, 1e-9)[..., None]
    dmax = reach * (l1 + l2)
    knee = 0.85 * dmax
    span = dmax - knee
    d_eff = np.where(d > knee, knee + span * np.tanh((d - knee) / np.maximum(span, 1e-9)), d)
    d_eff = np.maximum(d_eff, np.abs(l1 - l2) + 1e-3)
    cos_a = np.clip((l1 * l1 + d_eff * d_eff - l2 * l2) / (2.0 * l1 * d_eff), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    w = pole - shoulder
    w = w - np.sum(w * u, axis=-1, keepdims=True) * u
    wn = np.linalg.norm(w, axis=-1, keepdims=True)
    down = np.cross(u, np.array([1.0, 0.0, 0.0]))
    w = np.where(
        wn > 1e-6,
        w / np.maximum(wn, 1e-12),
        down / np.maximum(np.linalg.norm(down, axis=-1, keepdims=True), 1e-12),
    )
    elbow = shoulder + l1[..., None] * (cos_a[..., None] * u + sin_a[..., None] * w)
    return elbow, shoulder + d_eff[..., None] * u


class ReachingMotion(MotionSource):
    """A placed recording whose tracked arm reaches to random targets (module notes).

    Parameters
    ----------
    body : HumanMotion
        The placed recording (canonical names; the tracked arm ``shoulder, elbow, wrist``).
    config : ReachConfig
        The reaches' parameters.
    """

    def __init__(self, body: HumanMotion, config: ReachConfig):
        self.body = body
        self.config = config
        self.source = f"reaching({body.source})"
        self.names = body.names
        self.keypoints = body.keypoints
        self._i = [self.names.index(n) for n in ("shoulder", "elbow", "wrist")]
        kp = body.keypoints
        self._l1 = float(np.mean(np.linalg.norm(kp["elbow"] - kp["shoulder"], axis=1)))
        self._l2 = float(np.mean(np.linalg.norm(kp["wrist"] - kp["elbow"], axis=1)))
        #: Reaches of this episode: start, end of the out movement, end of the hold, end (s).
        self.events = np.zeros((0, 4))
        #: Their wrist targets (m).
        self.targets = np.zeros((0, 3))

    # ------------------------------------------------------------------ drawing
    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """Draw this episode's reaches from ``rng`` (the env's ``np_random``)."""
        c = self.config
        lo, hi = np.asarray(c.targets_low, float), np.asarray(c.targets_high, float)
        events, targets = [], []
        t = float(rng.uniform(*c.first))
        while t < c.horizon:
            target = rng.uniform(lo, hi)
            out_speed, back_speed = c.speed.draw(rng), c.speed.draw(rng)
            hold = float(rng.uniform(*c.hold))
            pause = c.pause_min + float(rng.exponential(max(c.pause_mean - c.pause_min, 1e-9)))
            start_w = self.body.positions(t, ("wrist",))[0]
            dist = float(np.linalg.norm(target - start_w))
            t_out = max(c.min_duration, MJ_PEAK_SPEED * dist / out_speed)
            t_back = max(c.min_duration, MJ_PEAK_SPEED * dist / back_speed)
            events.append([t, t + t_out, t + t_out + hold, t + t_out + hold + t_back])
            targets.append(target)
            t = events[-1][3] + pause
        self.events = np.array(events, dtype=float).reshape(-1, 4)
        self.targets = np.array(targets, dtype=float).reshape(-1, 3)
        self._enforce_bounds()

    def _enforce_bounds(self) -> None:
        """Slow down (then drop) every reach on which the arm exceeds the bounds."""
        c = self.config
        keep = np.ones(len(self.events), dtype=bool)
        for k in range(len(self.events)):
            for _ in range(MAX_SLOWDOWNS):
                v, a = self._peak(k)
                if v <= c.max_speed and a <= c.max_accel:
                    break
                factor = max(v / c.max_speed, math.sqrt(a / c.max_accel), 1.0) * 1.1
                self._retime(k, factor)
            else:
                keep[k] = False
        self.events, self.targets = self.events[keep], self.targets[keep]

    def _retime(self, k: int, factor: float) -> None:
        """Stretch the out and back movements of reach ``k`` by ``factor``, shifting the
        later reaches so that none overlap."""
        s, a, b, e = self.events[k]
        new = np.array([s, s + (a - s) * factor, 0.0, 0.0])
        new[2] = new[1] + (b - a)
        new[3] = new[2] + (e - b) * factor
        self.events[k + 1 :] += new[3] - e
        self.events[k] = new

    def _peak(self, k: int) -> tuple[float, float]:
        """Largest speed and acceleration of the elbow and wrist over reach ``k``."""
        s, e = self.events[k, 0], self.events[k, 3]
        tt = np.arange(s - 2 * CHECK_STEP, e + 3 * CHECK_STEP, CHECK_STEP)
        p = self.positions_many(tt)[
            :, self._i[1:]
        ]  # the elbow and wrist (the shoulder is the body's)
        vel = np.diff(p, axis=0) / CHECK_STEP
        acc = np.diff(vel, axis=0) / CHECK_STEP
        return float(np.linalg.norm(vel, axis=-1).max()), float(np.linalg.norm(acc, axis=-1).max())

    # ------------------------------------------------------------------ playback
    def blend(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reach blend ``s`` in [0, 1] (0: as recorded, 1: at the target) and the target
        ``(N, 3)`` at env ``times``."""
        times = np.asarray(times, dtype=float)
        s = np.zeros(times.shape)
        tgt = np.zeros(times.shape + (3,))
        if len(self.events) == 0:
            return s, tgt
        ev = self.events
        k = np.clip(np.searchsorted(ev[:, 0], times, side="right") - 1, 0, len(ev) - 1)
        t0, t1, t2, t3 = ev[k, 0], ev[k, 1], ev[k, 2], ev[k, 3]
        inside = (times >= t0) & (times < t3)
        rise = min_jerk((times - t0) / (t1 - t0))
        fall = 1.0 - min_jerk((times - t2) / (t3 - t2))
        s = np.where(inside, np.where(times < t2, rise, fall), 0.0)
        return s, self.targets[k]

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(len(times), len(names), 3)``: the recording, with the reaching arm."""
        times = np.asarray(times, dtype=float)
        p = self.body.positions_many(times)
        s, target = self.blend(times)
        ish, iel, iwr = self._i
        # The arm is always the inverse kinematics through the (blended) wrist, also between
        # reaches (where it is the recording's own arm wherever that is not nearly straight),
        # so that the start and end of a reach are smooth.
        wrist = p[:, iwr] + s[:, None] * (target - p[:, iwr])
        n = len(times)
        # The elbow bends towards the recorded elbow between reaches and towards below the
        # shoulder during them: the recorded elbow alone can lie near the shoulder-target line,
        # where the bend's direction turns fast (an acceleration spike).
        pole = p[:, ish] + (1.0 - s)[:, None] * (p[:, iel] - p[:, ish])
        pole[:, 2] -= s * self._l1
        p[:, iel], p[:, iwr] = two_bone(
            p[:, ish],
            wrist,
            pole,
            np.full(n, self._l1),
            np.full(n, self._l2),
            self.config.reach_fraction,
        )
        return p

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` (default: all, in ``names`` order) at ``time``."""
        p = self.positions_many(np.array([float(time)]))[0]
        if names is None or names == self.names:
            return p
        return p[[self.names.index(n) for n in names]]
