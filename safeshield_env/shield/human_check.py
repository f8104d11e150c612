"""Is the human inside the shield's model? The guarantee holds only while every keypoint the
shield protects stays within the bounds its human models assume (docs: Concepts, "The assumptions").

Checked twice:

- **ahead**, once, when the shield is built (``check_human``): a recorded motion, and every body
  a scenario's pool can draw, is measured as the env plays it back
  (``safeshield_env.human.stats``) and compared with
  [`ShieldConfig.bounds`][safeshield_env.shield.ShieldConfig.bounds];
- **while it runs**, at every measurement, for every person and every motion source (recorded,
  procedural, reactive, a user's): [`AssumptionMonitor`][safeshield_env.shield.human_check.
  AssumptionMonitor] compares what the sensor sees with the bounds, allowing for the sensor's
  error ``dy``, and the shield stops the robot while a person is outside the model
  (``ShieldConfig.on_outside_model``).

Bone lengths are not assumed by the model: every keypoint has its own reachable set and a part is
the hull of its two keypoints' sets, so a bone that stretches stays inside it; the inflation
covers the simulated body's radius and the hand beyond the wrist, which the simulation attaches
rigidly (``check_coverage``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from safeshield_env.contracts import MotionSource
from safeshield_env.errors import ConfigError
from safeshield_env.human.motion import HumanMotion, keypoint_class, person_prefix, split_person
from safeshield_env.human.reaching import ReachingMotion
from safeshield_env.human.scenario import Scenario
from safeshield_env.human.scene import Scene
from safeshield_env.human.sensor import Measurement
from safeshield_env.human.stats import Exceedance, check_bounds, motion_stats
from safeshield_env.jit import jit
from safeshield_env.shield.config import NEEDS_SPEED, ShieldConfig
from safeshield_env.shield.coverage import check_coverage


class HumanOutsideModelWarning(UserWarning):
    """The env's human exceeds a bound of the shield's human model: no guarantee where it does."""


def exceedances(config: ShieldConfig, motion: MotionSource | None) -> list[Exceedance]:
    """The bounds the (recorded) ``motion`` exceeds on the keypoints ``config`` protects; for a
    [`Scene`][safeshield_env.human.scene.Scene], every recorded person's (named with its
    prefix)."""
    if isinstance(motion, Scene):
        found = []
        for i, person in enumerate(motion.people):
            prefix = person_prefix(i)
            for e in exceedances(config, person):
                found.append(dataclasses.replace(e, keypoint=prefix + e.keypoint))
        return found
    if isinstance(motion, ReachingMotion):
        motion = motion.body  # the recording; its reaches keep the bounds by construction
    if not isinstance(motion, HumanMotion):
        return []
    used = {split_person(j)[1] for part in config.parts for j in part.joints}
    check = check_bounds(motion_stats(motion), config.bounds(), "shield")
    return [e for e in check.exceedances if e.keypoint in used]


def describe(found: list[Exceedance], source: str) -> str:
    """One message naming every exceeded bound."""
    parts = [
        f"{e.keypoint} {e.quantity} {e.max:.3g} > {e.bound:.3g} ({100 * e.time_fraction:.1f}% "
        "of the time)"
        for e in found
    ]
    return (
        f"human {source!r} exceeds the shield's model ({'; '.join(parts)}): the guarantee does "
        "not hold while it does (`safeshield motion-stats SPEC --shield CONFIG` shows the table)"
    )


def pool_exceedances(config: ShieldConfig, scenario: Scenario) -> list[Exceedance]:
    """The bounds exceeded by any body ``scenario``'s pool can draw (each person's bodies as
    placed, unjittered), each named ``<person prefix><keypoint> [<motion spec>]``."""
    found = []
    for i, body, motion in scenario.candidates():
        prefix = person_prefix(i)
        for e in exceedances(config, motion):
            found.append(dataclasses.replace(e, keypoint=f"{prefix}{e.keypoint} [{body.motion}]"))
    return found


def check_human(
    config: ShieldConfig, motion: MotionSource | None, scenario: Scenario | None = None
) -> list[Exceedance]:
    """Warn (``HumanOutsideModelWarning``) or, with ``config.strict``, raise
    [`ConfigError`][safeshield_env.errors.ConfigError] when ``motion`` exceeds ``config``'s bounds;
    and the same ([`UnprotectedWarning`][safeshield_env.shield.coverage.UnprotectedWarning]) when
    ``config`` leaves robot links or simulated body parts unmodelled, or inflates a part less than
    the simulated body's radius (+ hand)
    ([`check_coverage`][safeshield_env.shield.coverage.check_coverage]).

    With a ``scenario``, every body its pool can draw is checked, not only ``motion`` (the
    scene built before the first draw).

    Bone lengths are not checked: the simulated body is posed from the current keypoints, so
    a bone that changes length stays inside the model (``safeshield motion-stats`` reports
    the variation as information)."""
    check_coverage(config, motion)
    if scenario is not None:
        found, source = pool_exceedances(config, scenario), f"scenario pool {scenario.pool}"
    else:
        found, source = exceedances(config, motion), getattr(motion, "source", "?")
    if found:
        msg = describe(found, source)
        if config.strict:
            raise ConfigError(f"shield.strict: {msg}")
        warnings.warn(msg, HumanOutsideModelWarning, stacklevel=3)
    return found


@dataclass(frozen=True)
class ModelViolation:
    """One keypoint seen outside the shield's model at one measurement.

    Attributes
    ----------
    keypoint : str
        The keypoint, with its person's prefix (``p1/wrist``).
    quantity : {"speed", "acceleration"}
        ``speed``: the mean speed between the last two measurements; ``acceleration``: twice the
        second divided difference of the last three (both are at most the bound for any motion
        inside it, whatever happens between the samples).
    value, bound, tolerance : float
        What was seen, the model's bound, and the most the sensor's error ``dy`` can add to it
        (m/s or m/s^2): a violation is ``value > bound + tolerance``.
    stamp : float
        The measurement's time (s).
    """

    keypoint: str
    quantity: str
    value: float
    bound: float
    tolerance: float
    stamp: float

    def __str__(self) -> str:
        unit = "m/s" if self.quantity == "speed" else "m/s^2"
        return (
            f"{self.keypoint} {self.quantity} {self.value:.3g} {unit} > bound {self.bound:.3g} "
            f"+ sensor tolerance {self.tolerance:.3g} at t = {self.stamp:.4f} s"
        )


class AssumptionMonitor:
    """The human model's assumptions checked at every measurement, for every protected keypoint
    of every person (any motion source: only the measurements are read).

    What the sensor sees is compared with what the model allows, with the sensor's error ``dy``
    (``ShieldConfig.dy``, at least the sensor's noise radius) as the tolerance, so a person inside
    the model is never flagged:

    - speed (models ``velocity``, ``combined``): the mean velocity between the last two samples
      ``(p_k - p_j) / dt`` has a norm of at most ``v_max`` for a true motion inside the bound, and
      the position errors add at most ``2 dy / dt``;
    - acceleration (models ``acceleration``, ``combined``): twice the second divided difference of
      the last three samples is a weighted mean of the true acceleration (a B-spline kernel), so
      its norm is at most ``a_max``; the errors add at most ``4 dy (1/dt_1 + 1/dt_2) / (dt_1 +
      dt_2)``.

    A measurement is read once (by its stamp; an older or repeated one changes nothing).

    Parameters
    ----------
    config : ShieldConfig
        The bounds, the protected parts of every person, ``dy``, ``resume_after``.
    """

    def __init__(self, config: ShieldConfig):
        self.config = config
        self.dy = float(config.dy)
        self.resume_after = float(config.resume_after)
        self.stops = config.on_outside_model == "stop"
        used = config.used_models()
        self._speed = any(m in NEEDS_SPEED for m in used)
        self._accel = any(m in ("acceleration", "combined") for m in used)
        names: list[str] = []
        for part in config.parts:
            names += [j for j in part.joints if j not in names]
        #: The keypoints checked (every protected part's ends, person by person).
        self.keypoints: tuple[str, ...] = tuple(names)
        self.people: tuple[str, ...] = tuple(config.people)
        classes = [keypoint_class(n) or "elbow" for n in names]
        speed = config.max_speed
        #: Per keypoint: the speed and the acceleration bound (rows).
        self._bounds = np.array(
            [
                [speed.of(c) if speed else np.inf for c in classes],
                [config.reachable.of(c) for c in classes],
            ]
        )
        self._rows: tuple[tuple[str, ...], np.ndarray] | None = None
        self.reset()

    def reset(self) -> None:
        """A new episode: no history, nobody outside, no stop."""
        self._history: list[tuple[float, np.ndarray]] = []  # the last <= 3 (stamp, positions)
        #: The violations of the latest measurement read.
        self.violations: tuple[ModelViolation, ...] = ()
        #: Per person (``people`` order): outside the model at the latest measurement.
        self.outside = np.zeros(len(self.people), dtype=bool)
        #: Measurements read this episode with a violation.
        self.violating = 0
        self._last_violation = -np.inf
        self._stamp = -np.inf
        self._warned = False

    @property
    def holding(self) -> bool:
        """Whether the shield must stop the robot now (``on_outside_model: stop``): a person was
        outside the model less than ``resume_after`` ago (measurement time)."""
        return self.stops and self._stamp < self._last_violation + self.resume_after

    def _indices(self, m: Measurement) -> np.ndarray:
        if self._rows is None or self._rows[0] != m.names:
            index = {n: i for i, n in enumerate(m.names)}
            missing = [n for n in self.keypoints if n not in index]
            if missing:
                raise ConfigError(
                    f"shield: keypoints {missing} are protected but not measured "
                    f"(measured: {list(m.names)})"
                )
            self._rows = (m.names, np.array([index[n] for n in self.keypoints]))
        return self._rows[1]

    def observe(self, m: Measurement | None) -> tuple[ModelViolation, ...]:
        """Read measurement ``m`` (once: an old or repeated stamp is ignored) and return its
        violations; the first of an episode warns with
        [`HumanOutsideModelWarning`][safeshield_env.shield.human_check.HumanOutsideModelWarning]."""
        if m is None or not m.stamp > self._stamp:
            return self.violations
        self._stamp = float(m.stamp)
        pos = np.asarray(m.pos, dtype=float)[self._indices(m)]
        self._history = [*self._history[-2:], (self._stamp, pos)]
        found = self._check()
        self.violations = tuple(found)
        self.outside[:] = False
        for v in found:
            self.outside[self.people.index(split_person(v.keypoint)[0])] = True
        if found:
            self.violating += 1
            self._last_violation = self._stamp
            if not self._warned:
                self._warned = True
                action = (
                    f"the robot stops until it has been back inside for {self.resume_after} s"
                    if self.stops
                    else "on_outside_model: warn, the robot goes on"
                )
                warnings.warn(
                    f"a person is outside the shield's model ({'; '.join(map(str, found))}): "
                    f"the guarantee does not hold while they are; {action}",
                    HumanOutsideModelWarning,
                    stacklevel=4,
                )
        return self.violations

    def _check(self) -> list[ModelViolation]:
        h = self._history
        if len(h) < 2:
            return []
        (t1, p1), (t2, p2) = h[-2], h[-1]
        t0, p0 = h[0] if len(h) == 3 else (t1, p1)
        speed, accel = self._speed, self._accel and len(h) == 3
        bounds = self._bounds
        tol, value, over = _model_figures(
            p0, p1, p2, t1 - t0, t2 - t1, self.dy, speed, accel, bounds
        )
        if not over:  # the common case: nothing to name
            return []
        found = []
        for q, quantity in enumerate(("speed", "acceleration")):
            # NaN (an unknown keypoint) compares False
            for k in np.flatnonzero(value[q] > bounds[q] + tol[q]):
                v, b = float(value[q, k]), float(bounds[q, k])
                found.append(ModelViolation(self.keypoints[k], quantity, v, b, float(tol[q]), t2))
        return found


@jit
def _model_figures(p0, p1, p2, d1, d2, dy, speed, accel, bounds):
    """``AssumptionMonitor``'s figures per keypoint in one compiled call: the tolerances
    ``(speed, acceleration)``, the ``(2, n)`` values (mean speed over ``d2``, twice the second
    divided difference over ``d1``, ``d2``; 0 where a check is off) and how many exceed
    ``bounds`` (``(2, n)``: speed, acceleration) by more than their tolerance."""
    n = p2.shape[0]
    value = np.zeros((2, n))
    tol = np.zeros(2)
    tol[0] = 2.0 * dy / d2 + 1e-9
    if accel:
        tol[1] = 4.0 * dy * (1.0 / d1 + 1.0 / d2) / (d1 + d2) + 1e-9
    over = 0
    for k in range(n):
        sv = 0.0
        sa = 0.0
        for c in range(3):
            v2 = (p2[k, c] - p1[k, c]) / d2
            sv += v2 * v2
            if accel:
                a = 2.0 * (v2 - (p1[k, c] - p0[k, c]) / d1) / (d1 + d2)
                sa += a * a
        if speed:
            value[0, k] = math.sqrt(sv)
            over += value[0, k] > bounds[0, k] + tol[0]
        if accel:
            value[1, k] = math.sqrt(sa)
            over += value[1, k] > bounds[1, k] + tol[1]
    return tol, value, over
