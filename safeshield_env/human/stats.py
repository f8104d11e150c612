"""Speed and acceleration of a human motion as it is played back, checked against bounds.

The shield's guarantee holds only while the human stays inside its model's bounds (maximum
speed and/or acceleration per keypoint class), so every motion should be measured against
them. ``motion_stats`` measures the trajectory the env plays back: the cubic spline of
[`HumanMotion`][safeshield_env.human.motion.HumanMotion], with a placement's ``speed`` already in
its times and, when it loops, the blend from the last frame back to the first. ``check_bounds``
compares the result with bounds given as plain mappings (class or keypoint name ->
``{"v_max": ..., "a_max": ...}``), so any preset can be checked without this module knowing the
shield's config classes. ``format_stats`` makes a markdown or plain-text table, and
``motion_stats_report`` does all of it for a motion spec (the core of
``safeshield motion-stats``).

Sampling: the spline's acceleration is piecewise linear between samples, so its maximum is at a
sample time, which is always evaluated (exact); speed and the percentiles use a uniform grid of
``samples_per_interval`` points per mean sample interval.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from safeshield_env.errors import ConfigError
from safeshield_env.human.body import simulated_parts
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import HumanMotion, HumanPlacement, keypoint_class, place

__all__ = [
    "BoneStats",
    "BoundCheck",
    "Bounds",
    "Exceedance",
    "KeypointStats",
    "MotionStats",
    "check_bounds",
    "format_stats",
    "keypoint_class",
    "motion_stats",
    "motion_stats_report",
]

#: Bounds per keypoint class (``hand``, ``elbow``, ``shoulder``, ``trunk``, ``head``) or per
#: keypoint name: ``{"v_max": m/s, "a_max": m/s^2}``, either key optional or None (unbounded).
Bounds = Mapping[str, Mapping[str, float | None]]

_QUANTITIES: dict[str, tuple[str, str]] = {"v_max": ("speed", "m/s"), "a_max": ("accel", "m/s^2")}


@dataclass(frozen=True)
class KeypointStats:
    """Speed (m/s) and acceleration (m/s^2) of one keypoint over the measured span.

    Attributes
    ----------
    name : str
        Keypoint.
    speed_max, speed_q : float
        Largest speed and its ``quantile`` percentile (p99.9 by default).
    accel_max, accel_q : float
        The same for the acceleration magnitude.
    t_speed_max, t_accel_max : float
        Motion times (s) of the maxima.
    end_speed : float
        Speed at the end of a non-looping motion, from which playback steps to rest (holding the
        last frame) in no time; 0 for a looping one.
    """

    name: str
    speed_max: float
    speed_q: float
    accel_max: float
    accel_q: float
    t_speed_max: float
    t_accel_max: float
    end_speed: float


@dataclass(frozen=True)
class BoneStats:
    """Length (m) of one simulated part's bone (its two keypoints' distance) over the span.

    The env's body is posed from the current keypoints, so a bone that changes length changes
    the simulated part with it: the variation is information (a marker swap or a pose
    estimator's jitter shows here), not a gap in the model.

    Attributes
    ----------
    part : str
        The part (``safeshield_env.human.body.PARTS``).
    min, max, mean : float
        Its length's extremes and mean, m.
    """

    part: str
    min: float
    max: float
    mean: float

    @property
    def variation(self) -> float:
        """``max - min``, m."""
        return self.max - self.min


@dataclass(frozen=True)
class MotionStats:
    """``motion_stats`` of a motion.

    Attributes
    ----------
    source : str
        The motion's source.
    span : (float, float)
        Motion times measured (one period when looping).
    loop : bool
        Whether the motion loops.
    quantile : float
        Percentile reported besides the maximum (e.g. 99.9).
    keypoints : dict of str to KeypointStats
        Per keypoint, in the motion's name order.
    grid : ndarray, shape (N,)
        Uniform times the percentiles are taken over.
    speed, accel : ndarray, shape (N, K)
        Speed and acceleration magnitude on ``grid``, columns in ``keypoints`` order.
    bones : dict of str to BoneStats
        Bone lengths of the simulated parts with two keypoints (sampled on ``grid`` and at the
        sample times).
    """

    source: str
    span: tuple[float, float]
    loop: bool
    quantile: float
    keypoints: dict[str, KeypointStats]
    grid: np.ndarray = field(repr=False, compare=False)
    speed: np.ndarray = field(repr=False, compare=False)
    accel: np.ndarray = field(repr=False, compare=False)
    bones: dict[str, BoneStats] = field(default_factory=dict)


def motion_stats(
    motion: HumanMotion, quantile: float = 99.9, samples_per_interval: int = 8
) -> MotionStats:
    """Speed and acceleration of every keypoint of ``motion`` as it is played back.

    Parameters
    ----------
    motion : HumanMotion
        Canonical or placed (then its times include the placement's ``speed`` and it loops if
        the placement does).
    quantile : float
        Percentile (0-100) reported besides the maximum.
    samples_per_interval : int
        Grid points per mean sample interval for speed and percentiles.

    Returns
    -------
    MotionStats
        Over ``[t_0, t_end]``, or over one loop period ``[t_0, t_0 + duration + blend)``.
    """
    if not 0 < quantile <= 100:
        raise ConfigError(f"quantile: must be in (0, 100], got {quantile!r}")
    if samples_per_interval < 1:
        raise ConfigError(f"samples_per_interval: must be >= 1, got {samples_per_interval!r}")
    t0 = float(motion.t[0])
    t1 = t0 + (motion.period if motion.loop else motion.duration)
    step = motion.duration / (motion.t.size - 1) / samples_per_interval
    n = int(np.ceil((t1 - t0) / step - 1e-9))
    grid = t0 + (t1 - t0) * np.arange(n + (0 if motion.loop else 1)) / n
    knots = motion.t if not motion.loop else np.append(motion.t, t1 - 1e-12 * (t1 - t0))
    times = np.concatenate([grid, knots])  # knots: the exact acceleration maxima
    speed_all = np.linalg.norm(motion.derivatives_many(times, 1), axis=-1)
    accel_all = np.linalg.norm(motion.derivatives_many(times, 2), axis=-1)
    speed, accel = speed_all[: grid.size], accel_all[: grid.size]
    out = {}
    for j, name in enumerate(motion.names):
        iv, ia = int(np.argmax(speed_all[:, j])), int(np.argmax(accel_all[:, j]))
        out[name] = KeypointStats(
            name=name,
            speed_max=float(speed_all[iv, j]),
            speed_q=float(np.percentile(speed[:, j], quantile)),
            accel_max=float(accel_all[ia, j]),
            accel_q=float(np.percentile(accel[:, j], quantile)),
            t_speed_max=float(times[iv]),
            t_accel_max=float(times[ia]),
            end_speed=0.0 if motion.loop else float(speed_all[-1, j]),
        )
    pos = motion.positions_many(times)
    bones = {}
    for part in simulated_parts(motion.names):
        if part.a == part.b:
            continue
        ia, ib = motion.names.index(part.a), motion.names.index(part.b)
        length = np.linalg.norm(pos[:, ib] - pos[:, ia], axis=-1)
        bones[part.name] = BoneStats(
            part.name, float(length.min()), float(length.max()), float(length.mean())
        )
    return MotionStats(
        motion.source, (t0, t1), motion.loop, quantile, out, grid, speed, accel, bones
    )


@dataclass(frozen=True)
class Exceedance:
    """A keypoint whose speed or acceleration exceeds its bound.

    Attributes
    ----------
    keypoint : str
        The keypoint.
    bound_key : str
        Class or keypoint name the bound was given for.
    quantity : {"v_max", "a_max"}
        Which bound.
    bound, max, q : float
        The bound, the keypoint's maximum and its percentile (m/s or m/s^2).
    time_fraction : float
        Fraction of the measured time spent above the bound.
    """

    keypoint: str
    bound_key: str
    quantity: Literal["v_max", "a_max"]
    bound: float
    max: float
    q: float
    time_fraction: float

    @property
    def ratio(self) -> float:
        """``max / bound``."""
        return self.max / self.bound if self.bound > 0 else float("inf")

    def describe(self) -> str:
        """One line: which keypoint exceeds which bound, and by how much."""
        what, unit = _QUANTITIES[self.quantity]
        return (
            f"{self.keypoint} ({self.bound_key}): {what} max {self.max:.3g} {unit} > "
            f"{self.quantity} {self.bound:.3g} ({self.ratio:.2f}x, "
            f"{100 * self.time_fraction:.2g}% of the time above)"
        )


@dataclass(frozen=True)
class BoundCheck:
    """``check_bounds`` of one motion against one set of bounds.

    Attributes
    ----------
    name : str
        The bounds' name (a preset).
    applied : dict of str to dict
        Per keypoint, the bounds that applied (``{"v_max": ..., "a_max": ...}``, possibly empty).
    exceedances : tuple of Exceedance
        Every violated bound, keypoints in the motion's order.
    """

    name: str
    applied: dict[str, dict[str, float]]
    exceedances: tuple[Exceedance, ...]

    @property
    def ok(self) -> bool:
        """No bound exceeded."""
        return not self.exceedances

    def of(self, keypoint: str) -> list[Exceedance]:
        """The exceedances of one keypoint."""
        return [e for e in self.exceedances if e.keypoint == keypoint]


def _bounds_for(name: str, bounds: Bounds) -> tuple[str | None, dict[str, float]]:
    key = name if name in bounds else keypoint_class(name)
    if key is None or key not in bounds:
        return None, {}
    entry = bounds[key]
    if not isinstance(entry, Mapping):
        raise ConfigError(f"bounds[{key!r}]: expected a mapping of v_max/a_max, got {entry!r}")
    unknown = sorted(set(entry) - set(_QUANTITIES))
    if unknown:
        raise ConfigError(f"bounds[{key!r}]: unknown key {unknown[0]!r}; known: v_max, a_max")
    out = {}
    for q, value in entry.items():
        if value is None:
            continue
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
        if not (ok and np.isfinite(value)):
            raise ConfigError(f"bounds[{key!r}].{q}: must be a number > 0 or null, got {value!r}")
        out[q] = float(value)
    return key, out


def check_bounds(stats: MotionStats, bounds: Bounds, name: str = "bounds") -> BoundCheck:
    """Which keypoints of ``stats`` exceed which bound, and by how much.

    Parameters
    ----------
    stats : MotionStats
        From ``motion_stats``.
    bounds : mapping
        Class (``keypoint_class``) or keypoint name -> ``{"v_max": m/s, "a_max": m/s^2}``; a
        keypoint's own entry wins over its class's; keys missing or None are unbounded.
    name : str
        Name of the bounds, for tables.

    Raises
    ------
    ConfigError
        A malformed bound, naming it.
    """
    applied: dict[str, dict[str, float]] = {}
    found: list[Exceedance] = []
    for j, (kp, ks) in enumerate(stats.keypoints.items()):
        key, b = _bounds_for(kp, bounds)
        applied[kp] = b
        for q, bound in b.items():
            series, peak, qv = (
                (stats.speed[:, j], ks.speed_max, ks.speed_q)
                if q == "v_max"
                else (stats.accel[:, j], ks.accel_max, ks.accel_q)
            )
            if peak > bound:
                frac = float(np.mean(series > bound))
                found.append(Exceedance(kp, str(key), q, bound, peak, qv, frac))  # type: ignore[arg-type]
    return BoundCheck(name, applied, tuple(found))


def _cell(value: float, bound: float | None) -> str:
    text = f"{value:.3g}"
    return f"**{text}**" if bound is not None and value > bound else text


def format_stats(
    stats: MotionStats,
    checks: Sequence[BoundCheck] = (),
    fmt: Literal["markdown", "text"] = "markdown",
) -> str:
    """A table of ``stats`` (one row per keypoint) with a verdict column per bound check.

    Values above a bound of the first check are bold in markdown; each check's column says
    ``ok`` or which bound is exceeded by which factor (``a 1.3x``), ``-`` when nothing applied.
    """
    q = f"p{stats.quantile:g}"
    head = ["keypoint", "class", "v max", f"v {q}", "a max", f"a {q}"] + [c.name for c in checks]
    rows = []
    first = checks[0] if checks else None
    for kp, ks in stats.keypoints.items():
        b = first.applied.get(kp, {}) if first else {}
        row = [
            kp,
            keypoint_class(kp) or "-",
            _cell(ks.speed_max, b.get("v_max")) if fmt == "markdown" else f"{ks.speed_max:.3g}",
            f"{ks.speed_q:.3g}",
            _cell(ks.accel_max, b.get("a_max")) if fmt == "markdown" else f"{ks.accel_max:.3g}",
            f"{ks.accel_q:.3g}",
        ]
        for c in checks:
            exc = c.of(kp)
            if exc:
                row.append(", ".join(f"{e.quantity[0]} {e.ratio:.2f}x" for e in exc))
            else:
                row.append("ok" if c.applied.get(kp) else "-")
        rows.append(row)
    span = f"{stats.span[1] - stats.span[0]:.2f} s" + (" (one loop)" if stats.loop else "")
    title = f"{stats.source}: {span}, speed m/s, acceleration m/s^2"
    if fmt == "markdown":
        lines = [title, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
    else:
        widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
        lines = [title, "  ".join(h.ljust(w) for h, w in zip(head, widths))]
        lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    if stats.bones:
        lines += [
            "",
            "bone lengths, m (the simulated body follows them; information, not a bound): "
            + ", ".join(
                f"{b.part} {b.min:.3g}-{b.max:.3g} (varies {b.variation:.3g})"
                for b in stats.bones.values()
            ),
        ]
    for c in checks:
        verdict = "within all bounds" if c.ok else f"{len(c.exceedances)} bound(s) exceeded"
        lines += ["", f"{c.name}: {verdict}"] + [f"- {e.describe()}" for e in c.exceedances]
    if not stats.loop:
        worst = max(stats.keypoints.values(), key=lambda k: k.end_speed)
        if worst.end_speed > 0:
            lines += [
                "",
                f"(not looping: playback holds the last frame, a speed step of up to "
                f"{worst.end_speed:.3g} m/s at {worst.name})",
            ]
    return "\n".join(lines)


def motion_stats_report(
    spec: str | Path | HumanMotion,
    placement: HumanPlacement | None = None,
    bounds: Mapping[str, Bounds] | None = None,
    fmt: Literal["markdown", "text"] = "text",
    **load_kwargs: object,
) -> str:
    """The table of ``format_stats`` for a motion spec, placed and checked.

    Parameters
    ----------
    spec : str, Path or HumanMotion
        Anything [`load_motion`][safeshield_env.human.loaders.load_motion] takes, or a motion.
    placement : HumanPlacement, optional
        Applied with ``safeshield_env.human.motion.place`` (speed, loop, ...).
    bounds : mapping of str to Bounds, optional
        Named bound sets (e.g. ``{"paper": ..., "sara": ...}``), one verdict column each.
    fmt : {"markdown", "text"}
        Table format.
    **load_kwargs
        Passed to ``load_motion`` (e.g. ``cleaning=None``).
    """
    motion = spec if isinstance(spec, HumanMotion) else load_motion(spec, **load_kwargs)  # type: ignore[arg-type]
    stats = motion_stats(place(motion, placement))
    checks = [check_bounds(stats, b, name) for name, b in (bounds or {}).items()]
    return format_stats(stats, checks, fmt)
