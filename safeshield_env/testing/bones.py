"""Humans whose bones change length: the attack on a contact monitor whose body does not
follow the keypoints (a body sized once, from a clip's mean bone lengths, as the env's contact
monitor once did).

A shield models each body part as the segment between its two *current* keypoints, inflated.
If the simulated body were sized once (say, from a clip's mean bone length), a bone shorter
than that size would poke out past its keypoints, outside the model, and a human inside every
speed and acceleration bound would be hit. Marker data, pose estimators and any
[`MotionSource`][safeshield_env.contracts.MotionSource] have bones that vary; these humans make them
vary on purpose:

- [`bone_length_attack`][safeshield_env.testing.bones.bone_length_attack]: that case, reproduced.
  A person standing perfectly still (0 m/s, 0 m/s^2 on every keypoint for ``hold`` s, longer than an
  episode) whose wrist is ``short`` m from the elbow, the hand where
  [`still_human`][safeshield_env.testing.still_human] put it; after ``hold`` the wrist slides out to
  ``long`` m, so that the clip's mean forearm is long.
- [`BoneLengthHuman`][safeshield_env.testing.bones.BoneLengthHuman]: any world-frame motion with
  every bone's length modulated over time, ``s(t) = +-A (1 - cos(w t))`` along the bone, amplitudes
  and frequencies drawn per episode from the env's ``np_random`` and kept within a shield preset's
  speed and acceleration bounds ([`model_bounds`][safeshield_env.testing.model_bounds]).

Run either through ``DrawLetterEnv(motion=...)`` and count ``info["contacts_while_moving"]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from safeshield_env.contracts import RobotView
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.body import PARTS
from safeshield_env.human.motion import KEYPOINT_CLASS, HumanMotion
from safeshield_env.testing.link_humans import LinkAttack

__all__ = ["BONE_CHAINS", "BoneLengthHuman", "bone_length_attack", "overhang"]

#: Bones whose length ``BoneLengthHuman`` modulates, proximal first: moving a bone's
#: distal keypoint moves every keypoint after it in its chain with it.
BONE_CHAINS: tuple[tuple[str, ...], ...] = (
    ("shoulder", "elbow", "wrist"),
    ("other_shoulder", "other_elbow", "other_wrist"),
    ("pelvis", "neck"),
)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise SafeShieldError("a bone of zero length has no direction to change its length along")
    return v / n


def bone_length_attack(
    attack: LinkAttack,
    short: float = 0.05,
    long: float = 0.6,
    hold: float = 10.0,
    slide: float = 2.0,
    duration: float = 30.0,
    rate: float = 60.0,
    aim: str = "mean_body",
) -> HumanMotion:
    """The still person of that case, with a short forearm that grows long after the episode.

    Parameters
    ----------
    attack : LinkAttack
        A still human ([`still_human`][safeshield_env.testing.still_human]): its pose at ``t = 0``,
        with the elbow moved along the forearm to ``short`` m from the wrist, and the whole
        person moved back along the forearm so that the hand of a body sized from the samples'
        *mean* forearm length and centred on the current keypoints (what the contact monitor
        did before it posed the body from the current keypoints) is where the attack put the
        hand. The keypoints' own hand is then that body's overhang further back: a shield that
        models the keypoints lets the robot move, and only a body posed from the current
        keypoints stays clear of it (``aim: "mean_body"``, the attack on a body sized once).
        ``aim: "keypoints"`` leaves the keypoints' hand where the attack put it (a hand in the
        link's path: the shield must refuse).
    short, long : float
        Elbow-wrist distance (m) until ``hold``, and after the slide.
    hold : float
        Time (s) the person stands perfectly still (an episode is shorter).
    slide : float
        Duration (s) of the wrist's raised-cosine slide out along the forearm (0.55 m in 2 s:
        at most 0.43 m/s and 0.68 m/s^2).
    duration, rate : float
        Length (s) and sample rate (Hz) of the returned motion: most samples have the long
        forearm, so a body sized from the samples' mean bone length is too long while the
        person stands still.

    Returns
    -------
    HumanMotion
        World frame (``human_placement: None``), every canonical keypoint.
    """
    if not 0.0 < short < long:
        raise SafeShieldError(f"bone_length_attack: need 0 < short < long, got {short}, {long}")
    if not (hold > 0.0 and slide > 0.0 and hold + slide < duration):
        raise SafeShieldError(
            "bone_length_attack: need hold, slide > 0 and hold + slide < duration"
        )
    if aim not in ("mean_body", "keypoints"):
        raise SafeShieldError(
            f"bone_length_attack: aim must be mean_body or keypoints, got {aim!r}"
        )
    m = attack.motion
    pose = {n: m.positions(0.0, (n,))[0] for n in m.names}
    u = _unit(pose["wrist"] - pose["elbow"])
    elbow = pose["wrist"] - short * u
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    tau = np.clip((t - hold) / slide, 0.0, 1.0)
    grow = (long - short) * 0.5 * (1.0 - np.cos(math.pi * tau))  # (T,)
    forearm = short + grow
    # a body sized from the mean and centred on the keypoints reaches (mean - short) / 2
    # beyond the hand: move the person back by as much, so that its hand is the attack's
    back = overhang(forearm, short) * u if aim == "mean_body" else np.zeros(3)
    kp = {n: np.tile(p - back, (t.size, 1)) for n, p in pose.items()}
    kp["elbow"] = np.tile(elbow - back, (t.size, 1))
    kp["wrist"] = kp["elbow"] + forearm[:, None] * u
    return HumanMotion(t=t, keypoints=kp, source=f"bone-length:{m.source}")


def overhang(forearm: np.ndarray, now: float) -> float:
    """How far (m) beyond each keypoint a forearm capsule sized from the mean of the sampled
    lengths ``forearm`` and centred on its keypoints reaches, when the bone is ``now`` m."""
    return 0.5 * (float(np.mean(forearm)) - now)


class BoneLengthHuman:
    """A world-frame motion whose bones grow and shrink over time within a preset's bounds.

    Every bone of ``BONE_CHAINS`` the base motion has gets, per episode, a length change
    ``s(t) = sign A (1 - cos(w t))`` (``t >= 0``; 0 before) along the bone's direction at
    ``t = 0``,
    applied to its distal keypoint and carried by the keypoints after it. Its speed ``A w`` and
    acceleration ``A w^2`` are at most ``share`` of the bounds of every keypoint it moves, so
    each keypoint moves relative to the base at most at the bounds (the chain's shares add up
    to at most 1); a still base ([`still_human`][safeshield_env.testing.still_human]) keeps the
    whole human within them. The bone stays at least ``min_fraction`` of its base length.

    Parameters
    ----------
    base : HumanMotion
        World-frame motion (e.g. ``still_human(...).motion``).
    bounds : mapping of str to float
        Acceleration bound per keypoint class, m/s^2 (``model_bounds(config)["bounds"]``).
    speed_bounds : mapping of str to float, optional
        Speed bound per class, m/s (``model_bounds(config)["speed_bounds"]``); without it the
        amplitude alone limits the speed (``max_amplitude``).
    max_amplitude : float
        Largest ``A`` (m); the length changes by up to ``2 A``.
    min_fraction : float
        The bone never gets shorter than this fraction of its base length.
    bound_scale : float
        Fraction of the bounds used, in (0, 1].
    """

    def __init__(
        self,
        base: HumanMotion,
        bounds: Mapping[str, float],
        speed_bounds: Mapping[str, float] | None = None,
        max_amplitude: float = 0.12,
        min_fraction: float = 0.15,
        bound_scale: float = 1.0,
    ):
        if not 0.0 < bound_scale <= 1.0:
            raise SafeShieldError(f"bound_scale must be in (0, 1], got {bound_scale}")
        if not 0.0 <= min_fraction < 1.0:
            raise SafeShieldError(f"min_fraction must be in [0, 1), got {min_fraction}")
        self.base = base
        self.names = base.names
        self.keypoints = base.keypoints
        self.source = f"bone-lengths:{base.source}"
        self.bounds = {k: bound_scale * float(v) for k, v in bounds.items()}
        self.speed_bounds = (
            None
            if speed_bounds is None
            else {k: bound_scale * float(v) for k, v in speed_bounds.items()}
        )
        self.max_amplitude = float(max_amplitude)
        self.min_fraction = float(min_fraction)
        #: Modulated bones as (row of the proximal keypoint, row of the distal one, rows moved).
        self.bones: list[tuple[int, int, np.ndarray]] = []
        rows = {n: i for i, n in enumerate(self.names)}
        for chain in BONE_CHAINS:
            present = [n for n in chain if n in rows]
            for j in range(1, len(present)):
                moved = np.array([rows[n] for n in present[j:]])
                self.bones.append((rows[present[j - 1]], rows[present[j]], moved))
        self._share = np.array([1.0 / (len(self._chain_of(b)) - 1) for b in self.bones])
        # Parameters of the episode (drawn in on_env_reset): amplitude (signed), frequency.
        self.amplitude = np.zeros(len(self.bones))
        self.omega = np.zeros(len(self.bones))
        self.direction = np.zeros((len(self.bones), 3))

    def _chain_of(self, bone: tuple[int, int, np.ndarray]) -> tuple[str, ...]:
        name = self.names[bone[1]]
        chain = next(c for c in BONE_CHAINS if name in c)
        return tuple(n for n in chain if n in self.names)

    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """Draw this episode's length changes from the env's ``rng``."""
        p0 = self.base.positions(0.0)
        for i, (ia, ib, moved) in enumerate(self.bones):
            length = float(np.linalg.norm(p0[ib] - p0[ia]))
            self.direction[i] = _unit(p0[ib] - p0[ia])
            classes = [KEYPOINT_CLASS[self.names[r]] for r in moved]
            a = self._share[i] * min(self.bounds[c] for c in classes)
            v = np.inf
            if self.speed_bounds is not None:
                v = self._share[i] * min(self.speed_bounds[c] for c in classes)
            sign = 1.0 if rng.random() < 0.5 else -1.0
            cap = self.max_amplitude
            if sign < 0:  # shrinking by 2 A must leave min_fraction of the bone
                cap = min(cap, 0.5 * (1.0 - self.min_fraction) * length)
            amp = rng.uniform(0.3, 1.0) * cap
            w_max = min(v / amp, math.sqrt(a / amp)) if amp > 0 else 0.0
            self.amplitude[i] = sign * amp
            self.omega[i] = rng.uniform(0.3, 1.0) * w_max

    def offsets(self, times: np.ndarray) -> np.ndarray:
        """Displacement of every keypoint from the base, ``(N, K, 3)``."""
        t = np.maximum(np.asarray(times, dtype=float), 0.0)
        out = np.zeros((t.size, len(self.names), 3))
        for (_, _, moved), amp, w, u in zip(self.bones, self.amplitude, self.omega, self.direction):
            s = amp * (1.0 - np.cos(w * t))  # (N,)
            out[:, moved] += (s[:, None] * u)[:, None, :]
        return out

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(N, K, 3)`` at env ``times``."""
        times = np.asarray(times, dtype=float)
        return self.base.positions_many(times) + self.offsets(times)

    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` at env ``time`` (default: all, in ``names``)."""
        p = self.positions_many(np.array([float(time)]))[0]
        if names is None:
            return p
        return p[[self.names.index(n) for n in names]]

    def bone_lengths(self, times: np.ndarray) -> dict[str, np.ndarray]:
        """Length (m) of every simulated part's bone at ``times``, by part name."""
        p = self.positions_many(times)
        out = {}
        for spec in PARTS:
            if spec.a in self.names and spec.b in self.names and spec.a != spec.b:
                ia, ib = self.names.index(spec.a), self.names.index(spec.b)
                out[spec.name] = np.linalg.norm(p[:, ib] - p[:, ia], axis=-1)
        return out
